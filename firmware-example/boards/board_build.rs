//! The build script of every board crate (`build = "../board_build.rs"`): hands the board's `memory.x` and
//! cortex-m-rt's `link.x` to the linker, on bare-metal targets only (on the host each board is a stub).
use std::env;
use std::fs;
use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-changed=../board_build.rs");
    if env::var("CARGO_CFG_TARGET_OS").unwrap_or_default() != "none" {
        return;
    }
    // cortex-m-rt's link.x INCLUDEs memory.x from the linker search path.
    let out_dir = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    let manifest_dir =
        PathBuf::from(env::var_os("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"));
    fs::copy(manifest_dir.join("memory.x"), out_dir.join("memory.x")).expect("copy memory.x into OUT_DIR");
    // A board without a PAC names its interrupt handlers itself (cortex-m-rt's `device` feature INCLUDEs device.x;
    // a PAC's build script provides its own).
    println!("cargo:rerun-if-changed=device.x");
    if manifest_dir.join("device.x").is_file() {
        fs::copy(manifest_dir.join("device.x"), out_dir.join("device.x"))
            .expect("copy device.x into OUT_DIR");
    }
    println!("cargo:rustc-link-search={}", out_dir.display());
    println!("cargo:rustc-link-arg-bins=-Tlink.x");
    // defmt's interned strings live in a section of their own (feature `defmt`).
    if env::var_os("CARGO_FEATURE_DEFMT").is_some() {
        println!("cargo:rustc-link-arg-bins=-Tdefmt.x");
    }
}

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
    let memory = fs::read_to_string(manifest_dir.join("memory.x")).expect("read memory.x");
    fs::write(out_dir.join("memory.x"), signed_updates_ram(&memory)).expect("write memory.x into OUT_DIR");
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

/// RAM a build with `signed-updates` gets at least: the Ed25519 verifier's stack (about 5 KiB at its deepest, the
/// `hil_signed` test measures it) does not fit beside the firmware's data in 8 KiB. Every supported chip has 16 KiB
/// or more; the default build keeps the 8 KiB budget.
const SIGNED_UPDATES_RAM: &str = "16K";

/// `memory.x` with its RAM region raised to [`SIGNED_UPDATES_RAM`] for a build with feature `signed-updates`.
fn signed_updates_ram(memory: &str) -> String {
    if env::var_os("CARGO_FEATURE_SIGNED_UPDATES").is_none() {
        return memory.to_string();
    }
    memory
        .lines()
        .map(|line| {
            let trimmed = line.trim_start();
            if trimmed.starts_with("RAM") && line.contains("LENGTH = 8K") {
                line.replace("LENGTH = 8K", &format!("LENGTH = {SIGNED_UPDATES_RAM}"))
            } else {
                line.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
        + "\n"
}

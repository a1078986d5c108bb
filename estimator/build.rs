//! Sets `cfg(m4_kernel)` for bare-metal hard-float Arm (`thumbv7em-none-eabihf`, …): there `Network::estimate` runs a
//! 6-input network's hidden layer in the hand-written loop of `src/m4.rs`.

use std::env;

fn main() {
    println!("cargo::rerun-if-changed=build.rs");
    println!("cargo::rustc-check-cfg=cfg(m4_kernel)");
    let target = |key: &str| env::var(format!("CARGO_CFG_TARGET_{key}")).unwrap_or_default();
    if target("ARCH") == "arm" && target("ABI") == "eabihf" && target("OS") == "none" {
        println!("cargo::rustc-cfg=m4_kernel");
    }
}

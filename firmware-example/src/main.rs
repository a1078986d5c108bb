//! The firmware: serves joint-angle estimates over UART0 of QEMU's `mps2-an386` (Cortex-M4F).
//!
//! Build and run it with `cargo fw-build` / `cargo fw-run` (see the crate README). On the host this binary is only a
//! stub, so that the workspace builds, tests and lints everywhere.
#![cfg_attr(target_os = "none", no_std, no_main)]

#[cfg(target_os = "none")]
mod fw;

#[cfg(not(target_os = "none"))]
fn main() {
    eprintln!(
        "firmware-example is firmware for thumbv7em-none-eabihf (QEMU mps2-an386): \
         build it with `cargo fw-build` and run it with `cargo fw-run`"
    );
    std::process::exit(2);
}

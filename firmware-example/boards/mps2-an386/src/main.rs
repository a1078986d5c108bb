//! The insideout firmware on QEMU's `mps2-an386` (Cortex-M4F): UART0 (CMSDK APB UART) as the link, the weight
//! slots in SSRAM modelled as NOR flash. Everything else is the portable core (`firmware_example::rt::run`).
//!
//! `cargo fw-build` / `cargo fw-run` (the crate README). On the host this binary is only a stub.
#![cfg_attr(target_os = "none", no_std, no_main)]

// The device vector table.
#[cfg(target_os = "none")]
use board_mps2_an386 as _;

#[cfg(target_os = "none")]
#[cortex_m_rt::entry]
fn main() -> ! {
    use firmware_example::rt::{cmsdk_uart::Uart, console, ram_flash::MappedRamNor};
    let Some(core) = cortex_m::Peripherals::take() else {
        console::exit_failure()
    };
    // SAFETY: UART0 of mps2-an386 (RX interrupt 0); this is its only driver.
    let link = unsafe { Uart::new(0x4000_4000, 0) };
    // SAFETY: memory.x reserves BLOB and BLOB_B for the slots; nothing else touches them.
    let flash = unsafe { MappedRamNor::new() };
    firmware_example::rt::run(firmware_example::Board::Mps2An386, link, flash, core.SYST)
}

#[cfg(not(target_os = "none"))]
fn main() {
    eprintln!(
        "board-mps2-an386 is firmware for thumbv7em-none-eabihf (QEMU mps2-an386): \
         build it with `cargo fw-build` and run it with `cargo fw-run`"
    );
    std::process::exit(2);
}

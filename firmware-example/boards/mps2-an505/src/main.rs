//! The insideout firmware on QEMU's `mps2-an505` (Cortex-M33 with FPU, secure state): UART0 (CMSDK APB UART,
//! secure alias 0x5020_0000, RX interrupt 32) as the link, the weight slots in SSRAM modelled as NOR flash. The
//! IoT Kit's security controllers need no set-up for secure privileged code. Everything else is the portable core
//! (`firmware_example::rt::run`).
#![cfg_attr(target_os = "none", no_std, no_main)]

// The device vector table.
#[cfg(target_os = "none")]
use board_mps2_an505 as _;

#[cfg(target_os = "none")]
#[cortex_m_rt::entry]
fn main() -> ! {
    use firmware_example::rt::{cmsdk_uart::Uart, console, ram_flash::MappedRamNor};
    let Some(core) = cortex_m::Peripherals::take() else {
        console::exit_failure()
    };
    // SAFETY: UART0 of mps2-an505 (secure alias; RX interrupt 32); this is its only driver.
    let link = unsafe { Uart::new(0x5020_0000, 32) };
    // SAFETY: memory.x reserves BLOB and BLOB_B for the slots; nothing else touches them.
    let flash = unsafe { MappedRamNor::new() };
    firmware_example::rt::run(firmware_example::Board::Mps2An505, link, flash, core.SYST)
}

#[cfg(not(target_os = "none"))]
fn main() {
    eprintln!("board-mps2-an505 is firmware for thumbv8m.main-none-eabihf (QEMU mps2-an505)");
    std::process::exit(2);
}

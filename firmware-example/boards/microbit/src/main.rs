//! The insideout firmware on the BBC micro:bit (nRF51822: Cortex-M0, no FPU, so the estimator runs in soft-float
//! f32, which gives the same bits as an FPU): UART0 as the link, the weight slots in flash through the NVMC.
//! Everything else is the portable core (`firmware_example::rt::run`). QEMU's `microbit` machine models both
//! peripherals, the NVMC's programming included (a word store can only clear bits, an erase sets a page to 0xFF).
#![cfg_attr(target_os = "none", no_std, no_main)]

#[cfg(target_os = "none")]
mod nrf51;

#[cfg(target_os = "none")]
#[cortex_m_rt::entry]
fn main() -> ! {
    use firmware_example::rt::console;
    let (Some(core), Some(device)) = (cortex_m::Peripherals::take(), nrf51_pac::Peripherals::take()) else {
        console::exit_failure()
    };
    let link = nrf51::Uart::new(device.UART0);
    let flash = nrf51::NvmcFlash::new(device.NVMC);
    firmware_example::rt::run(firmware_example::Board::Microbit, link, flash, core.SYST)
}

#[cfg(not(target_os = "none"))]
fn main() {
    eprintln!("board-microbit is firmware for thumbv6m-none-eabi (nRF51822; QEMU microbit)");
    std::process::exit(2);
}

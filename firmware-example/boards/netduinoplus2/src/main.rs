//! The insideout firmware on the STM32F405 (Cortex-M4F at up to 168 MHz; the chip of the ODrive v3 and most FOC
//! boards), on the stm32-rs PAC: USART1 (PA9 TX, PA10 RX) as the link, the weight slots in flash sectors 3 and 4
//! through the flash controller. Everything else is the portable core (`firmware_example::rt::run`).
//!
//! It runs on the reset clock (HSI, 16 MHz) and sets up no PLL: QEMU's `netduinoplus2` does not model the RCC (its
//! registers read 0), so waiting for a PLL to lock would hang there. A real board adds its clock tree before `run`
//! (and the baud-rate divider changes with it). QEMU does not model the flash controller either (the flash is ROM to
//! the CPU), so weight updates are refused there; they are written for the real chip.
#![cfg_attr(target_os = "none", no_std, no_main)]

#[cfg(target_os = "none")]
#[cortex_m_rt::entry]
fn main() -> ! {
    use firmware_example::rt::console;
    let Some(core) = cortex_m::Peripherals::take() else {
        console::exit_failure()
    };
    // SAFETY: the reset handler runs `main` once, and nothing else takes the device peripherals.
    let device = unsafe { stm32f4::stm32f405::Peripherals::steal() };
    let link = board_netduinoplus2::Usart1::new(device.USART1, &device.RCC, &device.GPIOA);
    let flash = board_netduinoplus2::SectorFlash::new(device.FLASH);
    firmware_example::rt::run(firmware_example::Board::NetduinoPlus2, link, flash, core.SYST)
}

#[cfg(not(target_os = "none"))]
fn main() {
    eprintln!("board-netduinoplus2 is firmware for thumbv7em-none-eabihf (STM32F405; QEMU netduinoplus2)");
    std::process::exit(2);
}

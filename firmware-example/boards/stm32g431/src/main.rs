//! The insideout firmware on the STM32G431 (Cortex-M4F at up to 170 MHz; ST's B-G431B-ESC1 motor-control kit), on
//! the stm32-rs PAC: USART2 (PB3 TX, PB4 RX: the kit's ST-LINK virtual COM port) as the link, the weight slots in
//! flash pages through the flash controller. Everything else is the portable core (`firmware_example::rt::run`).
//!
//! It runs on the reset clock (HSI16) and sets up no PLL; a real application adds its clock tree before `run`, and
//! the baud-rate divider changes with it. QEMU has no model of this chip, so this board is built and linked (its size
//! is in ./ci.sh's table), not run; build it without `semihosting` for the kit (a semihosting call without a debugger
//! attached is a HardFault).
#![cfg_attr(target_os = "none", no_std, no_main)]

#[cfg(target_os = "none")]
mod stm32g431;

#[cfg(target_os = "none")]
#[cortex_m_rt::entry]
fn main() -> ! {
    use firmware_example::rt::console;
    let Some(core) = cortex_m::Peripherals::take() else {
        console::exit_failure()
    };
    // SAFETY: the reset handler runs `main` once, and nothing else takes the device peripherals.
    let device = unsafe { stm32g4::stm32g431::Peripherals::steal() };
    let link = stm32g431::Usart2::new(device.USART2, &device.RCC, &device.GPIOB);
    let flash = stm32g431::PageFlash::new(device.FLASH);
    firmware_example::rt::run(firmware_example::Board::Stm32G431, link, flash, core.SYST)
}

#[cfg(not(target_os = "none"))]
fn main() {
    eprintln!("board-stm32g431 is firmware for thumbv7em-none-eabihf (STM32G431, B-G431B-ESC1)");
    std::process::exit(2);
}

//! What the mps2-an386 board's two firmwares share (bare-metal targets only): the device part of the vector table
//! (no PAC describes this FPGA image), the interrupt numbers RTIC needs ([`pac`]), and the CMSDK APB timer that
//! paces the control task ([`Timer`]).
#![no_std]

#[cfg(target_os = "none")]
pub use device::*;

#[cfg(target_os = "none")]
mod device {
    use core::ptr::write_volatile;

    /// The interrupt lines this firmware uses, as an RTIC `device` needs them (`#[rtic::app(device =
    /// board_mps2_an386::pac)]`): the NVIC's priority bits and the `Interrupt` enum.
    pub mod pac {
        /// Priority bits the firmware assumes (QEMU implements 8; a Cortex-M4 has 3 to 8: the top 3 are used).
        pub const NVIC_PRIO_BITS: u8 = 3;

        /// mps2-an386's external interrupts that the firmware binds (AN386: UART0 RX 0, TIMER0 8).
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        #[repr(u16)]
        #[allow(non_camel_case_types, clippy::upper_case_acronyms)]
        pub enum Interrupt {
            /// UART0's receive interrupt.
            UART0RX = 0,
            /// CMSDK APB timer 0.
            TIMER0 = 8,
        }

        /// The name RTIC looks the interrupts up by (as a PAC exports it).
        pub use Interrupt as interrupt;

        // SAFETY: the numbers are mps2-an386's interrupt lines, below the vector table's length.
        unsafe impl cortex_m::interrupt::InterruptNumber for Interrupt {
            fn number(self) -> u16 {
                self as u16
            }
        }
    }

    /// mps2-an386 has 32 external interrupts.
    const VECTOR_COUNT: usize = 32;

    extern "C" {
        fn UART0RX();
        fn TIMER0();
        fn DefaultHandler();
    }

    /// The device part of the vector table (cortex-m-rt's `device` feature): UART0 RX and TIMER0 by name (device.x
    /// sends them to `DefaultHandler` unless a firmware defines them), every other line to `DefaultHandler`.
    #[link_section = ".vector_table.interrupts"]
    #[no_mangle]
    #[used]
    pub static __INTERRUPTS: [unsafe extern "C" fn(); VECTOR_COUNT] = {
        let mut table: [unsafe extern "C" fn(); VECTOR_COUNT] = [DefaultHandler; VECTOR_COUNT];
        table[pac::Interrupt::UART0RX as usize] = UART0RX;
        table[pac::Interrupt::TIMER0 as usize] = TIMER0;
        table
    };

    /// CMSDK APB timer 0 (0x4000_0000, clocked by the 25 MHz system clock in QEMU's mps2-an386).
    pub struct Timer {
        base: usize,
    }

    /// The system clock QEMU gives the mps2-an386's peripherals (Hz).
    pub const PCLK_HZ: u32 = 25_000_000;

    const CTRL: usize = 0x00;
    const RELOAD: usize = 0x08;
    const INTCLEAR: usize = 0x0C;
    const CTRL_ENABLE: u32 = 1 << 0;
    const CTRL_INTERRUPT_ENABLE: u32 = 1 << 3;

    impl Timer {
        /// Starts timer 0 counting down from `PCLK_HZ / rate_hz`, raising TIMER0 at `rate_hz`.
        ///
        /// # Safety
        /// Nothing else may drive timer 0.
        pub unsafe fn start(rate_hz: u32) -> Timer {
            let timer = Timer { base: 0x4000_0000 };
            // SAFETY: timer 0's registers.
            unsafe {
                write_volatile((timer.base + RELOAD) as *mut u32, PCLK_HZ / rate_hz - 1);
                write_volatile(
                    (timer.base + CTRL) as *mut u32,
                    CTRL_ENABLE | CTRL_INTERRUPT_ENABLE,
                );
            }
            timer
        }

        /// Clears the timer's interrupt (first thing in its handler).
        pub fn clear_interrupt(&mut self) {
            // SAFETY: timer 0's register.
            unsafe { write_volatile((self.base + INTCLEAR) as *mut u32, 1) };
        }
    }
}

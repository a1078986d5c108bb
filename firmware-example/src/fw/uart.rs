//! A polling driver for the CMSDK APB UART (UART0 of mps2-an386 at 0x4000_4000).

use core::ptr::{read_volatile, write_volatile};

/// Base address of UART0 on mps2-an386.
pub const UART0_BASE: usize = 0x4000_4000;

const DATA: usize = 0x00;
const STATE: usize = 0x04;
const CTRL: usize = 0x08;
const INTCLEAR: usize = 0x0C;
const BAUDDIV: usize = 0x10;

const STATE_TX_FULL: u32 = 1 << 0;
const STATE_RX_FULL: u32 = 1 << 1;
const CTRL_TX_ENABLE: u32 = 1 << 0;
const CTRL_RX_ENABLE: u32 = 1 << 1;
const CTRL_RX_INTERRUPT_ENABLE: u32 = 1 << 3;
const INT_RX: u32 = 1 << 1;

/// UART0's receive interrupt on mps2-an386 (external interrupt 0).
#[derive(Clone, Copy)]
struct Uart0Rx;

// SAFETY: 0 is UART0's RX interrupt line on mps2-an386, a valid external interrupt number.
unsafe impl cortex_m::interrupt::InterruptNumber for Uart0Rx {
    fn number(self) -> u16 {
        0
    }
}

/// The smallest baud divider the CMSDK UART accepts (QEMU ignores the rate itself).
const MIN_BAUDDIV: u32 = 16;

/// One CMSDK UART, transmitter and receiver enabled, no interrupts.
pub struct Uart {
    base: usize,
}

impl Uart {
    /// Enables the UART at `base`.
    ///
    /// # Safety
    /// `base` must be the address of a CMSDK APB UART that nothing else drives.
    pub unsafe fn new(base: usize) -> Self {
        let uart = Uart { base };
        uart.write_reg(BAUDDIV, MIN_BAUDDIV);
        // The RX interrupt only wakes the core from WFI (interrupts stay masked by PRIMASK; no handler runs), so
        // waiting for a byte does not spin on the UART's registers.
        uart.write_reg(CTRL, CTRL_TX_ENABLE | CTRL_RX_ENABLE | CTRL_RX_INTERRUPT_ENABLE);
        cortex_m::interrupt::disable();
        cortex_m::peripheral::NVIC::unmask(Uart0Rx);
        uart
    }

    fn read_reg(&self, offset: usize) -> u32 {
        // SAFETY: `base` is a CMSDK UART (see `new`); the offsets are its registers.
        unsafe { read_volatile((self.base + offset) as *const u32) }
    }

    fn write_reg(&self, offset: usize, value: u32) {
        // SAFETY: as in `read_reg`.
        unsafe { write_volatile((self.base + offset) as *mut u32, value) }
    }

    /// Sends `bytes`, waiting while the transmit buffer is full.
    pub fn write_all(&self, bytes: &[u8]) {
        for &byte in bytes {
            while self.read_reg(STATE) & STATE_TX_FULL != 0 {}
            self.write_reg(DATA, u32::from(byte));
        }
    }

    /// Waits for one received byte, sleeping (WFI) while none is there.
    pub fn read_byte(&self) -> u8 {
        loop {
            if self.read_reg(STATE) & STATE_RX_FULL != 0 {
                return (self.read_reg(DATA) & 0xFF) as u8;
            }
            // Clear the latched RX interrupt, then sleep until the next one. A byte arriving after the check
            // leaves the interrupt pending, and WFI returns at once.
            self.write_reg(INTCLEAR, INT_RX);
            cortex_m::peripheral::NVIC::unpend(Uart0Rx);
            if self.read_reg(STATE) & STATE_RX_FULL == 0 {
                cortex_m::asm::wfi();
            }
        }
    }
}

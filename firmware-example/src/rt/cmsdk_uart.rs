//! A driver for Arm's CMSDK APB UART, the UART of the MPS2 boards (mps2-an386's UART0 at 0x4000_4000, mps2-an505's
//! at 0x5020_0000 secure), as `embedded-io` Read and Write: polled, sleeping in WFI until a byte arrives (one loop),
//! or split into a receiver for an RX interrupt handler and a transmitter (a control-task firmware).

use core::ptr::{read_volatile, write_volatile};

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

/// A UART's receive interrupt line (an external interrupt number of the board).
#[derive(Clone, Copy)]
struct RxIrq(u16);

// SAFETY: `Uart::new`'s caller vouches that the number is the UART's RX line, below `VECTOR_COUNT`.
unsafe impl cortex_m::interrupt::InterruptNumber for RxIrq {
    fn number(self) -> u16 {
        self.0
    }
}

/// The smallest baud divider the CMSDK UART accepts (QEMU ignores the rate itself).
const MIN_BAUDDIV: u32 = 16;

/// One CMSDK UART, transmitter and receiver enabled, no interrupts.
pub struct Uart {
    base: usize,
    rx_irq: RxIrq,
}

impl Uart {
    /// Enables the UART at `base`, whose receive interrupt is external interrupt `rx_irq` (it only wakes WFI).
    ///
    /// # Safety
    /// `base` must be the address of a CMSDK APB UART that nothing else drives, `rx_irq` its RX interrupt line.
    pub unsafe fn new(base: usize, rx_irq: u16) -> Self {
        // SAFETY: the caller's.
        let uart = unsafe { Self::enable(base, rx_irq) };
        // The RX interrupt only wakes the core from WFI (interrupts stay masked by PRIMASK; no handler runs), so
        // waiting for a byte does not spin on the UART's registers.
        cortex_m::interrupt::disable();
        // SAFETY: interrupts are masked: unmasking the line cannot run a handler.
        unsafe { cortex_m::peripheral::NVIC::unmask(uart.rx_irq) };
        uart
    }

    /// Enables the UART at `base` with its receive interrupt raised for every byte, touching neither PRIMASK nor
    /// the NVIC (for a firmware that handles the interrupt: an RTIC task bound to it, say).
    ///
    /// # Safety
    /// As for [`Uart::new`].
    pub unsafe fn enable(base: usize, rx_irq: u16) -> Self {
        let uart = Uart {
            base,
            rx_irq: RxIrq(rx_irq),
        };
        uart.write_reg(BAUDDIV, MIN_BAUDDIV);
        uart.write_reg(CTRL, CTRL_TX_ENABLE | CTRL_RX_ENABLE | CTRL_RX_INTERRUPT_ENABLE);
        uart
    }

    /// The byte received, if one is there; clears the receive interrupt (call from its handler until `None`).
    pub fn try_read_byte(&self) -> Option<u8> {
        self.write_reg(INTCLEAR, INT_RX);
        if self.read_reg(STATE) & STATE_RX_FULL != 0 {
            Some((self.read_reg(DATA) & 0xFF) as u8)
        } else {
            None
        }
    }

    /// The receiver and the transmitter apart (their registers do not overlap), for two tasks.
    pub fn split(self) -> (UartRx, UartTx) {
        (UartRx(Uart { ..self }), UartTx(self))
    }

    fn read_reg(&self, offset: usize) -> u32 {
        // SAFETY: `base` is a CMSDK UART (see `new`); the offsets are its registers.
        unsafe { read_volatile((self.base + offset) as *const u32) }
    }

    fn write_reg(&self, offset: usize, value: u32) {
        // SAFETY: as in `read_reg`.
        unsafe { write_volatile((self.base + offset) as *mut u32, value) }
    }

    /// Sends one byte, waiting while the transmit buffer is full.
    pub fn write_byte(&self, byte: u8) {
        while self.read_reg(STATE) & STATE_TX_FULL != 0 {}
        self.write_reg(DATA, u32::from(byte));
    }
}

impl super::drivers::PolledRx for Uart {
    fn byte_ready(&self) -> bool {
        self.read_reg(STATE) & STATE_RX_FULL != 0
    }

    fn take_byte(&self) -> u8 {
        (self.read_reg(DATA) & 0xFF) as u8
    }

    fn clear_pending(&self) {
        // The latched RX interrupt, in the UART and in the NVIC.
        self.write_reg(INTCLEAR, INT_RX);
        cortex_m::peripheral::NVIC::unpend(self.rx_irq);
    }
}

/// The receiving half of a [`Uart`] ([`Uart::split`]).
pub struct UartRx(Uart);

impl UartRx {
    /// As [`Uart::try_read_byte`].
    pub fn try_read_byte(&self) -> Option<u8> {
        self.0.try_read_byte()
    }
}

/// The transmitting half of a [`Uart`] ([`Uart::split`]).
pub struct UartTx(Uart);

impl embedded_io::ErrorType for UartTx {
    type Error = core::convert::Infallible;
}

impl embedded_io::Write for UartTx {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Self::Error> {
        for &byte in buf {
            self.0.write_byte(byte);
        }
        Ok(buf.len())
    }

    fn flush(&mut self) -> Result<(), Self::Error> {
        Ok(())
    }
}

impl embedded_io::ErrorType for Uart {
    type Error = core::convert::Infallible;
}

impl embedded_io::Read for Uart {
    /// Sleeps until the first byte, then takes what else has arrived, up to `buf.len()`.
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Self::Error> {
        Ok(super::drivers::read_polled(self, buf))
    }
}

impl embedded_io::Write for Uart {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Self::Error> {
        for &byte in buf {
            self.write_byte(byte);
        }
        Ok(buf.len())
    }

    fn flush(&mut self) -> Result<(), Self::Error> {
        Ok(())
    }
}

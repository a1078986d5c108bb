//! The nRF51's UART0 (polled; its RX event wakes the core from WFI) and its flash behind the NVMC, as
//! `embedded-io` and `embedded-storage` (`SlotFlash`) for the portable core.

use embedded_storage::nor_flash::{ErrorType, NorFlash, NorFlashError, NorFlashErrorKind, ReadNorFlash};
use firmware_example::service::SlotFlash;
use firmware_example::slots::{SLOT_COUNT, SLOT_LEN};
use nrf51_pac::{Interrupt, NVMC, UART0};

/// UART0 on the micro:bit's interface-chip pins (P0.24 TX, P0.25 RX), 115 200 baud, 8N1.
pub struct Uart {
    uart: UART0,
}

/// PSEL values of the micro:bit's USB-serial pins.
const TX_PIN: u32 = 24;
const RX_PIN: u32 = 25;
/// BAUDRATE for 115 200 baud (nRF51 reference manual).
const BAUD_115200: u32 = 0x01D7_E000;

impl Uart {
    /// Enables UART0, starts its receiver and transmitter, and lets its RX event wake WFI (interrupts stay
    /// masked by PRIMASK: no handler runs).
    pub fn new(uart: UART0) -> Uart {
        // SAFETY (every `bits` below): the values are the reference manual's for these registers.
        uart.pseltxd.write(|w| unsafe { w.bits(TX_PIN) });
        uart.pselrxd.write(|w| unsafe { w.bits(RX_PIN) });
        uart.baudrate.write(|w| unsafe { w.bits(BAUD_115200) });
        uart.enable.write(|w| w.enable().enabled());
        uart.intenset.write(|w| w.rxdrdy().set_bit());
        uart.tasks_startrx.write(|w| unsafe { w.bits(1) });
        uart.tasks_starttx.write(|w| unsafe { w.bits(1) });
        cortex_m::interrupt::disable();
        // SAFETY: interrupts are masked (PRIMASK); the line only wakes WFI.
        unsafe { cortex_m::peripheral::NVIC::unmask(Interrupt::UART0) };
        Uart { uart }
    }

    fn rx_event(&self) -> bool {
        self.uart.events_rxdrdy.read().bits() != 0
    }

    fn rx_byte(&self) -> u8 {
        // Clear the event before reading RXD, so that a byte behind it in the FIFO raises it again.
        self.uart.events_rxdrdy.write(|w| unsafe { w.bits(0) });
        self.uart.rxd.read().rxd().bits()
    }
}

impl embedded_io::ErrorType for Uart {
    type Error = core::convert::Infallible;
}

impl embedded_io::Read for Uart {
    /// Sleeps (WFI) until the first byte, then takes what else has arrived, up to `buf.len()`.
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Self::Error> {
        Ok(firmware_example::rt::drivers::read_polled(self, buf))
    }
}

impl firmware_example::rt::drivers::PolledRx for Uart {
    fn byte_ready(&self) -> bool {
        self.rx_event()
    }

    fn take_byte(&self) -> u8 {
        self.rx_byte()
    }

    fn clear_pending(&self) {
        cortex_m::peripheral::NVIC::unpend(Interrupt::UART0);
    }
}

impl embedded_io::Write for Uart {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Self::Error> {
        for &byte in buf {
            self.uart.events_txdrdy.write(|w| unsafe { w.bits(0) });
            self.uart.txd.write(|w| unsafe { w.txd().bits(byte) });
            while self.uart.events_txdrdy.read().bits() == 0 {}
        }
        Ok(buf.len())
    }

    fn flush(&mut self) -> Result<(), Self::Error> {
        Ok(())
    }
}

extern "C" {
    /// First byte of slot A (memory.x; slot B follows it).
    static __weight_blob_start: u8;
}

/// The flash page the NVMC erases.
const PAGE_LEN: usize = 1024;

/// Out of range or misaligned.
#[derive(Debug, Clone, Copy)]
pub struct FlashError;

impl NorFlashError for FlashError {
    fn kind(&self) -> NorFlashErrorKind {
        NorFlashErrorKind::OutOfBounds
    }
}

/// The two slots in the nRF51's flash, written through the NVMC: erase by 1 KiB pages, program by aligned words.
pub struct NvmcFlash {
    nvmc: NVMC,
    base: *mut u8,
}

impl NvmcFlash {
    /// The slots from `__weight_blob_start` on.
    pub fn new(nvmc: NVMC) -> NvmcFlash {
        NvmcFlash {
            nvmc,
            base: core::ptr::addr_of!(__weight_blob_start) as *mut u8,
        }
    }

    fn check(offset: u32, len: usize, align: usize) -> Result<usize, FlashError> {
        firmware_example::rt::drivers::checked_range(offset, len, align, SLOT_COUNT * SLOT_LEN)
            .ok_or(FlashError)
    }

    fn wait_ready(&self) {
        while self.nvmc.ready.read().bits() == 0 {}
    }
}

impl SlotFlash for NvmcFlash {
    fn slot(&self, slot: usize) -> &[u8] {
        // SAFETY: the slots are flash reserved for this driver (memory.x); the slice is read while no write is in
        // progress (the firmware is single-threaded).
        unsafe { core::slice::from_raw_parts(self.base.add(slot * SLOT_LEN), SLOT_LEN) }
    }
}

impl ErrorType for NvmcFlash {
    type Error = FlashError;
}

impl ReadNorFlash for NvmcFlash {
    const READ_SIZE: usize = 1;

    fn read(&mut self, offset: u32, bytes: &mut [u8]) -> Result<(), FlashError> {
        let start = Self::check(offset, bytes.len(), 1)?;
        // SAFETY: in range (checked above); the slots are reserved for this driver.
        unsafe { firmware_example::rt::drivers::read_mapped(self.base, start, bytes) };
        Ok(())
    }

    fn capacity(&self) -> usize {
        SLOT_COUNT * SLOT_LEN
    }
}

impl NorFlash for NvmcFlash {
    const WRITE_SIZE: usize = 4;
    const ERASE_SIZE: usize = PAGE_LEN;

    fn erase(&mut self, from: u32, to: u32) -> Result<(), FlashError> {
        if to < from {
            return Err(FlashError);
        }
        let start = Self::check(from, (to - from) as usize, PAGE_LEN)?;
        self.nvmc.config.write(|w| w.wen().een());
        for page in (start..to as usize).step_by(PAGE_LEN) {
            // SAFETY: the address of a page of the slots (in range, page-aligned: checked above).
            let address = unsafe { self.base.add(page) } as u32;
            self.nvmc.erasepage().write(|w| unsafe { w.bits(address) });
            self.wait_ready();
        }
        self.nvmc.config.write(|w| w.wen().ren());
        Ok(())
    }

    fn write(&mut self, offset: u32, bytes: &[u8]) -> Result<(), FlashError> {
        let start = Self::check(offset, bytes.len(), Self::WRITE_SIZE)?;
        self.nvmc.config.write(|w| w.wen().wen());
        for (k, word) in bytes.chunks_exact(4).enumerate() {
            let value = u32::from_le_bytes([word[0], word[1], word[2], word[3]]);
            // SAFETY: in range and word-aligned (checked above); the NVMC programs one word per store (the
            // nRF51 faults on byte stores to flash).
            unsafe { core::ptr::write_volatile(self.base.add(start + 4 * k).cast::<u32>(), value) };
            self.wait_ready();
        }
        self.nvmc.config.write(|w| w.wen().ren());
        Ok(())
    }
}

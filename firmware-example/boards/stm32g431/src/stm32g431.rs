//! The STM32G431's USART2 (polled; its RXNE interrupt wakes the core from WFI) and its flash pages behind the flash
//! controller, as `embedded-io` and `embedded-storage` (`SlotFlash`) for the portable core.

use embedded_storage::nor_flash::{ErrorType, NorFlash, NorFlashError, NorFlashErrorKind, ReadNorFlash};
use firmware_example::service::SlotFlash;
use firmware_example::slots::{SLOT_COUNT, SLOT_LEN};
use stm32g4::stm32g431::{Interrupt, FLASH, GPIOB, RCC, USART2};

/// USARTDIV for 115 200 baud from the 16 MHz reset clock (HSI16), oversampling by 16 (RM0440).
const BRR_115200_AT_16_MHZ: u16 = 139;

/// USART2 on PB3 (TX) and PB4 (RX), 115 200 baud, 8N1.
pub struct Usart2 {
    usart: USART2,
}

impl Usart2 {
    /// Clocks GPIOB and USART2, puts PB3/PB4 on alternate function 7, and enables the USART with its RX interrupt
    /// (interrupts stay masked by PRIMASK: the line only wakes WFI).
    pub fn new(usart: USART2, rcc: &RCC, gpiob: &GPIOB) -> Usart2 {
        rcc.ahb2enr().modify(|_, w| w.gpioben().enabled());
        rcc.apb1enr1().modify(|_, w| w.usart2en().enabled());
        gpiob
            .moder()
            .modify(|_, w| w.moder3().alternate().moder4().alternate());
        gpiob.afrl().modify(|_, w| w.afrl3().af7().afrl4().af7());
        // SAFETY: a valid divider (the reference manual's).
        usart
            .brr()
            .write(|w| unsafe { w.bits(u32::from(BRR_115200_AT_16_MHZ)) });
        usart
            .cr1()
            .write(|w| w.ue().enabled().te().enabled().re().enabled().rxneie().enabled());
        cortex_m::interrupt::disable();
        // SAFETY: interrupts are masked (PRIMASK); the line only wakes WFI.
        unsafe { cortex_m::peripheral::NVIC::unmask(Interrupt::USART2) };
        Usart2 { usart }
    }

    fn rx_ready(&self) -> bool {
        self.usart.isr().read().rxne().bit_is_set()
    }

    fn rx_byte(&self) -> u8 {
        // Reading RDR clears RXNE (and lowers the interrupt line).
        (self.usart.rdr().read().bits() & 0xFF) as u8
    }
}

impl embedded_io::ErrorType for Usart2 {
    type Error = core::convert::Infallible;
}

impl embedded_io::Read for Usart2 {
    /// Sleeps (WFI) until the first byte, then takes what else has arrived, up to `buf.len()`.
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Self::Error> {
        Ok(firmware_example::rt::drivers::read_polled(self, buf))
    }
}

impl firmware_example::rt::drivers::PolledRx for Usart2 {
    fn byte_ready(&self) -> bool {
        Usart2::rx_ready(self)
    }

    fn take_byte(&self) -> u8 {
        Usart2::rx_byte(self)
    }

    fn clear_pending(&self) {
        cortex_m::peripheral::NVIC::unpend(Interrupt::USART2);
    }
}

impl embedded_io::Write for Usart2 {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Self::Error> {
        for &byte in buf {
            while self.usart.isr().read().txe().bit_is_clear() {}
            // SAFETY: any byte is a valid TDR value.
            self.usart.tdr().write(|w| unsafe { w.bits(u32::from(byte)) });
        }
        Ok(buf.len())
    }

    fn flush(&mut self) -> Result<(), Self::Error> {
        while self.usart.isr().read().tc().bit_is_clear() {}
        Ok(())
    }
}

extern "C" {
    /// First byte of slot A (memory.x; slot B follows it).
    static __weight_blob_start: u8;
}

/// The flash page of the STM32G431 (single bank).
const PAGE_LEN: usize = 2048;
/// The flash's address, to number pages.
const FLASH_BASE: usize = 0x0800_0000;
/// The flash controller's unlock sequence (RM0440 §3.3.5).
const UNLOCK_KEYS: [u32; 2] = [0x4567_0123, 0xCDEF_89AB];

/// Why the flash controller refused an operation.
#[derive(Debug, Clone, Copy)]
pub enum FlashError {
    /// Out of the slots' pages, or not aligned to the write or erase size.
    OutOfBounds,
    /// The controller raised an error flag (PROGERR, WRPERR, PGAERR, SIZERR, PGSERR, MISSERR, FASTERR).
    Controller,
}

impl NorFlashError for FlashError {
    fn kind(&self) -> NorFlashErrorKind {
        match self {
            FlashError::OutOfBounds => NorFlashErrorKind::OutOfBounds,
            FlashError::Controller => NorFlashErrorKind::Other,
        }
    }
}

/// The two slots in flash pages, written through the flash controller: erase by 2 KiB page, program by aligned
/// 64-bit double words (the G4's programming unit, so a `WRITE_SIZE` of 8).
pub struct PageFlash {
    flash: FLASH,
    base: *mut u8,
}

impl PageFlash {
    /// The slots from `__weight_blob_start` on.
    pub fn new(flash: FLASH) -> PageFlash {
        PageFlash {
            flash,
            base: core::ptr::addr_of!(__weight_blob_start) as *mut u8,
        }
    }

    fn check(offset: u32, len: usize, align: usize) -> Result<usize, FlashError> {
        firmware_example::rt::drivers::checked_range(offset, len, align, SLOT_COUNT * SLOT_LEN)
            .ok_or(FlashError::OutOfBounds)
    }

    fn unlock(&self) {
        if self.flash.cr().read().lock().bit_is_set() {
            for key in UNLOCK_KEYS {
                // SAFETY: the reference manual's key sequence.
                self.flash.keyr().write(|w| unsafe { w.keyr().bits(key) });
            }
        }
    }

    fn lock(&self) {
        self.flash.cr().modify(|_, w| w.lock().set_bit());
    }

    /// Waits for the controller, then reports (and clears, by writing them back) its error flags.
    fn finish(&self) -> Result<(), FlashError> {
        while self.flash.sr().read().bsy().bit_is_set() {}
        let sr = self.flash.sr().read();
        let failed = sr.progerr().bit_is_set()
            || sr.wrperr().bit_is_set()
            || sr.pgaerr().bit_is_set()
            || sr.sizerr().bit_is_set()
            || sr.pgserr().bit_is_set()
            || sr.miserr().bit_is_set()
            || sr.fasterr().bit_is_set();
        // SAFETY: the flags clear by writing 1; writing back what was read clears what was set.
        self.flash.sr().write(|w| unsafe { w.bits(sr.bits()) });
        if failed {
            Err(FlashError::Controller)
        } else {
            Ok(())
        }
    }
}

impl SlotFlash for PageFlash {
    fn slot(&self, slot: usize) -> &[u8] {
        // SAFETY: the slots' pages are reserved for this driver (memory.x); the slice is read while no write is in
        // progress (the firmware is single-threaded).
        unsafe { core::slice::from_raw_parts(self.base.add(slot * SLOT_LEN), SLOT_LEN) }
    }
}

impl ErrorType for PageFlash {
    type Error = FlashError;
}

impl ReadNorFlash for PageFlash {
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

impl NorFlash for PageFlash {
    const WRITE_SIZE: usize = 8;
    const ERASE_SIZE: usize = PAGE_LEN;

    fn erase(&mut self, from: u32, to: u32) -> Result<(), FlashError> {
        if to < from {
            return Err(FlashError::OutOfBounds);
        }
        let start = Self::check(from, (to - from) as usize, PAGE_LEN)?;
        self.unlock();
        let mut result = Ok(());
        for page in (start..to as usize).step_by(PAGE_LEN) {
            // SAFETY: in range (checked above).
            let address = unsafe { self.base.add(page) } as usize;
            let number = ((address - FLASH_BASE) / PAGE_LEN) as u8;
            // SAFETY: the number of a page of the slots.
            self.flash
                .cr()
                .modify(|_, w| unsafe { w.per().set_bit().pnb().bits(number) });
            self.flash.cr().modify(|_, w| w.strt().set_bit());
            result = self.finish();
            self.flash.cr().modify(|_, w| w.per().clear_bit());
            if result.is_err() {
                break;
            }
        }
        self.lock();
        result
    }

    fn write(&mut self, offset: u32, bytes: &[u8]) -> Result<(), FlashError> {
        let start = Self::check(offset, bytes.len(), Self::WRITE_SIZE)?;
        self.unlock();
        self.flash.cr().modify(|_, w| w.pg().set_bit());
        let mut result = Ok(());
        for (k, double) in bytes.chunks_exact(8).enumerate() {
            let low = u32::from_le_bytes([double[0], double[1], double[2], double[3]]);
            let high = u32::from_le_bytes([double[4], double[5], double[6], double[7]]);
            let at = start + 8 * k;
            // SAFETY: in range and double-word-aligned (checked above); with PG set, the controller programs the
            // double word once both halves are written, low word first.
            unsafe {
                core::ptr::write_volatile(self.base.add(at).cast::<u32>(), low);
                core::ptr::write_volatile(self.base.add(at + 4).cast::<u32>(), high);
            }
            result = self.finish();
            if result.is_err() {
                break;
            }
        }
        self.flash.cr().modify(|_, w| w.pg().clear_bit());
        self.lock();
        result
    }
}

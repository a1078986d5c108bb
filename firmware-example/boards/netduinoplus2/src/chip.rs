//! The STM32F405's USART1 (polled, its RXNE interrupt waking the core from WFI; or split for an RX interrupt task),
//! its flash sectors 3 and 4 behind the flash controller, as `embedded-io` and `embedded-storage` (`SlotFlash`) for
//! the portable core, and TIM2 as the control task's clock.

use embedded_storage::nor_flash::{ErrorType, NorFlash, NorFlashError, NorFlashErrorKind, ReadNorFlash};
use firmware_example::service::SlotFlash;
use firmware_example::slots::{SLOT_COUNT, SLOT_LEN};
use stm32f4::stm32f405::{Interrupt, FLASH, GPIOA, RCC, TIM2, USART1};

/// USARTDIV for 115 200 baud from the 16 MHz reset clock (HSI): 8.6875, mantissa 8, fraction 11/16 (RM0090).
const BRR_115200_AT_16_MHZ: u16 = 0x8B;

/// USART1 on PA9 (TX) and PA10 (RX), 115 200 baud, 8N1.
pub struct Usart1 {
    usart: USART1,
}

impl Usart1 {
    /// Clocks GPIOA and USART1, puts PA9/PA10 on alternate function 7, and enables the USART with its RX interrupt
    /// (interrupts stay masked by PRIMASK: the line only wakes WFI).
    pub fn new(usart: USART1, rcc: &RCC, gpioa: &GPIOA) -> Usart1 {
        let usart = Self::enable(usart, rcc, gpioa);
        cortex_m::interrupt::disable();
        // SAFETY: interrupts are masked (PRIMASK); the line only wakes WFI.
        unsafe { cortex_m::peripheral::NVIC::unmask(Interrupt::USART1) };
        usart
    }

    /// The same set-up without touching PRIMASK or the NVIC (for a firmware that handles the RX interrupt: an RTIC
    /// task bound to USART1).
    pub fn enable(usart: USART1, rcc: &RCC, gpioa: &GPIOA) -> Usart1 {
        rcc.ahb1enr().modify(|_, w| w.gpioaen().enabled());
        rcc.apb2enr().modify(|_, w| w.usart1en().enabled());
        gpioa
            .moder()
            .modify(|_, w| w.moder9().alternate().moder10().alternate());
        gpioa.afrh().modify(|_, w| w.afrh9().af7().afrh10().af7());
        // SAFETY: a valid divider (the reference manual's).
        usart.brr().write(|w| unsafe { w.bits(BRR_115200_AT_16_MHZ) });
        usart
            .cr1()
            .write(|w| w.ue().enabled().te().enabled().re().enabled().rxneie().enabled());
        Usart1 { usart }
    }

    /// The byte received, if one is there (reading it clears the RX interrupt).
    pub fn try_read_byte(&self) -> Option<u8> {
        self.rx_ready().then(|| self.rx_byte())
    }

    /// The receiver and the transmitter apart, for two tasks.
    pub fn split(self) -> (Usart1, Usart1Tx) {
        // SAFETY: the transmitter only writes DR (the transmit data register behind it) and reads TXE/TC, the
        // receiver only reads DR (the receive data register) and RXNE: no register field is shared.
        let tx = Usart1Tx(Usart1 {
            usart: unsafe { USART1::steal() },
        });
        (self, tx)
    }

    fn rx_ready(&self) -> bool {
        self.usart.sr().read().rxne().bit_is_set()
    }

    fn rx_byte(&self) -> u8 {
        // Reading DR clears RXNE (and lowers the interrupt line).
        (self.usart.dr().read().bits() & 0xFF) as u8
    }
}

impl embedded_io::ErrorType for Usart1 {
    type Error = core::convert::Infallible;
}

impl embedded_io::Read for Usart1 {
    /// Sleeps (WFI) until the first byte, then takes what else has arrived, up to `buf.len()`.
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Self::Error> {
        Ok(firmware_example::rt::drivers::read_polled(self, buf))
    }
}

impl firmware_example::rt::drivers::PolledRx for Usart1 {
    fn byte_ready(&self) -> bool {
        Usart1::rx_ready(self)
    }

    fn take_byte(&self) -> u8 {
        Usart1::rx_byte(self)
    }

    fn clear_pending(&self) {
        cortex_m::peripheral::NVIC::unpend(Interrupt::USART1);
    }
}

impl embedded_io::Write for Usart1 {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Self::Error> {
        for &byte in buf {
            while self.usart.sr().read().txe().bit_is_clear() {}
            // SAFETY: any byte is a valid DR value.
            self.usart.dr().write(|w| unsafe { w.bits(u16::from(byte)) });
        }
        Ok(buf.len())
    }

    fn flush(&mut self) -> Result<(), Self::Error> {
        while self.usart.sr().read().tc().bit_is_clear() {}
        Ok(())
    }
}

/// The transmitting half of [`Usart1`] ([`Usart1::split`]).
pub struct Usart1Tx(Usart1);

impl embedded_io::ErrorType for Usart1Tx {
    type Error = core::convert::Infallible;
}

impl embedded_io::Write for Usart1Tx {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Self::Error> {
        embedded_io::Write::write(&mut self.0, buf)
    }

    fn flush(&mut self) -> Result<(), Self::Error> {
        embedded_io::Write::flush(&mut self.0)
    }
}

/// The clock of TIM2 (Hz): the APB1 timer clock, 16 MHz at reset (HSI, no prescaler); set it to the clock tree's
/// (84 MHz on an F405 at 168 MHz). QEMU 7.2's model of this timer never raises a periodic update interrupt (it
/// re-arms at the current time plus the absolute time of the next hit), so the control firmware is not run there.
pub const TIM2_CLOCK_HZ: u32 = 16_000_000;

/// TIM2 counting at 1 MHz and overflowing at the control task's rate (its update interrupt, TIM2 line 28).
pub struct Tim2 {
    timer: TIM2,
}

impl Tim2 {
    /// Clocks TIM2 and starts it, raising its update interrupt `rate_hz` times a second.
    pub fn start(timer: TIM2, rcc: &RCC, rate_hz: u32) -> Tim2 {
        rcc.apb1enr().modify(|_, w| w.tim2en().enabled());
        // SAFETY (the `bits` below): a 1 MHz count (a 16-bit prescaler) and a 32-bit period.
        timer
            .psc()
            .write(|w| unsafe { w.bits(TIM2_CLOCK_HZ / 1_000_000 - 1) });
        timer.arr().write(|w| unsafe { w.bits(1_000_000 / rate_hz - 1) });
        timer.dier().write(|w| w.uie().enabled());
        timer.cr1().write(|w| w.cen().enabled());
        Tim2 { timer }
    }

    /// Clears the update interrupt (first thing in its handler).
    pub fn clear_interrupt(&mut self) {
        self.timer.sr().modify(|_, w| w.uif().clear_bit());
    }
}

extern "C" {
    /// First byte of slot A: sector 3 (memory.x; slot B is sector 4, right after it).
    static __weight_blob_start: u8;
}

/// The slots' stride: sector 3 of the STM32F405 is 16 KiB (sector 4, slot B, is 64 KiB, of which the slot uses
/// the first 16).
const SECTOR_LEN: usize = 16 * 1024;
/// The flash controller's sector number of slot A.
const FIRST_SLOT_SECTOR: u8 = 3;
/// The flash controller's unlock sequence (RM0090 §3.5.1).
const UNLOCK_KEYS: [u32; 2] = [0x4567_0123, 0xCDEF_89AB];

/// Why the flash controller refused an operation (out of range or misaligned, or an error flag it raised).
#[derive(Debug, Clone, Copy)]
pub enum FlashError {
    /// Out of the slots' sectors, or not aligned to the write or erase size.
    OutOfBounds,
    /// The controller raised PGSERR, PGPERR, PGAERR or WRPERR.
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

/// The two slots in sectors 3 and 4, written through the flash controller: erase by sector (16 and 64 KiB), program
/// by aligned 32-bit words (PSIZE ×32, for a supply of 2.7–3.6 V). The CPU stalls its fetches from flash while the
/// controller erases (about 0.3 s a 16 KiB sector, 0.6 s the 64 KiB one): a control loop must not depend on meeting
/// its deadline during an update.
pub struct SectorFlash {
    flash: FLASH,
    base: *mut u8,
}

impl SectorFlash {
    /// The slots from `__weight_blob_start` on.
    pub fn new(flash: FLASH) -> SectorFlash {
        SectorFlash {
            flash,
            base: core::ptr::addr_of!(__weight_blob_start) as *mut u8,
        }
    }

    fn check(offset: u32, len: usize, align: usize) -> Result<usize, FlashError> {
        firmware_example::rt::drivers::checked_range(offset, len, align, SLOT_COUNT * SECTOR_LEN)
            .ok_or(FlashError::OutOfBounds)
    }

    fn unlock(&self) {
        if self.flash.cr().read().lock().bit_is_set() {
            for key in UNLOCK_KEYS {
                // SAFETY: the reference manual's key sequence.
                self.flash.keyr().write(|w| unsafe { w.key().bits(key) });
            }
        }
    }

    fn lock(&self) {
        self.flash.cr().modify(|_, w| w.lock().set_bit());
    }

    /// Waits for the controller, then reports (and clears) its error flags.
    fn finish(&self) -> Result<(), FlashError> {
        while self.flash.sr().read().bsy().bit_is_set() {}
        let sr = self.flash.sr().read();
        let failed = sr.pgserr().bit_is_set()
            || sr.pgperr().bit_is_set()
            || sr.pgaerr().bit_is_set()
            || sr.wrperr().bit_is_set();
        self.flash.sr().write(|w| {
            w.pgserr()
                .clear_bit_by_one()
                .pgperr()
                .clear_bit_by_one()
                .pgaerr()
                .clear_bit_by_one()
                .wrperr()
                .clear_bit_by_one()
        });
        if failed {
            Err(FlashError::Controller)
        } else {
            Ok(())
        }
    }
}

impl SlotFlash for SectorFlash {
    const SLOT_STRIDE: u32 = SECTOR_LEN as u32;

    fn slot(&self, slot: usize) -> &[u8] {
        // SAFETY: the slots' sectors are reserved for this driver (memory.x); the slice is read while no write is in
        // progress (the firmware is single-threaded).
        unsafe { core::slice::from_raw_parts(self.base.add(slot * SECTOR_LEN), SLOT_LEN) }
    }
}

impl ErrorType for SectorFlash {
    type Error = FlashError;
}

impl ReadNorFlash for SectorFlash {
    const READ_SIZE: usize = 1;

    fn read(&mut self, offset: u32, bytes: &mut [u8]) -> Result<(), FlashError> {
        let start = Self::check(offset, bytes.len(), 1)?;
        // SAFETY: in range (checked above); the slots are reserved for this driver.
        unsafe { firmware_example::rt::drivers::read_mapped(self.base, start, bytes) };
        Ok(())
    }

    fn capacity(&self) -> usize {
        SLOT_COUNT * SECTOR_LEN
    }
}

impl NorFlash for SectorFlash {
    const WRITE_SIZE: usize = 4;
    const ERASE_SIZE: usize = SECTOR_LEN;

    fn erase(&mut self, from: u32, to: u32) -> Result<(), FlashError> {
        if to < from {
            return Err(FlashError::OutOfBounds);
        }
        let start = Self::check(from, (to - from) as usize, SECTOR_LEN)?;
        self.unlock();
        let mut result = Ok(());
        for sector in (start..to as usize).step_by(SECTOR_LEN) {
            let number = FIRST_SLOT_SECTOR + (sector / SECTOR_LEN) as u8;
            // SAFETY: a sector number of the slots (3 or 4).
            self.flash
                .cr()
                .modify(|_, w| unsafe { w.psize().psize32().ser().set_bit().snb().bits(number) });
            self.flash.cr().modify(|_, w| w.strt().set_bit());
            result = self.finish();
            self.flash.cr().modify(|_, w| w.ser().clear_bit());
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
        self.flash.cr().modify(|_, w| w.psize().psize32().pg().set_bit());
        let mut result = Ok(());
        for (k, word) in bytes.chunks_exact(4).enumerate() {
            let value = u32::from_le_bytes([word[0], word[1], word[2], word[3]]);
            // SAFETY: in range and word-aligned (checked above); with PG set, the controller programs the word.
            unsafe { core::ptr::write_volatile(self.base.add(start + 4 * k).cast::<u32>(), value) };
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

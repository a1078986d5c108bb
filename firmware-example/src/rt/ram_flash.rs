//! The two weight-blob slots as `embedded-storage` NOR flash over plain RAM, for QEMU boards whose "flash" is
//! SSRAM (mps2-an386, mps2-an505): this driver models NOR semantics itself — erase sets a 4 KiB sector to 0xFF, a
//! write can only clear bits and goes in aligned 4-byte words. A board with real flash implements
//! [`SlotFlash`] with its flash controller's driver instead (README: porting); the update logic only sees the
//! traits.

use crate::service::SlotFlash;
use crate::slots::{SLOT_COUNT, SLOT_LEN};
use embedded_storage::nor_flash::{ErrorType, NorFlash, NorFlashError, NorFlashErrorKind, ReadNorFlash};

extern "C" {
    /// First byte of slot A (the board's memory.x).
    static __weight_blob_start: u8;
}

/// Out of range or misaligned.
#[derive(Debug, Clone, Copy)]
pub struct FlashError;

impl NorFlashError for FlashError {
    fn kind(&self) -> NorFlashErrorKind {
        NorFlashErrorKind::OutOfBounds
    }
}

/// Both slots, `SLOT_COUNT * SLOT_LEN` bytes from slot A's start (slot B follows it in memory.x).
pub struct MappedRamNor {
    base: *mut u8,
}

// SAFETY: the pointer is the slots' fixed address; `new`'s contract makes this the only handle on them, so moving
// it to another task (an RTIC resource) shares nothing.
unsafe impl Send for MappedRamNor {}

impl MappedRamNor {
    /// The two slots from `__weight_blob_start` on (memory.x places slot B right after slot A).
    ///
    /// # Safety
    /// The slots must be RAM that nothing else writes, and only one `MappedRamNor` may exist.
    pub unsafe fn new() -> MappedRamNor {
        MappedRamNor {
            base: core::ptr::addr_of!(__weight_blob_start) as *mut u8,
        }
    }

    fn check(&self, offset: u32, len: usize, align: usize) -> Result<usize, FlashError> {
        super::drivers::checked_range(offset, len, align, SLOT_COUNT * SLOT_LEN).ok_or(FlashError)
    }
}

impl SlotFlash for MappedRamNor {
    fn slot(&self, slot: usize) -> &[u8] {
        // SAFETY: the slots are reserved for this driver (nothing is linked there); the slice is read while no write
        // is in progress (the firmware is single-threaded, without interrupts that write).
        unsafe { core::slice::from_raw_parts(self.base.add(slot * SLOT_LEN), SLOT_LEN) }
    }
}

impl ErrorType for MappedRamNor {
    type Error = FlashError;
}

impl ReadNorFlash for MappedRamNor {
    const READ_SIZE: usize = 1;

    fn read(&mut self, offset: u32, bytes: &mut [u8]) -> Result<(), FlashError> {
        let start = self.check(offset, bytes.len(), 1)?;
        // SAFETY: in range (checked above); the slots are reserved for this driver.
        unsafe { super::drivers::read_mapped(self.base, start, bytes) };
        Ok(())
    }

    fn capacity(&self) -> usize {
        SLOT_COUNT * SLOT_LEN
    }
}

impl NorFlash for MappedRamNor {
    const WRITE_SIZE: usize = 4;
    const ERASE_SIZE: usize = SLOT_LEN;

    fn erase(&mut self, from: u32, to: u32) -> Result<(), FlashError> {
        let start = self.check(from, to.saturating_sub(from) as usize, Self::ERASE_SIZE)?;
        if to < from {
            return Err(FlashError);
        }
        for k in (start..to as usize).step_by(4) {
            // SAFETY: in range and word-aligned (checked above).
            unsafe { core::ptr::write_volatile(self.base.add(k).cast::<u32>(), u32::MAX) };
        }
        Ok(())
    }

    fn write(&mut self, offset: u32, bytes: &[u8]) -> Result<(), FlashError> {
        let start = self.check(offset, bytes.len(), Self::WRITE_SIZE)?;
        for (k, word) in bytes.chunks_exact(4).enumerate() {
            let at = start + 4 * k;
            let value = u32::from_le_bytes([word[0], word[1], word[2], word[3]]);
            // SAFETY: in range and word-aligned (checked above). One word per store, as NOR programming goes.
            unsafe {
                let p = self.base.add(at).cast::<u32>();
                core::ptr::write_volatile(p, core::ptr::read_volatile(p) & value);
            }
        }
        Ok(())
    }
}

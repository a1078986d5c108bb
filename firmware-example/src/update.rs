//! The weight-update state machine behind `Request::UpdateBegin`, `UpdateChunk` and `UpdateCommit`, over any
//! `embedded-storage` [`NorFlash`] (erase before write, aligned writes): the QEMU memory in the firmware, a real
//! board's flash driver after porting, a RAM mock in the tests.
//!
//! 1. `begin` erases the target slot (the inactive one) and expects `length` bytes with CRC-32 `crc32`;
//! 2. `chunk` writes chunks in order after the slot header's space (a repeat of the last chunk, as a host that
//!    lost the reply resends it, is acknowledged again without writing);
//! 3. `finish` checks that every byte arrived and the CRC matches; the caller then decodes the blob in full (into
//!    its spare model) and only then calls `write_header`, which makes the slot valid (see [`crate::slots`]).

use embedded_storage::nor_flash::NorFlash;
use serde::{Deserialize, Serialize};

use crate::fault::BlobFault;
use crate::slots::{SlotHeader, SLOT_HEADER_LEN, SLOT_LEN};
use estimator::crc::crc32_update;

/// Blob bytes per `UpdateChunk` (a multiple of every usual write size; the chunk request fits a frame).
pub const CHUNK_LEN: usize = 32;

/// The largest blob a slot takes.
pub const MAX_BLOB_LEN: u32 = (SLOT_LEN - SLOT_HEADER_LEN) as u32;

/// Why an update step was refused. The old model keeps serving in every case.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum UpdateError {
    /// A chunk or commit without a `UpdateBegin` (or after the transfer ended).
    NotStarted,
    /// The announced length is 0 or larger than a slot takes.
    BadLength {
        /// The largest blob a slot takes.
        max: u32,
    },
    /// A chunk at another offset than the next one (chunks go in order).
    OutOfOrder {
        /// The offset the firmware expects next.
        expected: u32,
    },
    /// A chunk longer than [`CHUNK_LEN`], not a multiple of the write size before the last, or past the length.
    BadChunk,
    /// A commit before every byte arrived.
    Incomplete {
        /// Bytes received.
        received: u32,
        /// Bytes announced.
        expected: u32,
    },
    /// The bytes received do not have the announced CRC-32.
    BadCrc {
        /// The CRC announced by `UpdateBegin`.
        expected: u32,
        /// The CRC of the bytes received.
        computed: u32,
    },
    /// The blob arrived intact but the estimator refuses it (the old model stays).
    Invalid(BlobFault),
    /// The flash driver failed (erase or write).
    Flash,
}

impl core::fmt::Display for UpdateError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            UpdateError::NotStarted => f.write_str("no update in progress (send UpdateBegin first)"),
            UpdateError::BadLength { max } => write!(f, "a blob must be 1 to {max} bytes"),
            UpdateError::OutOfOrder { expected } => {
                write!(f, "chunk out of order: next offset is {expected}")
            }
            UpdateError::BadChunk => write!(
                f,
                "chunks are at most {CHUNK_LEN} bytes, a multiple of the write size except the last"
            ),
            UpdateError::Incomplete { received, expected } => {
                write!(f, "commit after {received} of {expected} bytes")
            }
            UpdateError::BadCrc { expected, computed } => {
                write!(
                    f,
                    "CRC-32 {computed:08x} of the bytes received, {expected:08x} announced"
                )
            }
            UpdateError::Invalid(fault) => write!(f, "the new blob is refused: {}", fault.name()),
            UpdateError::Flash => f.write_str("the flash driver failed"),
        }
    }
}

impl core::error::Error for UpdateError {}

#[derive(Debug, Clone, Copy)]
struct Transfer {
    slot: usize,
    length: u32,
    crc32: u32,
    received: u32,
    register: u32,
    last_chunk_len: u32,
}

/// A transfer that arrived whole and intact: decode it, then [`Updater::write_header`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Arrived {
    /// The slot it was written to.
    pub slot: usize,
    /// The blob's length.
    pub length: u32,
}

/// The update state machine (one transfer at a time).
#[derive(Debug)]
pub struct Updater {
    transfer: Option<Transfer>,
    /// Bytes from one slot's start to the next's: [`SLOT_LEN`], or a whole erase sector where sectors are larger
    /// (an STM32F4's 16 KiB).
    slot_stride: u32,
}

impl Default for Updater {
    fn default() -> Self {
        Self::new()
    }
}

impl Updater {
    /// No transfer in progress; slots [`SLOT_LEN`] bytes apart.
    pub const fn new() -> Self {
        Self::with_slot_stride(SLOT_LEN as u32)
    }

    /// No transfer in progress; slot k starts `k * slot_stride` bytes into the flash, and `UpdateBegin` erases
    /// `slot_stride` bytes from there (a multiple of the flash's erase size, at least [`SLOT_LEN`]).
    pub const fn with_slot_stride(slot_stride: u32) -> Self {
        Updater {
            transfer: None,
            slot_stride,
        }
    }

    fn slot_offset(&self, slot: usize) -> u32 {
        slot as u32 * self.slot_stride
    }

    /// Whether a transfer is in progress.
    pub fn in_progress(&self) -> bool {
        self.transfer.is_some()
    }

    /// Starts a transfer of `length` bytes with CRC-32 `crc32` into `slot`, erasing it. A transfer in progress is
    /// abandoned.
    pub fn begin<F: NorFlash>(
        &mut self,
        flash: &mut F,
        slot: usize,
        length: u32,
        crc32: u32,
    ) -> Result<(), UpdateError> {
        self.transfer = None;
        if length == 0 || length > MAX_BLOB_LEN {
            return Err(UpdateError::BadLength { max: MAX_BLOB_LEN });
        }
        let start = self.slot_offset(slot);
        flash
            .erase(start, start + self.slot_stride)
            .map_err(|_| UpdateError::Flash)?;
        self.transfer = Some(Transfer {
            slot,
            length,
            crc32,
            received: 0,
            register: 0xFFFF_FFFF,
            last_chunk_len: 0,
        });
        Ok(())
    }

    /// Writes the chunk `data` at blob offset `offset`; returns the next offset expected.
    pub fn chunk<F: NorFlash>(
        &mut self,
        flash: &mut F,
        offset: u32,
        data: &[u8],
    ) -> Result<u32, UpdateError> {
        let t = self.transfer.as_mut().ok_or(UpdateError::NotStarted)?;
        let len = data.len() as u32;
        if offset + len == t.received && len == t.last_chunk_len && len > 0 {
            // The previous chunk again (its reply was lost): already written.
            return Ok(t.received);
        }
        if offset != t.received {
            return Err(UpdateError::OutOfOrder { expected: t.received });
        }
        let last = offset + len == t.length;
        let aligned = data.len() % F::WRITE_SIZE == 0;
        if data.is_empty() || data.len() > CHUNK_LEN || offset + len > t.length || !(aligned || last) {
            return Err(UpdateError::BadChunk);
        }
        // The last chunk is padded with erased bytes to the write size (0xFF leaves erased NOR flash as it is).
        let mut buffer = [0xFF_u8; CHUNK_LEN + 16];
        buffer[..data.len()].copy_from_slice(data);
        let padded = data.len().div_ceil(F::WRITE_SIZE) * F::WRITE_SIZE;
        let at = t.slot as u32 * self.slot_stride + SLOT_HEADER_LEN as u32 + offset;
        flash
            .write(at, &buffer[..padded])
            .map_err(|_| UpdateError::Flash)?;
        t.register = data.iter().fold(t.register, |r, &b| crc32_update(r, b));
        t.received += len;
        t.last_chunk_len = len;
        Ok(t.received)
    }

    /// Ends the transfer: every byte must have arrived with the announced CRC. The slot is not valid yet.
    pub fn finish(&mut self) -> Result<Arrived, UpdateError> {
        let t = self.transfer.ok_or(UpdateError::NotStarted)?;
        if t.received != t.length {
            return Err(UpdateError::Incomplete {
                received: t.received,
                expected: t.length,
            });
        }
        self.transfer = None;
        let computed = !t.register;
        if computed != t.crc32 {
            return Err(UpdateError::BadCrc {
                expected: t.crc32,
                computed,
            });
        }
        Ok(Arrived {
            slot: t.slot,
            length: t.length,
        })
    }

    /// Makes the slot of an arrived (and decoded) blob valid: writes its header with `sequence`, the CRC word last.
    pub fn write_header<F: NorFlash>(
        &self,
        flash: &mut F,
        slot: usize,
        header: &SlotHeader,
    ) -> Result<(), UpdateError> {
        let bytes = header.to_bytes();
        let start = self.slot_offset(slot);
        // Word by word in order, so that a cut leaves the CRC word erased and the header invalid.
        for (k, word) in bytes.chunks(F::WRITE_SIZE.max(4)).enumerate() {
            flash
                .write(start + (k * word.len()) as u32, word)
                .map_err(|_| UpdateError::Flash)?;
        }
        Ok(())
    }
}

/// A RAM-backed NOR flash (erase to 0xFF in 4 KiB sectors, 4-byte writes that can only clear bits): the model of
/// the QEMU memory, for tests and the host.
#[derive(Debug, Clone)]
pub struct RamNorFlash<const N: usize> {
    /// The memory.
    pub bytes: [u8; N],
}

/// Errors of [`RamNorFlash`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RamFlashError {
    /// Out of range or misaligned.
    Bounds,
}

impl embedded_storage::nor_flash::NorFlashError for RamFlashError {
    fn kind(&self) -> embedded_storage::nor_flash::NorFlashErrorKind {
        embedded_storage::nor_flash::NorFlashErrorKind::OutOfBounds
    }
}

impl<const N: usize> RamNorFlash<N> {
    /// Erased memory.
    pub const fn erased() -> Self {
        RamNorFlash { bytes: [0xFF; N] }
    }
}

impl<const N: usize> embedded_storage::nor_flash::ErrorType for RamNorFlash<N> {
    type Error = RamFlashError;
}

impl<const N: usize> embedded_storage::nor_flash::ReadNorFlash for RamNorFlash<N> {
    const READ_SIZE: usize = 1;

    fn read(&mut self, offset: u32, bytes: &mut [u8]) -> Result<(), Self::Error> {
        let start = offset as usize;
        let src = self
            .bytes
            .get(start..start + bytes.len())
            .ok_or(RamFlashError::Bounds)?;
        bytes.copy_from_slice(src);
        Ok(())
    }

    fn capacity(&self) -> usize {
        N
    }
}

impl<const N: usize> crate::slots::SlotFlash for RamNorFlash<N> {
    fn slot(&self, index: usize) -> &[u8] {
        let start = (index * SLOT_LEN).min(N);
        &self.bytes[start..(start + SLOT_LEN).min(N)]
    }
}

impl<const N: usize> NorFlash for RamNorFlash<N> {
    const WRITE_SIZE: usize = 4;
    const ERASE_SIZE: usize = 4096;

    fn erase(&mut self, from: u32, to: u32) -> Result<(), Self::Error> {
        let (from, to) = (from as usize, to as usize);
        if from % Self::ERASE_SIZE != 0 || to % Self::ERASE_SIZE != 0 || to > N || from > to {
            return Err(RamFlashError::Bounds);
        }
        self.bytes[from..to].fill(0xFF);
        Ok(())
    }

    fn write(&mut self, offset: u32, bytes: &[u8]) -> Result<(), Self::Error> {
        let start = offset as usize;
        if start % Self::WRITE_SIZE != 0 || bytes.len() % Self::WRITE_SIZE != 0 {
            return Err(RamFlashError::Bounds);
        }
        let dst = self
            .bytes
            .get_mut(start..start + bytes.len())
            .ok_or(RamFlashError::Bounds)?;
        for (d, &b) in dst.iter_mut().zip(bytes) {
            *d &= b;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flash::tests::blob_with_b2;
    use crate::signing::UpdatePolicy;
    use crate::slots::{boot_into, read_slot, BootChoice, SlotContent, SLOT_COUNT};

    type Flash = RamNorFlash<{ SLOT_COUNT * SLOT_LEN }>;
    type Model = estimator::Model<12, 32>;

    fn slots(flash: &Flash) -> [&[u8]; 2] {
        [&flash.bytes[..SLOT_LEN], &flash.bytes[SLOT_LEN..]]
    }

    /// Runs a whole update of `blob` into `slot` with `sequence` (as the firmware does), chunk by chunk.
    fn update(flash: &mut Flash, slot: usize, sequence: u32, blob: &[u8]) -> Result<(), UpdateError> {
        let mut updater = Updater::new();
        updater.begin(flash, slot, blob.len() as u32, estimator::crc32(blob))?;
        for (k, chunk) in blob.chunks(CHUNK_LEN).enumerate() {
            let next = updater.chunk(flash, (k * CHUNK_LEN) as u32, chunk)?;
            assert_eq!(next as usize, (k * CHUNK_LEN + chunk.len()).min(blob.len()));
        }
        let arrived = updater.finish()?;
        let start = slot * SLOT_LEN + SLOT_HEADER_LEN;
        let written = &flash.bytes[start..start + arrived.length as usize];
        let mut spare = Model::empty();
        estimator::blob::decode_into(written, None, &mut spare)
            .map_err(|e| UpdateError::Invalid(e.into()))?;
        let header = SlotHeader::for_blob(sequence, written);
        updater.write_header(flash, slot, &header)
    }

    #[test]
    fn a_bare_blob_in_slot_a_boots_and_an_update_to_slot_b_wins() {
        let (old, new) = (blob_with_b2(0.05), blob_with_b2(-0.3));
        let mut flash = Flash::erased();
        flash.bytes[..old.len()].copy_from_slice(&old);
        let mut model = Model::empty();
        assert_eq!(
            boot_into(slots(&flash), None, &UpdatePolicy::ACCEPT_UNSIGNED, &mut model),
            Ok(BootChoice {
                slot: 0,
                sequence: 0,
                rollback_version: None
            })
        );
        let old_model: Model = estimator::decode(&old).unwrap();
        assert_eq!(model, old_model);
        update(&mut flash, 1, 1, &new).unwrap();
        assert!(matches!(read_slot(slots(&flash)[1]), SlotContent::Slotted { .. }));
        assert_eq!(
            boot_into(slots(&flash), None, &UpdatePolicy::ACCEPT_UNSIGNED, &mut model),
            Ok(BootChoice {
                slot: 1,
                sequence: 1,
                rollback_version: None
            })
        );
        assert_eq!(model, estimator::decode::<12, 32>(&new).unwrap());
        // And the next update goes back to slot A, newer again.
        update(&mut flash, 0, 2, &old).unwrap();
        assert_eq!(
            boot_into(slots(&flash), None, &UpdatePolicy::ACCEPT_UNSIGNED, &mut model),
            Ok(BootChoice {
                slot: 0,
                sequence: 2,
                rollback_version: None
            })
        );
        assert_eq!(model, old_model);
    }

    #[test]
    fn a_cut_at_any_write_boots_the_old_or_the_new_model_never_none_or_a_mix() {
        let (old, new) = (blob_with_b2(0.05), blob_with_b2(-0.3));
        let old_model: Model = estimator::decode(&old).unwrap();
        let new_model: Model = estimator::decode(&new).unwrap();
        let mut reference = Flash::erased();
        reference.bytes[..old.len()].copy_from_slice(&old);
        // Every prefix of the sequence of flash operations: replay the update on a flash that stops after `cut`
        // 4-byte writes (the erase counts as one step).
        let mut completed = Flash::erased();
        completed.bytes = reference.bytes;
        update(&mut completed, 1, 1, &new).unwrap();
        let total_words = completed
            .bytes
            .iter()
            .zip(&reference.bytes)
            .filter(|(a, b)| a != b)
            .count()
            / 4
            + 8;
        let (mut saw_old, mut saw_new) = (0, 0);
        for cut in 0..=total_words {
            let mut flash = CutFlash {
                inner: Flash::erased(),
                budget: cut,
            };
            flash.inner.bytes = reference.bytes;
            let _ = update_cut(&mut flash, &new);
            let mut model = Model::empty();
            let choice = boot_into(
                slots(&flash.inner),
                None,
                &UpdatePolicy::ACCEPT_UNSIGNED,
                &mut model,
            )
            .expect("always a model to boot");
            if choice.slot == 0 {
                assert_eq!(model, old_model, "cut {cut}");
                saw_old += 1;
            } else {
                assert_eq!(model, new_model, "cut {cut}");
                saw_new += 1;
            }
        }
        assert!(saw_old > 10 && saw_new >= 1, "old {saw_old}, new {saw_new}");
    }

    fn update_cut(flash: &mut CutFlash, blob: &[u8]) -> Result<(), UpdateError> {
        let mut updater = Updater::new();
        updater.begin(flash, 1, blob.len() as u32, estimator::crc32(blob))?;
        for (k, chunk) in blob.chunks(CHUNK_LEN).enumerate() {
            updater.chunk(flash, (k * CHUNK_LEN) as u32, chunk)?;
        }
        let arrived = updater.finish()?;
        let start = SLOT_LEN + SLOT_HEADER_LEN;
        let header = SlotHeader::for_blob(1, &flash.inner.bytes[start..start + arrived.length as usize]);
        updater.write_header(flash, 1, &header)
    }

    /// A flash that loses power after `budget` operations (an erase, or one 4-byte word of a write).
    struct CutFlash {
        inner: Flash,
        budget: usize,
    }

    impl embedded_storage::nor_flash::ErrorType for CutFlash {
        type Error = RamFlashError;
    }

    impl embedded_storage::nor_flash::ReadNorFlash for CutFlash {
        const READ_SIZE: usize = 1;
        fn read(&mut self, offset: u32, bytes: &mut [u8]) -> Result<(), Self::Error> {
            self.inner.read(offset, bytes)
        }
        fn capacity(&self) -> usize {
            self.inner.capacity()
        }
    }

    impl NorFlash for CutFlash {
        const WRITE_SIZE: usize = 4;
        const ERASE_SIZE: usize = 4096;
        fn erase(&mut self, from: u32, to: u32) -> Result<(), Self::Error> {
            if self.budget == 0 {
                return Err(RamFlashError::Bounds);
            }
            self.budget -= 1;
            self.inner.erase(from, to)
        }
        fn write(&mut self, offset: u32, bytes: &[u8]) -> Result<(), Self::Error> {
            for (k, word) in bytes.chunks(4).enumerate() {
                if self.budget == 0 {
                    return Err(RamFlashError::Bounds);
                }
                self.budget -= 1;
                self.inner.write(offset + 4 * k as u32, word)?;
            }
            Ok(())
        }
    }

    #[test]
    fn bad_transfers_are_refused_and_leave_the_old_model() {
        let (old, new) = (blob_with_b2(0.05), blob_with_b2(-0.3));
        let mut flash = Flash::erased();
        flash.bytes[..old.len()].copy_from_slice(&old);
        let mut u = Updater::new();
        assert_eq!(u.chunk(&mut flash, 0, &new[..4]), Err(UpdateError::NotStarted));
        assert_eq!(u.finish(), Err(UpdateError::NotStarted));
        assert_eq!(
            u.begin(&mut flash, 1, 0, 0),
            Err(UpdateError::BadLength { max: MAX_BLOB_LEN })
        );
        assert_eq!(
            u.begin(&mut flash, 1, MAX_BLOB_LEN + 1, 0),
            Err(UpdateError::BadLength { max: MAX_BLOB_LEN })
        );
        u.begin(&mut flash, 1, new.len() as u32, estimator::crc32(&new))
            .unwrap();
        assert_eq!(
            u.chunk(&mut flash, 32, &new[32..64]),
            Err(UpdateError::OutOfOrder { expected: 0 })
        );
        assert_eq!(
            u.chunk(&mut flash, 0, &new[..5]),
            Err(UpdateError::BadChunk),
            "unaligned, not last"
        );
        assert_eq!(u.chunk(&mut flash, 0, &new[..32]), Ok(32));
        assert_eq!(
            u.chunk(&mut flash, 0, &new[..32]),
            Ok(32),
            "a repeated chunk is acknowledged again"
        );
        assert_eq!(
            u.finish(),
            Err(UpdateError::Incomplete {
                received: 32,
                expected: new.len() as u32
            })
        );
        // A flipped byte in transit: the CRC refuses it at commit.
        let mut corrupt = new.clone();
        corrupt[40] ^= 0x10;
        u.begin(&mut flash, 1, new.len() as u32, estimator::crc32(&new))
            .unwrap();
        for (k, chunk) in corrupt.chunks(CHUNK_LEN).enumerate() {
            u.chunk(&mut flash, (k * CHUNK_LEN) as u32, chunk).unwrap();
        }
        assert!(matches!(u.finish(), Err(UpdateError::BadCrc { .. })));
        // An intact transfer of bytes that are no blob: refused by the decode, no header written.
        let garbage = [0x5A_u8; 100];
        assert!(matches!(
            update(&mut flash, 1, 1, &garbage),
            Err(UpdateError::Invalid(_))
        ));
        let mut model = Model::empty();
        assert_eq!(
            boot_into(slots(&flash), None, &UpdatePolicy::ACCEPT_UNSIGNED, &mut model),
            Ok(BootChoice {
                slot: 0,
                sequence: 0,
                rollback_version: None
            })
        );
        assert_eq!(model, estimator::decode::<12, 32>(&old).unwrap());
    }

    #[test]
    fn the_largest_update_request_fits_a_frame() {
        let request = crate::Request::UpdateChunk {
            seq: u32::MAX,
            offset: u32::MAX,
            data: heapless::Vec::from_slice(&[0xFF; CHUNK_LEN]).unwrap(),
        };
        let mut out = [0u8; crate::protocol::MAX_FRAME_LEN];
        assert!(crate::protocol::encode_frame(&request, &mut out).is_ok());
    }
}

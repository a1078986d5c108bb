//! Two weight-blob slots (A at [`crate::WEIGHT_BLOB_ADDRESS`], B right after it), so that a new blob can be written
//! while the old one keeps serving, and a power cut at any moment leaves a model to boot.
//!
//! A slot holds a 16-byte header, then the blob, then erased flash:
//!
//! | bytes | field |
//! |---|---|
//! | 0..4 | magic `IOSL` |
//! | 4..8 | sequence number (u32, little-endian): the newest valid slot wins |
//! | 8..12 | blob length in bytes (u32, little-endian) |
//! | 12..16 | CRC-32 of bytes 0..12 and the blob (u32, little-endian) |
//!
//! An update erases the inactive slot, writes the blob after the header space, verifies it (CRC and a full decode)
//! and writes the header last: until the header's last word is written the slot is not valid, so a cut before that
//! boots the old slot, and a cut after it boots the new one. A slot that starts with a bare blob (flashed by
//! `-device loader` or a probe, as before slots existed) is valid with sequence 0.

use embedded_storage::nor_flash::NorFlash;
use estimator::blob::MAGIC as BLOB_MAGIC;
use estimator::{Model, SensorySet};

use crate::fault::BlobFault;
use crate::flash::decode_region_into;
use crate::signing::UpdatePolicy;
use estimator::crc::crc32_update;
use estimator::signature::{SIGNATURE_MAGIC, TRAILER_LEN};

/// The slot header's magic.
pub const SLOT_MAGIC: [u8; 4] = *b"IOSL";

/// Bytes of the slot header before the blob.
pub const SLOT_HEADER_LEN: usize = 16;

/// Bytes of one slot (one erase unit of the QEMU flash model): the header and the largest blob.
pub const SLOT_LEN: usize = crate::WEIGHT_BLOB_REGION_LEN as usize;

/// Number of slots.
pub const SLOT_COUNT: usize = 2;

/// The parsed header of a slot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SlotHeader {
    /// Sequence number: higher is newer.
    pub sequence: u32,
    /// Length of the blob after the header.
    pub blob_len: u32,
    /// CRC-32 of the header's first 12 bytes and the blob.
    pub crc32: u32,
}

impl SlotHeader {
    /// The header's bytes.
    pub fn to_bytes(&self) -> [u8; SLOT_HEADER_LEN] {
        let mut out = [0u8; SLOT_HEADER_LEN];
        out[..4].copy_from_slice(&SLOT_MAGIC);
        out[4..8].copy_from_slice(&self.sequence.to_le_bytes());
        out[8..12].copy_from_slice(&self.blob_len.to_le_bytes());
        out[12..16].copy_from_slice(&self.crc32.to_le_bytes());
        out
    }

    /// The header for `blob` with `sequence`.
    pub fn for_blob(sequence: u32, blob: &[u8]) -> SlotHeader {
        let mut header = SlotHeader {
            sequence,
            blob_len: blob.len() as u32,
            crc32: 0,
        };
        header.crc32 = slot_crc(&header.to_bytes()[..12], blob);
        header
    }
}

/// CRC-32 of the header's first 12 bytes followed by the blob.
pub fn slot_crc(header_start: &[u8], blob: &[u8]) -> u32 {
    let register = header_start
        .iter()
        .chain(blob)
        .fold(0xFFFF_FFFF_u32, |r, &b| crc32_update(r, b));
    !register
}

fn le32(bytes: &[u8]) -> u32 {
    u32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]])
}

/// What a slot holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SlotContent<'a> {
    /// A slot header whose CRC matches: the blob and its sequence number.
    Slotted {
        /// The header.
        header: SlotHeader,
        /// The blob bytes.
        blob: &'a [u8],
    },
    /// A bare blob at the slot's start (no header): sequence 0, found by its own CRC.
    Bare,
    /// Neither: erased, half-written or corrupt.
    Invalid(BlobFault),
}

/// Reads a slot's bytes (without decoding the blob).
pub fn read_slot(slot: &[u8]) -> SlotContent<'_> {
    if slot.len() < SLOT_HEADER_LEN {
        return SlotContent::Invalid(BlobFault::Truncated);
    }
    if slot[..4] == BLOB_MAGIC {
        return SlotContent::Bare;
    }
    if slot[..4] != SLOT_MAGIC {
        return SlotContent::Invalid(BlobFault::BadMagic);
    }
    let header = SlotHeader {
        sequence: le32(&slot[4..8]),
        blob_len: le32(&slot[8..12]),
        crc32: le32(&slot[12..16]),
    };
    let end = SLOT_HEADER_LEN.saturating_add(header.blob_len as usize);
    let Some(blob) = slot.get(SLOT_HEADER_LEN..end) else {
        return SlotContent::Invalid(BlobFault::Truncated);
    };
    let computed = slot_crc(&slot[..12], blob);
    if computed != header.crc32 {
        return SlotContent::Invalid(BlobFault::BadCrc {
            stored: header.crc32,
            computed,
        });
    }
    SlotContent::Slotted { header, blob }
}

/// Decodes the model of one slot into `model` (a network for another sensory set than `expected` is refused), if
/// `policy` accepts its image; returns its sequence number and rollback version. A bare image (no slot header) is
/// a blob found by its CRC, followed by its signature trailer if it has one.
pub fn decode_slot_into<const MAX_INPUTS: usize, const MAX_HIDDEN: usize>(
    slot: &[u8],
    expected: Option<SensorySet>,
    policy: &UpdatePolicy,
    model: &mut Model<MAX_INPUTS, MAX_HIDDEN>,
) -> Result<(u32, Option<u32>), BlobFault> {
    match read_slot(slot) {
        SlotContent::Slotted { header, blob: image } => {
            let accepted = policy.check(image).inspect_err(|_| model.clear())?;
            estimator::blob::decode_into(accepted.blob, expected, model).map_err(BlobFault::from)?;
            Ok((header.sequence, accepted.rollback_version))
        }
        SlotContent::Bare => {
            let blob_len = decode_region_into(slot, expected, model)?;
            let image_len = match slot.get(blob_len..blob_len + SIGNATURE_MAGIC.len()) {
                Some(magic) if magic == SIGNATURE_MAGIC => blob_len + TRAILER_LEN,
                _ => blob_len,
            };
            let checked = slot
                .get(..image_len)
                .ok_or(BlobFault::Unsigned)
                .and_then(|image| policy.check(image));
            match checked {
                Ok(accepted) if accepted.blob.len() == blob_len => Ok((0, accepted.rollback_version)),
                Ok(_) => Err(BlobFault::Unsigned),
                Err(fault) => Err(fault),
            }
            .inspect_err(|_| model.clear())
        }
        SlotContent::Invalid(fault) => Err(fault),
    }
}

/// NOR flash holding the [`SLOT_COUNT`] weight-blob slots (`crate::slots`), which the CPU can also read in place
/// (memory-mapped, as on every Cortex-M): offsets of the [`NorFlash`] methods count from slot A's first byte.
pub trait SlotFlash: NorFlash {
    /// Bytes from slot A's start to slot B's: [`SLOT_LEN`] unless the flash erases in larger
    /// sectors, then a whole number of them (each slot must be erasable alone).
    const SLOT_STRIDE: u32 = SLOT_LEN as u32;

    /// The bytes of slot `index` (0 = A, 1 = B) as the CPU reads them ([`SLOT_LEN`] of them).
    fn slot(&self, index: usize) -> &[u8];
}

/// Which slot a boot uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BootChoice {
    /// The slot (0 = A, 1 = B).
    pub slot: usize,
    /// Its sequence number.
    pub sequence: u32,
    /// The rollback version of its image, if it is signed.
    pub rollback_version: Option<u32>,
}

/// Boots from the newest slot that `policy` accepts and that decodes: decodes the candidates into `model` (newest
/// first) and returns the first that decodes. With no valid slot, returns slot A's fault (the error a single-slot
/// firmware reported).
pub fn boot_into<const MAX_INPUTS: usize, const MAX_HIDDEN: usize>(
    slots: [&[u8]; SLOT_COUNT],
    expected: Option<SensorySet>,
    policy: &UpdatePolicy,
    model: &mut Model<MAX_INPUTS, MAX_HIDDEN>,
) -> Result<BootChoice, BlobFault> {
    let sequence = |slot: &[u8]| match read_slot(slot) {
        SlotContent::Slotted { header, .. } => Some(header.sequence),
        SlotContent::Bare => Some(0),
        SlotContent::Invalid(_) => None,
    };
    let mut order = [0usize, 1];
    if sequence(slots[1]).unwrap_or(0) > sequence(slots[0]).unwrap_or(0) || sequence(slots[0]).is_none() {
        order = [1, 0];
    }
    let mut slot_a_fault = None;
    for slot in order {
        match decode_slot_into(slots[slot], expected, policy, model) {
            Ok((sequence, rollback_version)) => {
                return Ok(BootChoice {
                    slot,
                    sequence,
                    rollback_version,
                })
            }
            Err(fault) if slot == 0 => slot_a_fault = Some(fault),
            Err(_) => {}
        }
    }
    // Every failed decode left `model` empty (it refuses every estimate).
    Err(slot_a_fault.unwrap_or(BlobFault::BadMagic))
}

//! The crate's two error types: [`BlobError`] (building, decoding or encoding a network) and [`EstimateError`]
//! (evaluating one).

use core::fmt;

use crate::format::{FORMAT_VERSION, PLANT_PRESET_CAPACITY};
use crate::sensory::SensorySet;

/// Why a weight blob (or a [`crate::NetworkWeights`] view) was refused. See `BLOB.md` for the byte layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum BlobError {
    /// The first four bytes are not [`crate::blob::MAGIC`] (`b"IOWB"`): this is not an insideout weight blob.
    BadMagic,
    /// The format version byte names a version this build cannot read.
    UnsupportedVersion {
        /// The version byte found in the blob.
        found: u8,
    },
    /// The bytes end before the blob does (a field, or the CRC, is cut off).
    Truncated,
    /// The CRC-32 stored in the last four bytes does not match the bytes before it.
    BadCrc {
        /// The CRC-32 stored in the blob.
        stored: u32,
        /// The CRC-32 computed over the blob's bytes.
        computed: u32,
    },
    /// Bytes remain after the CRC: the slice holds more than one blob, or garbage.
    TrailingBytes {
        /// How many bytes follow the CRC.
        count: usize,
    },
    /// A field could not be decoded (an over-long varint, a bad UTF-8 label, an unknown enum code, …).
    Malformed {
        /// The field that could not be decoded.
        field: &'static str,
    },
    /// The sensory-set code is not one of the four sets (SPEC §5.3).
    UnknownSensorySet {
        /// The code found.
        code: u8,
    },
    /// The blob (or the caller) holds a network for another sensory set than the one expected.
    WrongSensorySet {
        /// The set the caller asked for.
        expected: SensorySet,
        /// The set the network was trained on.
        found: SensorySet,
    },
    /// The dimensions do not agree: zero inputs or hidden units, an input count that is not the sensory set's, or
    /// an array whose length is not what the dimensions say.
    DimensionMismatch {
        /// The array or dimension that disagrees.
        field: &'static str,
        /// The length the dimensions call for.
        expected: usize,
        /// The length found.
        found: usize,
    },
    /// The network does not fit this build's fixed storage (`Network<MAX_INPUTS, MAX_HIDDEN>`).
    TooLarge {
        /// Inputs of the network.
        inputs: usize,
        /// Hidden units of the network.
        hidden: usize,
        /// Input capacity of the storage.
        max_inputs: usize,
        /// Hidden-unit capacity of the storage.
        max_hidden: usize,
    },
    /// A weight, bias or normalisation bound is NaN or infinite.
    NonFiniteWeight {
        /// The array holding it.
        field: &'static str,
        /// Its index in that array (row-major for `w1`).
        index: usize,
    },
    /// A mapminmax range is empty or reversed (`max ≤ min`), or so narrow that its gain overflows (SPEC §6.3).
    InvalidRange {
        /// `input_range` (then `index` is the input) or `target_range`.
        field: &'static str,
        /// The input index (0 for the target).
        index: usize,
    },
    /// The input filter of a version-2 blob has a time constant or sample period that is not positive and finite,
    /// or a coefficient α outside (0, 1] ([`crate::InputLowPass::validate`]).
    InvalidInputFilter,
    /// The plant-preset label of the provenance is longer than [`crate::PLANT_PRESET_CAPACITY`] bytes.
    LabelTooLong,
    /// The plant-preset label of the provenance holds a character that is not printable ASCII.
    InvalidLabel,
    /// The output buffer given to the encoder is too small.
    BufferTooSmall {
        /// Bytes the blob needs (at most; see [`crate::blob::max_encoded_len`]).
        needed: usize,
        /// Bytes available.
        available: usize,
    },
}

impl fmt::Display for BlobError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            BlobError::BadMagic => write!(f, "not an insideout weight blob (bad magic bytes)"),
            BlobError::UnsupportedVersion { found } => write!(
                f,
                "unsupported weight-blob format version {found} (this build reads versions 1 to {FORMAT_VERSION})"
            ),
            BlobError::Truncated => write!(f, "weight blob is truncated"),
            BlobError::BadCrc { stored, computed } => {
                write!(f, "weight blob is corrupt: CRC-32 is {computed:#010x}, the blob says {stored:#010x}")
            }
            BlobError::TrailingBytes { count } => write!(f, "{count} unexpected bytes after the weight blob's CRC"),
            BlobError::Malformed { field } => write!(f, "weight blob field `{field}` is malformed"),
            BlobError::UnknownSensorySet { code } => write!(f, "unknown sensory-set code {code}"),
            BlobError::WrongSensorySet { expected, found } => write!(
                f,
                "network was trained on the {} set, expected the {} set",
                found.paper_name(),
                expected.paper_name()
            ),
            BlobError::DimensionMismatch { field, expected, found } => {
                write!(f, "`{field}` has {found} values where the dimensions call for {expected}")
            }
            BlobError::TooLarge { inputs, hidden, max_inputs, max_hidden } => write!(
                f,
                "a {inputs}-{hidden}-1 network does not fit storage for {max_inputs} inputs and {max_hidden} hidden units"
            ),
            BlobError::NonFiniteWeight { field, index } => write!(f, "`{field}[{index}]` is not finite"),
            BlobError::InvalidRange { field, index } => {
                write!(f, "`{field}[{index}]` is empty, reversed or too narrow (need min < max)")
            }
            BlobError::InvalidInputFilter => write!(
                f,
                "input filter is invalid (need a positive, finite time constant and sample period and 0 < alpha <= 1)"
            ),
            BlobError::LabelTooLong => {
                write!(f, "plant-preset label is longer than {PLANT_PRESET_CAPACITY} bytes")
            }
            BlobError::InvalidLabel => write!(f, "plant-preset label is not printable ASCII"),
            BlobError::BufferTooSmall { needed, available } => {
                write!(f, "output buffer holds {available} bytes, the blob needs up to {needed}")
            }
        }
    }
}

impl core::error::Error for BlobError {}

/// Why [`crate::Network::estimate`] gave no estimate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum EstimateError {
    /// The number of input values is not the network's input count.
    WrongInputCount {
        /// The network's input count.
        expected: usize,
        /// The number of values given.
        found: usize,
    },
    /// An input value is NaN or infinite.
    NonFiniteInput {
        /// Its index in network-input order (see [`SensorySet::signals`]).
        index: usize,
    },
    /// The inputs are finite but so far outside the babbled range that the arithmetic overflowed.
    NonFiniteOutput,
}

impl fmt::Display for EstimateError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            EstimateError::WrongInputCount { expected, found } => {
                write!(f, "network takes {expected} inputs, got {found}")
            }
            EstimateError::NonFiniteInput { index } => write!(f, "input {index} is not finite"),
            EstimateError::NonFiniteOutput => {
                write!(
                    f,
                    "inputs are so far outside the babbled range that the estimate overflowed"
                )
            }
        }
    }
}

impl core::error::Error for EstimateError {}

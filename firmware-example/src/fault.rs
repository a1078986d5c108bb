//! Why a weight blob was refused, in a form that crosses the link ([`BlobFault`]).

use serde::{Deserialize, Serialize};

/// Why the firmware rejected the weight blob in flash: a wire-stable mirror of [`estimator::BlobError`] (the
/// field names of the estimator's error are left out; numbers are kept).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[non_exhaustive]
pub enum BlobFault {
    /// Not an insideout weight blob (erased or never-flashed memory reads as this).
    BadMagic,
    /// A format version this firmware's estimator cannot read.
    UnsupportedVersion {
        /// The version byte found.
        found: u8,
    },
    /// The blob ends before its content does.
    Truncated,
    /// The CRC-32 does not match: the blob is corrupt.
    BadCrc {
        /// The CRC-32 stored in the blob.
        stored: u32,
        /// The CRC-32 computed over the blob.
        computed: u32,
    },
    /// Bytes follow the blob's CRC.
    TrailingBytes {
        /// How many.
        count: u32,
    },
    /// A field could not be decoded.
    Malformed,
    /// An unknown sensory-set code.
    UnknownSensorySet {
        /// The code found.
        code: u8,
    },
    /// The network is for another sensory set than the firmware is built to read (`SensorySet::code`s).
    WrongSensorySet {
        /// The set the firmware reads.
        expected: u8,
        /// The set the network was trained on.
        found: u8,
    },
    /// The dimensions disagree.
    DimensionMismatch {
        /// The length the dimensions call for.
        expected: u32,
        /// The length found.
        found: u32,
    },
    /// The network is larger than the firmware's fixed storage.
    TooLarge {
        /// Inputs of the network.
        inputs: u32,
        /// Hidden units of the network.
        hidden: u32,
    },
    /// A weight, bias or bound is not finite.
    NonFiniteWeight {
        /// Its index in its array.
        index: u32,
    },
    /// A normalisation range is empty or reversed.
    InvalidRange {
        /// The input index (0 for the target).
        index: u32,
    },
    /// No prefix of the flash region ends with its own CRC-32: the blob is corrupt or cut off (the firmware finds
    /// the blob's length by its CRC; see [`crate::flash`]).
    NoCrcMatch,
    /// The firmware accepts signed images only (`signing`) and this one has no signature trailer (unsigned, or
    /// its trailer cut off or damaged).
    Unsigned,
    /// Signed by a key this firmware does not trust.
    UnknownKey {
        /// The key id in the trailer (the first 8 bytes of the signer's public key).
        key_id: [u8; 8],
    },
    /// The signature does not verify: the bytes were changed after signing, or it is not the named key's.
    BadSignature,
    /// A trusted key of the build is not a valid Ed25519 key.
    BadTrustedKey,
    /// An older rollback version than the running model's (this firmware refuses rollbacks).
    Rollback {
        /// The running model's rollback version.
        running: u32,
        /// The offered image's.
        offered: u32,
    },
    /// Another error (a variant newer than this mirror).
    Other,
}

fn saturate(value: usize) -> u32 {
    u32::try_from(value).unwrap_or(u32::MAX)
}

impl From<estimator::BlobError> for BlobFault {
    fn from(error: estimator::BlobError) -> Self {
        use estimator::BlobError as E;
        match error {
            E::BadMagic => BlobFault::BadMagic,
            E::UnsupportedVersion { found } => BlobFault::UnsupportedVersion { found },
            E::Truncated => BlobFault::Truncated,
            E::BadCrc { stored, computed } => BlobFault::BadCrc { stored, computed },
            E::TrailingBytes { count } => BlobFault::TrailingBytes {
                count: saturate(count),
            },
            E::Malformed { .. } => BlobFault::Malformed,
            E::UnknownSensorySet { code } => BlobFault::UnknownSensorySet { code },
            E::WrongSensorySet { expected, found } => BlobFault::WrongSensorySet {
                expected: expected.code(),
                found: found.code(),
            },
            E::DimensionMismatch { expected, found, .. } => BlobFault::DimensionMismatch {
                expected: saturate(expected),
                found: saturate(found),
            },
            E::TooLarge { inputs, hidden, .. } => BlobFault::TooLarge {
                inputs: saturate(inputs),
                hidden: saturate(hidden),
            },
            E::NonFiniteWeight { index, .. } => BlobFault::NonFiniteWeight {
                index: saturate(index),
            },
            E::InvalidRange { index, .. } => BlobFault::InvalidRange {
                index: saturate(index),
            },
            _ => BlobFault::Other,
        }
    }
}

impl From<estimator::signature::SignatureError> for BlobFault {
    fn from(error: estimator::signature::SignatureError) -> Self {
        use estimator::signature::SignatureError as E;
        match error {
            E::Missing => BlobFault::Unsigned,
            E::UnknownKey { key_id } => BlobFault::UnknownKey { key_id },
            E::BadSignature => BlobFault::BadSignature,
            E::BadTrustedKey { .. } => BlobFault::BadTrustedKey,
            _ => BlobFault::Other,
        }
    }
}

impl core::fmt::Display for BlobFault {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())?;
        match *self {
            BlobFault::UnsupportedVersion { found } => write!(f, " (version {found})"),
            BlobFault::BadCrc { stored, computed } => {
                write!(f, " (stored {stored:#010x}, computed {computed:#010x})")
            }
            BlobFault::TrailingBytes { count } => write!(f, " ({count} bytes)"),
            BlobFault::UnknownSensorySet { code } => write!(f, " (code {code})"),
            BlobFault::WrongSensorySet { expected, found } => {
                write!(
                    f,
                    " (the firmware reads set {expected}, the network was trained on set {found})"
                )
            }
            BlobFault::DimensionMismatch { expected, found } => {
                write!(f, " (expected {expected}, found {found})")
            }
            BlobFault::TooLarge { inputs, hidden } => write!(f, " ({inputs}-{hidden}-1)"),
            BlobFault::NonFiniteWeight { index } | BlobFault::InvalidRange { index } => {
                write!(f, " (index {index})")
            }
            BlobFault::UnknownKey { key_id } => {
                f.write_str(" (signed by key ")?;
                for byte in key_id {
                    write!(f, "{byte:02x}")?;
                }
                f.write_str("…)")
            }
            BlobFault::Rollback { running, offered } => {
                write!(f, " (version {offered} offered, {running} running)")
            }
            _ => Ok(()),
        }
    }
}

impl BlobFault {
    /// A short name of the fault, as the firmware prints it on its console.
    pub const fn name(&self) -> &'static str {
        match self {
            BlobFault::BadMagic => "bad magic",
            BlobFault::UnsupportedVersion { .. } => "unsupported version",
            BlobFault::Truncated => "truncated",
            BlobFault::BadCrc { .. } => "bad CRC",
            BlobFault::TrailingBytes { .. } => "trailing bytes",
            BlobFault::Malformed => "malformed field",
            BlobFault::UnknownSensorySet { .. } => "unknown sensory set",
            BlobFault::WrongSensorySet { .. } => "wrong sensory set",
            BlobFault::DimensionMismatch { .. } => "dimension mismatch",
            BlobFault::TooLarge { .. } => "too large for the firmware",
            BlobFault::NonFiniteWeight { .. } => "non-finite weight",
            BlobFault::InvalidRange { .. } => "invalid range",
            BlobFault::NoCrcMatch => "no CRC match",
            BlobFault::Unsigned => "unsigned (this firmware accepts signed images only)",
            BlobFault::UnknownKey { .. } => "signed by an untrusted key",
            BlobFault::BadSignature => "bad signature",
            BlobFault::BadTrustedKey => "bad trusted key in the build",
            BlobFault::Rollback { .. } => "rollback refused",
            BlobFault::Other => "other",
        }
    }
}

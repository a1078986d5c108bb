//! Signed weight images: a blob followed by an Ed25519 signature trailer (`BLOB.md`, "Signed images").
//!
//! | bytes from the trailer's start | field |
//! |---|---|
//! | 0..4 | magic `IOSG` ([`SIGNATURE_MAGIC`]) |
//! | 4..8 | rollback version (u32, little-endian): a firmware refuses a lower one than it runs |
//! | 8..16 | key id: the first 8 bytes of the signer's Ed25519 public key |
//! | 16..80 | Ed25519 signature (RFC 8032, pure Ed25519) over every byte of the image before it |
//!
//! The signature covers the blob, the magic, the rollback version and the key id, so none of them can be changed
//! without the key. An image is signed when its last [`TRAILER_LEN`] bytes start with the magic and the bytes
//! before them are a blob that ends with its own CRC-32; any other bytes are taken as an unsigned blob (and then
//! decoded, or refused, as one). The blob decoder ([`crate::decode`], [`crate::inspect`]) accepts a signed image
//! and reads its blob without checking the signature: checking it is [`verify`]'s (feature `verify`), which a
//! firmware built with trusted keys calls before it accepts an update or boots a slot.

use crate::blob::{CRC_LEN, HEADER_LEN};
use crate::crc::crc32;

/// The magic bytes the signature trailer starts with.
pub const SIGNATURE_MAGIC: [u8; 4] = *b"IOSG";

/// Bytes of an Ed25519 public key.
pub const PUBLIC_KEY_LEN: usize = 32;

/// Bytes of an Ed25519 signature.
pub const SIGNATURE_LEN: usize = 64;

/// Bytes of the key id: the first bytes of the signer's public key.
pub const KEY_ID_LEN: usize = 8;

/// Bytes of the signature trailer: magic, rollback version, key id, signature.
pub const TRAILER_LEN: usize = 4 + 4 + KEY_ID_LEN + SIGNATURE_LEN;

/// Bytes of the trailer the signature covers (all but the signature).
pub const SIGNED_TRAILER_LEN: usize = TRAILER_LEN - SIGNATURE_LEN;

/// The key id of `public_key`: its first [`KEY_ID_LEN`] bytes.
pub fn key_id(public_key: &[u8; PUBLIC_KEY_LEN]) -> [u8; KEY_ID_LEN] {
    let mut id = [0u8; KEY_ID_LEN];
    for (to, from) in id.iter_mut().zip(public_key) {
        *to = *from;
    }
    id
}

/// The parsed signature trailer of a signed image.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Trailer {
    /// The rollback version the signer gave the image.
    pub rollback_version: u32,
    /// The first [`KEY_ID_LEN`] bytes of the signer's public key.
    pub key_id: [u8; KEY_ID_LEN],
    /// The Ed25519 signature over [`Image::signed_bytes`].
    pub signature: [u8; SIGNATURE_LEN],
}

impl Trailer {
    /// The trailer's bytes before the signature (what [`signed_trailer_bytes`] writes).
    pub fn signed_part(&self) -> [u8; SIGNED_TRAILER_LEN] {
        signed_trailer_bytes(self.rollback_version, &self.key_id)
    }
}

/// The trailer's first [`SIGNED_TRAILER_LEN`] bytes for `rollback_version` and `key_id`: a signer signs the blob
/// followed by these, then appends the signature.
pub fn signed_trailer_bytes(rollback_version: u32, key_id: &[u8; KEY_ID_LEN]) -> [u8; SIGNED_TRAILER_LEN] {
    let mut out = [0u8; SIGNED_TRAILER_LEN];
    let version = rollback_version.to_le_bytes();
    let fields = SIGNATURE_MAGIC.iter().chain(&version).chain(key_id);
    for (to, from) in out.iter_mut().zip(fields) {
        *to = *from;
    }
    out
}

/// A weight image split into its blob and, if it is signed, its trailer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Image<'a> {
    /// The blob (the whole image if it is unsigned).
    pub blob: &'a [u8],
    /// The trailer of a signed image.
    pub trailer: Option<Trailer>,
    /// The bytes the signature covers: the blob and the trailer up to the signature (empty if unsigned).
    pub signed_bytes: &'a [u8],
}

impl<'a> Image<'a> {
    /// Splits `image` (see the module docs for when an image is signed). Never fails: bytes that are not a signed
    /// image are an unsigned blob, which the blob decoder then accepts or refuses.
    pub fn split(image: &'a [u8]) -> Image<'a> {
        let unsigned = Image {
            blob: image,
            trailer: None,
            signed_bytes: &[],
        };
        // Every step a checked split (no index, so no panic path: the size probe checks it).
        let Some((blob, trailer)) = image.split_last_chunk::<TRAILER_LEN>() else {
            return unsigned;
        };
        let Some((magic, rest)) = trailer.split_first_chunk::<4>() else {
            return unsigned;
        };
        let Some((version, rest)) = rest.split_first_chunk::<4>() else {
            return unsigned;
        };
        let Some((key_id, signature)) = rest.split_first_chunk::<KEY_ID_LEN>() else {
            return unsigned;
        };
        let Ok(signature) = <[u8; SIGNATURE_LEN]>::try_from(signature) else {
            return unsigned;
        };
        let Some((signed_bytes, _)) = image.split_at_checked(blob.len() + SIGNED_TRAILER_LEN) else {
            return unsigned;
        };
        if *magic != SIGNATURE_MAGIC || !ends_with_own_crc(blob) {
            return unsigned;
        }
        Image {
            blob,
            trailer: Some(Trailer {
                rollback_version: u32::from_le_bytes(*version),
                key_id: *key_id,
                signature,
            }),
            signed_bytes,
        }
    }
}

/// Whether `bytes` is long enough for a blob and ends with the CRC-32 of the bytes before its last four.
fn ends_with_own_crc(bytes: &[u8]) -> bool {
    if bytes.len() < HEADER_LEN + CRC_LEN {
        return false;
    }
    match bytes.split_last_chunk::<CRC_LEN>() {
        Some((covered, stored)) => crc32(covered) == u32::from_le_bytes(*stored),
        None => false,
    }
}

/// Why a signed image was refused by [`verify`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum SignatureError {
    /// The image has no signature trailer (it is unsigned, or its trailer is cut off or damaged).
    Missing,
    /// Signed by a key that is not among the trusted ones.
    UnknownKey {
        /// The key id in the trailer.
        key_id: [u8; KEY_ID_LEN],
    },
    /// A trusted key's id, but the signature does not verify: the bytes were changed after signing, or the
    /// signature is not that key's.
    BadSignature,
    /// A trusted key is not a valid Ed25519 public key (a firmware built with a damaged key).
    BadTrustedKey {
        /// Its index among the trusted keys.
        index: usize,
    },
}

impl core::fmt::Display for SignatureError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            SignatureError::Missing => f.write_str(
                "no signature trailer (the image is unsigned, or its trailer is cut off or damaged)",
            ),
            SignatureError::UnknownKey { key_id } => {
                f.write_str("signed by key ")?;
                for byte in key_id {
                    write!(f, "{byte:02x}")?;
                }
                f.write_str("…, which is not trusted")
            }
            SignatureError::BadSignature => {
                f.write_str("the signature does not verify (the bytes were changed after signing)")
            }
            SignatureError::BadTrustedKey { index } => {
                write!(f, "trusted key {index} is not a valid Ed25519 public key")
            }
        }
    }
}

impl core::error::Error for SignatureError {}

/// A signed image whose signature verified.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Verified<'a> {
    /// The blob.
    pub blob: &'a [u8],
    /// Its rollback version.
    pub rollback_version: u32,
    /// The index of the trusted key that signed it.
    pub key_index: usize,
}

/// Verifies `image`'s signature against the trusted public keys (the one whose id the trailer names; strict
/// RFC 8032 verification, which refuses non-canonical signatures and small-order keys). Does not decode the blob.
#[cfg(feature = "verify")]
pub fn verify<'a>(
    image: &'a [u8],
    trusted_keys: &[[u8; PUBLIC_KEY_LEN]],
) -> Result<Verified<'a>, SignatureError> {
    let split = Image::split(image);
    let trailer = split.trailer.ok_or(SignatureError::Missing)?;
    let (key_index, key) = trusted_keys
        .iter()
        .enumerate()
        .find(|(_, key)| key_id(key) == trailer.key_id)
        .ok_or(SignatureError::UnknownKey {
            key_id: trailer.key_id,
        })?;
    let key = ed25519_dalek::VerifyingKey::from_bytes(key)
        .map_err(|_| SignatureError::BadTrustedKey { index: key_index })?;
    let signature = ed25519_dalek::Signature::from_bytes(&trailer.signature);
    key.verify_strict(split.signed_bytes, &signature)
        .map_err(|_| SignatureError::BadSignature)?;
    Ok(Verified {
        blob: split.blob,
        rollback_version: trailer.rollback_version,
        key_index,
    })
}

/// Why [`sign`] could not sign.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum SignError {
    /// The bytes are not a blob that ends with its own CRC-32 (nothing to sign).
    NotABlob,
    /// `out` is shorter than the signed image ([`TRAILER_LEN`] more bytes than the blob).
    BufferTooSmall {
        /// Bytes the signed image takes.
        needed: usize,
    },
}

impl core::fmt::Display for SignError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            SignError::NotABlob => f.write_str("not a weight blob (it does not end with its own CRC-32)"),
            SignError::BufferTooSmall { needed } => {
                write!(f, "the signed image takes {needed} bytes, more than the buffer")
            }
        }
    }
}

impl core::error::Error for SignError {}

/// Signs `image` (a blob, or a signed image whose old trailer is replaced) with the Ed25519 key whose 32-byte
/// secret seed is `secret_key`, giving it `rollback_version`; writes the signed image into `out` and returns its
/// length. Deterministic (Ed25519 needs no randomness to sign).
#[cfg(feature = "sign")]
pub fn sign(
    image: &[u8],
    rollback_version: u32,
    secret_key: &[u8; 32],
    out: &mut [u8],
) -> Result<usize, SignError> {
    use ed25519_dalek::Signer;
    let blob = Image::split(image).blob;
    if !ends_with_own_crc(blob) {
        return Err(SignError::NotABlob);
    }
    let needed = blob.len() + TRAILER_LEN;
    let out = out
        .get_mut(..needed)
        .ok_or(SignError::BufferTooSmall { needed })?;
    let key = ed25519_dalek::SigningKey::from_bytes(secret_key);
    let signed_len = blob.len() + SIGNED_TRAILER_LEN;
    out[..blob.len()].copy_from_slice(blob);
    out[blob.len()..signed_len].copy_from_slice(&signed_trailer_bytes(
        rollback_version,
        &key_id(key.verifying_key().as_bytes()),
    ));
    let signature = key.sign(&out[..signed_len]);
    out[signed_len..].copy_from_slice(&signature.to_bytes());
    Ok(needed)
}

/// The Ed25519 public key of the 32-byte secret seed `secret_key`.
#[cfg(feature = "sign")]
pub fn public_key(secret_key: &[u8; 32]) -> [u8; PUBLIC_KEY_LEN] {
    ed25519_dalek::SigningKey::from_bytes(secret_key)
        .verifying_key()
        .to_bytes()
}

//! Signed images (`estimator::signature`, `BLOB.md` "Signed images"): the layout, what the decoder makes of a
//! signed image, and every way `verify` refuses one.

mod common;

use common::*;
use estimator::signature::{
    key_id, public_key, sign, verify, Image, SignError, SignatureError, SIGNATURE_MAGIC, TRAILER_LEN,
};
use estimator::{crc32, BlobError, Model};

/// RFC 8032 §7.1, test 1: the secret key and its public key (a known answer, from the RFC).
const RFC_SECRET: &str = "9d61b19deffd5a60ba844af492ec2cc44449c5697b326919703bac031cae7f60";
const RFC_PUBLIC: &str = "d75a980182b10ab7d54bfed3c964073a0ee172f3daa62325af021a68f707511a";

fn hex32(text: &str) -> [u8; 32] {
    let mut out = [0u8; 32];
    for (i, byte) in out.iter_mut().enumerate() {
        *byte = u8::from_str_radix(&text[2 * i..2 * i + 2], 16).unwrap();
    }
    out
}

const OTHER_SECRET: [u8; 32] = [7u8; 32];

fn golden() -> Vec<u8> {
    let w = golden_weights();
    encode_vec(GOLDEN_SET, &w.view(), &golden_provenance())
}

fn signed(blob: &[u8], version: u32, secret: &[u8; 32]) -> Vec<u8> {
    let mut out = vec![0u8; blob.len() + TRAILER_LEN];
    let len = sign(blob, version, secret, &mut out).unwrap();
    assert_eq!(len, Image::split(blob).blob.len() + TRAILER_LEN);
    out.truncate(len);
    out
}

/// Re-seals the blob part of a signed image after an edit: its CRC made right again, as an attacker can.
fn reseal_blob_part(image: &mut [u8]) {
    let blob_len = image.len() - TRAILER_LEN;
    let crc = crc32(&image[..blob_len - 4]);
    image[blob_len - 4..blob_len].copy_from_slice(&crc.to_le_bytes());
}

#[test]
fn the_public_key_of_the_rfc_8032_secret_is_the_rfc_s() {
    assert_eq!(public_key(&hex32(RFC_SECRET)), hex32(RFC_PUBLIC));
}

#[test]
fn a_signed_image_is_the_blob_then_magic_version_key_id_and_signature() {
    let blob = golden();
    let secret = hex32(RFC_SECRET);
    let image = signed(&blob, 0x0102_0304, &secret);
    assert_eq!(&image[..blob.len()], &blob[..]);
    let trailer = &image[blob.len()..];
    assert_eq!(trailer[..4], SIGNATURE_MAGIC);
    assert_eq!(trailer[4..8], [4, 3, 2, 1]);
    assert_eq!(trailer[8..16], hex32(RFC_PUBLIC)[..8]);
    let split = Image::split(&image);
    assert_eq!(split.blob, &blob[..]);
    assert_eq!(split.signed_bytes, &image[..image.len() - 64]);
    let t = split.trailer.expect("signed");
    assert_eq!(t.rollback_version, 0x0102_0304);
    assert_eq!(t.key_id, key_id(&hex32(RFC_PUBLIC)));
    assert_eq!(t.signature[..], image[image.len() - 64..]);
    // Ed25519 is deterministic: signing again gives the same bytes.
    assert_eq!(signed(&blob, 0x0102_0304, &secret), image);
}

#[test]
fn the_decoder_reads_a_signed_images_blob_and_inspect_reports_its_trailer() {
    let blob = golden();
    let image = signed(&blob, 9, &hex32(RFC_SECRET));
    let plain: Model<6, 15> = estimator::decode(&blob).unwrap();
    let from_image: Model<6, 15> = estimator::decode(&image).unwrap();
    assert_eq!(plain, from_image);
    let header = estimator::inspect(&image).unwrap();
    assert_eq!(header.encoded_len, blob.len());
    assert_eq!(header.signature.map(|t| t.rollback_version), Some(9));
    assert_eq!(estimator::inspect(&blob).unwrap().signature, None);
}

#[test]
fn a_damaged_trailer_is_trailing_bytes_to_the_decoder() {
    let blob = golden();
    let image = signed(&blob, 1, &hex32(RFC_SECRET));
    let mut bad_magic = image.clone();
    bad_magic[blob.len()] ^= 1;
    let truncated = &image[..image.len() - 1];
    for bytes in [&bad_magic[..], truncated] {
        assert!(Image::split(bytes).trailer.is_none());
        // Taken as one blob whose last four bytes are not its CRC.
        assert!(matches!(
            estimator::decode::<6, 15>(bytes),
            Err(BlobError::BadCrc { .. })
        ));
    }
}

#[test]
fn verify_accepts_the_trusted_keys_signature_and_names_the_key_and_version() {
    let blob = golden();
    let secret = hex32(RFC_SECRET);
    let image = signed(&blob, 42, &secret);
    let trusted = [public_key(&OTHER_SECRET), public_key(&secret)];
    let verified = verify(&image, &trusted).unwrap();
    assert_eq!(verified.blob, &blob[..]);
    assert_eq!(verified.rollback_version, 42);
    assert_eq!(verified.key_index, 1);
}

#[test]
fn verify_refuses_unsigned_other_keys_changed_bytes_and_cut_signatures() {
    let blob = golden();
    let secret = hex32(RFC_SECRET);
    let trusted = [public_key(&secret)];
    let image = signed(&blob, 5, &secret);

    assert_eq!(verify(&blob, &trusted), Err(SignatureError::Missing));
    assert_eq!(
        verify(&image[..image.len() - 1], &trusted),
        Err(SignatureError::Missing)
    );

    let by_other = signed(&blob, 5, &OTHER_SECRET);
    assert_eq!(
        verify(&by_other, &trusted),
        Err(SignatureError::UnknownKey {
            key_id: key_id(&public_key(&OTHER_SECRET))
        })
    );

    // Another key's signature under the trusted key's id.
    let mut forged_id = by_other.clone();
    let at = blob.len() + 8;
    forged_id[at..at + 8].copy_from_slice(&key_id(&trusted[0]));
    assert_eq!(verify(&forged_id, &trusted), Err(SignatureError::BadSignature));

    // A higher version written over the signed one.
    let mut bumped = image.clone();
    bumped[blob.len() + 4] = 6;
    assert_eq!(verify(&bumped, &trusted), Err(SignatureError::BadSignature));

    // A weight changed and the blob's CRC made right again.
    let mut edited = image.clone();
    edited[20] ^= 0x40;
    reseal_blob_part(&mut edited);
    assert!(Image::split(&edited).trailer.is_some());
    assert_eq!(verify(&edited, &trusted), Err(SignatureError::BadSignature));

    // One bit of the signature flipped.
    let mut flipped = image.clone();
    let last = flipped.len() - 1;
    flipped[last] ^= 1;
    assert_eq!(verify(&flipped, &trusted), Err(SignatureError::BadSignature));

    // No trusted key at all.
    assert!(matches!(
        verify(&image, &[]),
        Err(SignatureError::UnknownKey { .. })
    ));
}

#[test]
fn signing_a_signed_image_replaces_its_trailer() {
    let blob = golden();
    let secret = hex32(RFC_SECRET);
    let first = signed(&blob, 1, &OTHER_SECRET);
    let again = signed(&first, 2, &secret);
    assert_eq!(again, signed(&blob, 2, &secret));
    assert_eq!(
        verify(&again, &[public_key(&secret)]).map(|v| v.rollback_version),
        Ok(2)
    );
}

#[test]
fn sign_refuses_what_is_not_a_blob_and_a_short_buffer() {
    let blob = golden();
    let secret = hex32(RFC_SECRET);
    let mut out = vec![0u8; blob.len() + TRAILER_LEN];
    let mut corrupt = blob.clone();
    corrupt[10] ^= 1;
    assert_eq!(sign(&corrupt, 1, &secret, &mut out), Err(SignError::NotABlob));
    assert_eq!(
        sign(&blob, 1, &secret, &mut out[..blob.len()]),
        Err(SignError::BufferTooSmall {
            needed: blob.len() + TRAILER_LEN
        })
    );
}

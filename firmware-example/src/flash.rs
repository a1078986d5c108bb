//! Finding and decoding the weight blob in its flash region.
//!
//! A blob (`estimator::blob`, layout in the estimator's `BLOB.md`) carries no length field: it is magic, version,
//! body, then the CRC-32 of everything before the CRC. It is flashed as-is at the start of the region, and the rest
//! of the region is whatever erased flash reads as. So the firmware finds the blob's end by its CRC: the blob is the
//! shortest prefix of the region that ends with the CRC-32 of the bytes before it and decodes. A wrong magic or
//! version is reported as such; a region where no prefix ends with its own CRC is [`BlobFault::NoCrcMatch`] (a
//! corrupt or truncated blob); a prefix whose CRC matches but whose content is refused gets the estimator's own
//! error.

use estimator::blob::{CRC_LEN, FORMAT_VERSION, FORMAT_VERSION_UNFILTERED, HEADER_LEN, MAGIC};
use estimator::{Model, SensorySet};

use crate::fault::BlobFault;
use estimator::crc::crc32_update;

/// Lengths `n` (shortest first) such that `region[..n]` ends with the CRC-32 of `region[..n - 4]`.
pub fn crc_candidates(region: &[u8]) -> impl Iterator<Item = usize> + '_ {
    let mut register = 0xFFFF_FFFF_u32;
    let mut covered = 0usize;
    core::iter::from_fn(move || {
        while covered + CRC_LEN <= region.len() {
            let n = covered + CRC_LEN;
            let matches = covered >= HEADER_LEN
                && region.get(covered..n).is_some_and(|stored| {
                    stored
                        .iter()
                        .rev()
                        .fold(0u32, |acc, &b| (acc << 8) | u32::from(b))
                        == !register
                });
            register = crc32_update(register, region[covered]);
            covered += 1;
            if matches {
                return Some(n);
            }
        }
        None
    })
}

/// Decodes the weight blob at the start of `region` (see the module docs for how its end is found) straight into
/// `model` (no model-sized temporaries: `estimator::blob::decode_into`), refusing a network for another sensory set
/// than `expected` (any set with `None`); returns the blob's length. On error `model` refuses every estimate.
pub fn decode_region_into<const MAX_INPUTS: usize, const MAX_HIDDEN: usize>(
    region: &[u8],
    expected: Option<SensorySet>,
    model: &mut Model<MAX_INPUTS, MAX_HIDDEN>,
) -> Result<usize, BlobFault> {
    // Magic and version come first: a region that is no blob at all says so.
    if region.get(..MAGIC.len()) != Some(&MAGIC[..]) {
        return Err(BlobFault::BadMagic);
    }
    match region.get(MAGIC.len()) {
        Some(version) if (FORMAT_VERSION_UNFILTERED..=FORMAT_VERSION).contains(version) => {}
        Some(&found) => return Err(BlobFault::UnsupportedVersion { found }),
        None => return Err(BlobFault::Truncated),
    }
    let mut first_error = None;
    for len in crc_candidates(region) {
        match estimator::blob::decode_into(&region[..len], expected, model) {
            Ok(()) => return Ok(len),
            Err(e) => {
                first_error.get_or_insert(e);
            }
        }
    }
    Err(first_error.map_or(BlobFault::NoCrcMatch, BlobFault::from))
}

/// [`decode_region_into`] returning the model by value (convenient on a host; on a target it costs a model-sized
/// stack temporary).
pub fn decode_region<const MAX_INPUTS: usize, const MAX_HIDDEN: usize>(
    region: &[u8],
    expected: Option<SensorySet>,
) -> Result<Model<MAX_INPUTS, MAX_HIDDEN>, BlobFault> {
    let mut model = Model::empty();
    decode_region_into(region, expected, &mut model).map(|_| model)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    #[test]
    fn crc_register_matches_the_estimators_crc32() {
        let bytes = b"123456789";
        let register = bytes.iter().fold(0xFFFF_FFFF, |r, &b| crc32_update(r, b));
        assert_eq!(!register, estimator::crc32(bytes));
        assert_eq!(!register, 0xCBF4_3926);
    }

    #[test]
    fn candidates_are_the_prefixes_that_end_in_their_crc() {
        let mut region = std::vec::Vec::from(*b"IOWB\x01payload");
        let crc = estimator::crc32(&region);
        region.extend_from_slice(&crc.to_le_bytes());
        let blob_len = region.len();
        region.extend_from_slice(&[0xFF; 40]);
        let found: std::vec::Vec<usize> = crc_candidates(&region).collect();
        assert_eq!(found.first(), Some(&blob_len));
    }

    pub(crate) fn small_blob() -> std::vec::Vec<u8> {
        blob_with_b2(0.05)
    }

    /// A 4-2-1 motor-pos-vel blob whose output bias is `b2` (different `b2`, different model).
    pub(crate) fn blob_with_b2(b2: f32) -> std::vec::Vec<u8> {
        let (w1, b1, w2) = (
            [0.5f32, -0.25, 0.125, 1.0, -1.0, 0.75, 0.3, -0.6],
            [0.1f32, -0.2],
            [0.9f32, -0.4],
        );
        let weights = estimator::NetworkWeights {
            inputs: 4,
            hidden: 2,
            input_min: &[7.0, -5.0, -9.0, -5.0],
            input_max: &[9.0, 5.0, -7.0, 5.0],
            target_min_rad: 1.5,
            target_max_rad: 4.7,
            w1: &w1,
            b1: &b1,
            w2: &w2,
            b2,
        };
        let mut out = std::vec![0u8; estimator::max_encoded_len(4, 2)];
        let n = estimator::encode(
            estimator::SensorySet::MotorPosVel,
            &weights,
            &Default::default(),
            None,
            &mut out,
        )
        .unwrap();
        out.truncate(n);
        out
    }

    #[test]
    fn a_blob_followed_by_erased_flash_decodes_as_the_blob_alone() {
        let blob = small_blob();
        let alone = estimator::decode::<12, 32>(&blob).unwrap();
        for erased in [0x00u8, 0xFF] {
            let mut region = blob.clone();
            region.resize(4096, erased);
            assert_eq!(decode_region::<12, 32>(&region, None).unwrap(), alone);
        }
        assert_eq!(
            decode_region::<12, 32>(&blob, None).unwrap(),
            alone,
            "a blob filling its region exactly"
        );
    }

    #[test]
    fn a_flipped_bit_or_a_cut_blob_is_no_crc_match() {
        let blob = small_blob();
        let mut flipped = blob.clone();
        flipped[20] ^= 0x04;
        flipped.resize(4096, 0xFF);
        assert_eq!(
            decode_region::<12, 32>(&flipped, None).unwrap_err(),
            BlobFault::NoCrcMatch
        );
        let mut cut = blob[..blob.len() - 1].to_vec();
        cut.resize(4096, 0x00);
        assert_eq!(
            decode_region::<12, 32>(&cut, None).unwrap_err(),
            BlobFault::NoCrcMatch
        );
    }

    #[test]
    fn erased_flash_is_bad_magic() {
        assert_eq!(
            decode_region::<12, 32>(&[0u8; 256], None).unwrap_err(),
            BlobFault::BadMagic
        );
        assert_eq!(
            decode_region::<12, 32>(&[0xFF; 256], None).unwrap_err(),
            BlobFault::BadMagic
        );
    }

    #[test]
    fn a_blob_header_without_a_matching_crc_is_no_crc_match() {
        let mut region = std::vec::Vec::from(*b"IOWB\x01");
        region.extend_from_slice(&[0x5A; 200]);
        assert_eq!(
            decode_region::<12, 32>(&region, None).unwrap_err(),
            BlobFault::NoCrcMatch
        );
        region[4] = 9;
        assert_eq!(
            decode_region::<12, 32>(&region, None).unwrap_err(),
            BlobFault::UnsupportedVersion { found: 9 }
        );
    }
}

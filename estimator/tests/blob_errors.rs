//! Every `BlobError` variant, each triggered by a crafted blob (or weight view), and the byte offsets of `BLOB.md`.

mod common;

use common::*;
use estimator::{blob, BlobError, Model, NetworkWeights, Provenance, SensorySet};

/// Offsets of a 6-15-1 blob (`BLOB.md`, "Worked example").
const OFF_SET: usize = 5;
const OFF_INPUTS: usize = 6;
const OFF_HIDDEN: usize = 7;
const OFF_INPUT_MIN: usize = 9;
const OFF_INPUT_MAX: usize = 34;
const OFF_TARGET_MIN: usize = 58;
const OFF_W1_LEN: usize = 66;
const OFF_W1: usize = 67;
const OFF_B2: usize = 549;
const OFF_PROVENANCE: usize = 553;

fn golden() -> Vec<u8> {
    let w = golden_weights();
    encode_vec(GOLDEN_SET, &w.view(), &golden_provenance())
}

fn decode(bytes: &[u8]) -> Result<Model<6, 32>, BlobError> {
    blob::decode::<6, 32>(bytes)
}

fn f32_at(bytes: &[u8], offset: usize) -> f32 {
    f32::from_le_bytes(bytes[offset..offset + 4].try_into().unwrap())
}

/// `bytes` with `f32` `v` written at `offset` and the CRC re-sealed.
fn with_f32(mut bytes: Vec<u8>, offset: usize, v: f32) -> Vec<u8> {
    bytes[offset..offset + 4].copy_from_slice(&v.to_le_bytes());
    reseal(&mut bytes);
    bytes
}

#[test]
fn byte_offsets_match_blob_md() {
    let b = golden();
    let w = golden_weights();
    assert_eq!(b.len(), 587);
    assert_eq!(&b[..5], b"IOWB\x01");
    assert_eq!(
        (b[OFF_SET], b[OFF_INPUTS], b[OFF_HIDDEN], b[OFF_INPUT_MIN - 1]),
        (1, 6, 15, 6)
    );
    assert_eq!(f32_at(&b, OFF_INPUT_MIN), w.input_min[0]);
    assert_eq!(b[OFF_INPUT_MAX - 1], 6);
    assert_eq!(f32_at(&b, OFF_INPUT_MAX + 20), w.input_max[5]);
    assert_eq!(f32_at(&b, OFF_TARGET_MIN), GOLDEN_TARGET_MIN_RAD);
    assert_eq!(f32_at(&b, OFF_TARGET_MIN + 4), GOLDEN_TARGET_MAX_RAD);
    assert_eq!(b[OFF_W1_LEN], 90);
    assert_eq!(f32_at(&b, OFF_W1), w.w1[0]);
    assert_eq!(f32_at(&b, OFF_W1 + 4 * 89), w.w1[89]);
    assert_eq!(b[OFF_W1 + 360], 15); // b1 length
    assert_eq!(f32_at(&b, OFF_W1 + 361), w.b1[0]);
    assert_eq!(b[OFF_W1 + 421], 15); // w2 length
    assert_eq!(f32_at(&b, OFF_W1 + 422), w.w2[0]);
    assert_eq!(f32_at(&b, OFF_B2), GOLDEN_B2);
    // seed 20 210 527 = 0x0134_635F as a LEB128 varint: DF C6 D1 09.
    assert_eq!(&b[OFF_PROVENANCE..OFF_PROVENANCE + 4], &[0xDF, 0xC6, 0xD1, 0x09]);
    assert_eq!(f32_at(&b, OFF_PROVENANCE + 4), 15.0);
    assert_eq!(&b[OFF_PROVENANCE + 8..OFF_PROVENANCE + 12], b"\x03low");
    let crc = u32::from_le_bytes(b[583..].try_into().unwrap());
    assert_eq!(crc, estimator::crc32(&b[..583]));
}

#[test]
fn bad_magic_is_refused() {
    let mut b = golden();
    b[0] = b'X';
    assert_eq!(decode(&b).unwrap_err(), BlobError::BadMagic);
    assert_eq!(blob::inspect(&b).unwrap_err(), BlobError::BadMagic);
}

#[test]
fn unsupported_version_is_refused_even_with_a_valid_crc() {
    for version in [0, 3, 255] {
        let mut b = golden();
        b[4] = version;
        reseal(&mut b);
        assert_eq!(
            decode(&b).unwrap_err(),
            BlobError::UnsupportedVersion { found: version }
        );
    }
}

#[test]
fn truncated_blobs_are_refused() {
    let b = golden();
    for len in [0, 3, 4, 5, 8] {
        assert_eq!(
            decode(&b[..len]).unwrap_err(),
            BlobError::Truncated,
            "length {len}"
        );
    }
    // A body cut short, with a CRC that matches what is left: the structure itself is truncated.
    let mut short = b[..OFF_W1 + 10].to_vec();
    short.extend_from_slice(&[0; 4]);
    reseal(&mut short);
    assert_eq!(decode(&short).unwrap_err(), BlobError::Truncated);
    assert_eq!(blob::inspect(&short).unwrap_err(), BlobError::Truncated);
}

#[test]
fn corrupted_byte_is_caught_by_the_crc() {
    let mut b = golden();
    b[OFF_W1 + 7] ^= 0x10;
    let stored = u32::from_le_bytes(b[583..].try_into().unwrap());
    match decode(&b).unwrap_err() {
        BlobError::BadCrc { stored: s, computed } => {
            assert_eq!(s, stored);
            assert_eq!(computed, estimator::crc32(&b[..583]));
        }
        other => panic!("expected BadCrc, got {other:?}"),
    }
    // inspect still reads the header, flagging the CRC.
    let header = blob::inspect(&b).unwrap();
    assert!(!header.crc_ok());
    assert_eq!(header.hidden, 15);
}

#[test]
fn trailing_bytes_before_the_crc_are_refused() {
    let b = golden();
    let mut long = b[..583].to_vec();
    long.extend_from_slice(&[0xAA, 0xBB, 0, 0, 0, 0]);
    reseal(&mut long);
    assert_eq!(decode(&long).unwrap_err(), BlobError::TrailingBytes { count: 2 });
}

#[test]
fn malformed_fields_are_refused() {
    let b = golden();
    // An over-long varint for `hidden` (six bytes with continuation bits: more than 32 bits).
    let mut over = b[..OFF_HIDDEN].to_vec();
    over.extend_from_slice(&[0x8F, 0x80, 0x80, 0x80, 0x80, 0x00]);
    over.extend_from_slice(&b[OFF_HIDDEN + 1..]);
    reseal(&mut over);
    assert_eq!(
        decode(&over).unwrap_err(),
        BlobError::Malformed { field: "hidden" }
    );
    // An unknown stop-reason code (byte 581).
    let mut stop = b.clone();
    stop[581] = 77;
    reseal(&mut stop);
    assert_eq!(
        decode(&stop).unwrap_err(),
        BlobError::Malformed {
            field: "provenance.stop_reason"
        }
    );
    // A label byte that is not printable ASCII.
    let mut label = b.clone();
    label[OFF_PROVENANCE + 9] = 0xFF;
    reseal(&mut label);
    assert_eq!(
        decode(&label).unwrap_err(),
        BlobError::Malformed {
            field: "provenance.plant_preset"
        }
    );
    // A label longer than 16 bytes (length prefix 17, shifting the rest).
    let mut long = b[..OFF_PROVENANCE + 8].to_vec();
    long.push(17);
    long.extend_from_slice(b"seventeen-bytes!!");
    long.extend_from_slice(&b[OFF_PROVENANCE + 12..]);
    reseal(&mut long);
    assert_eq!(
        decode(&long).unwrap_err(),
        BlobError::Malformed {
            field: "provenance.plant_preset"
        }
    );
}

#[test]
fn unknown_sensory_set_code_is_refused() {
    let mut b = golden();
    b[OFF_SET] = 9;
    reseal(&mut b);
    assert_eq!(decode(&b).unwrap_err(), BlobError::UnknownSensorySet { code: 9 });
}

#[test]
fn wrong_sensory_set_is_refused_when_one_is_expected() {
    let b = golden();
    let err = blob::decode_expecting::<6, 32>(&b, SensorySet::AllMotor).unwrap_err();
    assert_eq!(
        err,
        BlobError::WrongSensorySet {
            expected: SensorySet::AllMotor,
            found: SensorySet::BioInspired
        }
    );
    // All Motor Data also has 6 inputs, so a blob relabelled to it decodes without an expectation.
    let mut relabelled = b.clone();
    relabelled[OFF_SET] = SensorySet::AllMotor.code();
    reseal(&mut relabelled);
    assert_eq!(decode(&relabelled).unwrap().sensory_set, SensorySet::AllMotor);
}

#[test]
fn dimensions_that_disagree_are_refused() {
    let b = golden();
    // Input count 4 for the bio-inspired set (6).
    let mut inputs = b.clone();
    inputs[OFF_INPUTS] = 4;
    reseal(&mut inputs);
    assert_eq!(
        decode(&inputs).unwrap_err(),
        BlobError::DimensionMismatch {
            field: "inputs",
            expected: 6,
            found: 4
        }
    );
    // w1 length prefix 89 instead of 6 × 15 = 90.
    let mut w1 = b.clone();
    w1[OFF_W1_LEN] = 89;
    reseal(&mut w1);
    assert_eq!(
        decode(&w1).unwrap_err(),
        BlobError::DimensionMismatch {
            field: "w1",
            expected: 90,
            found: 89
        }
    );
    // Zero hidden units.
    let mut zero = b.clone();
    zero[OFF_HIDDEN] = 0;
    reseal(&mut zero);
    assert_eq!(
        decode(&zero).unwrap_err(),
        BlobError::DimensionMismatch {
            field: "hidden",
            expected: 1,
            found: 0
        }
    );
}

#[test]
fn network_larger_than_the_storage_is_refused() {
    let b = golden();
    assert_eq!(
        blob::decode::<6, 8>(&b).unwrap_err(),
        BlobError::TooLarge {
            inputs: 6,
            hidden: 15,
            max_inputs: 6,
            max_hidden: 8
        }
    );
    assert_eq!(
        blob::decode::<4, 32>(&b).unwrap_err(),
        BlobError::TooLarge {
            inputs: 6,
            hidden: 15,
            max_inputs: 4,
            max_hidden: 32
        }
    );
    // Exactly fitting storage is enough, and larger storage gives the same estimates.
    let exact = blob::decode::<6, 15>(&b).unwrap();
    let large = blob::decode::<12, 64>(&b).unwrap();
    let x = golden_input();
    assert_eq!(exact.estimate(&x).unwrap(), large.estimate(&x).unwrap());
    // inspect needs no capacity at all.
    assert_eq!(blob::inspect(&b).unwrap().hidden, 15);
}

#[test]
fn non_finite_values_are_refused() {
    let b = golden();
    let nan_weight = with_f32(b.clone(), OFF_W1 + 4 * 13, f32::NAN);
    assert_eq!(
        decode(&nan_weight).unwrap_err(),
        BlobError::NonFiniteWeight {
            field: "w1",
            index: 13
        }
    );
    let inf_bias = with_f32(b.clone(), OFF_B2, f32::INFINITY);
    assert_eq!(
        decode(&inf_bias).unwrap_err(),
        BlobError::NonFiniteWeight {
            field: "b2",
            index: 0
        }
    );
    let inf_range = with_f32(b.clone(), OFF_INPUT_MAX + 8, f32::NEG_INFINITY);
    assert_eq!(
        decode(&inf_range).unwrap_err(),
        BlobError::NonFiniteWeight {
            field: "input_max",
            index: 2
        }
    );
}

#[test]
fn empty_or_reversed_ranges_are_refused() {
    let b = golden();
    // input_min[3] = input_max[3] = 7.
    let empty = with_f32(b.clone(), OFF_INPUT_MIN + 12, 7.0);
    assert_eq!(
        decode(&empty).unwrap_err(),
        BlobError::InvalidRange {
            field: "input_range",
            index: 3
        }
    );
    assert_eq!(
        blob::inspect(&empty).unwrap_err(),
        BlobError::InvalidRange {
            field: "input_range",
            index: 3
        }
    );
    // target_min > target_max.
    let reversed = with_f32(b.clone(), OFF_TARGET_MIN, 10.0);
    assert_eq!(
        decode(&reversed).unwrap_err(),
        BlobError::InvalidRange {
            field: "target_range",
            index: 0
        }
    );
    // A range so wide that max − min overflows.
    let wide = with_f32(with_f32(b.clone(), OFF_INPUT_MIN, -3e38), OFF_INPUT_MAX, 3e38);
    assert_eq!(
        decode(&wide).unwrap_err(),
        BlobError::InvalidRange {
            field: "input_range",
            index: 0
        }
    );
}

#[test]
fn over_long_or_non_ascii_plant_labels_are_refused() {
    assert_eq!(Provenance::preset_label("sixteen-bytes-ok").unwrap().len(), 16);
    assert_eq!(
        Provenance::preset_label("seventeen-bytes!!").unwrap_err(),
        BlobError::LabelTooLong
    );
    assert_eq!(
        Provenance::preset_label("kT1\tbm2").unwrap_err(),
        BlobError::InvalidLabel
    );
    assert_eq!(
        Provenance::preset_label("très").unwrap_err(),
        BlobError::InvalidLabel
    );
    // A label set directly (it is a public field) is checked by the encoder.
    let mut p = golden_provenance();
    p.plant_preset = estimator::heapless::String::try_from("naïve").unwrap();
    let w = golden_weights();
    let mut buf = vec![0u8; 1024];
    assert_eq!(
        estimator::encode(GOLDEN_SET, &w.view(), &p, None, &mut buf).unwrap_err(),
        BlobError::InvalidLabel
    );
}

#[test]
fn encoder_refuses_a_small_buffer_and_invalid_weights() {
    let w = golden_weights();
    let view = w.view();
    let p = golden_provenance();
    let mut small = [0u8; 100];
    assert_eq!(
        estimator::encode(GOLDEN_SET, &view, &p, None, &mut small).unwrap_err(),
        BlobError::BufferTooSmall {
            needed: blob::max_encoded_len(6, 15),
            available: 100
        }
    );
    let mut buf = vec![0u8; 1024];
    assert_eq!(
        estimator::encode(SensorySet::AllAvailable, &view, &p, None, &mut buf).unwrap_err(),
        BlobError::DimensionMismatch {
            field: "inputs",
            expected: 12,
            found: 6
        }
    );
    let mut b1 = w.b1.clone();
    b1[4] = f32::NAN;
    let bad = NetworkWeights { b1: &b1, ..view };
    assert_eq!(
        estimator::encode(GOLDEN_SET, &bad, &p, None, &mut buf).unwrap_err(),
        BlobError::NonFiniteWeight {
            field: "b1",
            index: 4
        }
    );
    let short = NetworkWeights {
        w2: &w.w2[..14],
        ..view
    };
    assert_eq!(
        estimator::encode(GOLDEN_SET, &short, &p, None, &mut buf).unwrap_err(),
        BlobError::DimensionMismatch {
            field: "w2",
            expected: 15,
            found: 14
        }
    );
}

#[test]
fn every_error_displays_a_message() {
    let errors = [
        BlobError::BadMagic,
        BlobError::UnsupportedVersion { found: 9 },
        BlobError::Truncated,
        BlobError::BadCrc {
            stored: 1,
            computed: 2,
        },
        BlobError::TrailingBytes { count: 3 },
        BlobError::Malformed { field: "hidden" },
        BlobError::UnknownSensorySet { code: 7 },
        BlobError::WrongSensorySet {
            expected: SensorySet::AllMotor,
            found: SensorySet::BioInspired,
        },
        BlobError::DimensionMismatch {
            field: "w1",
            expected: 90,
            found: 89,
        },
        BlobError::TooLarge {
            inputs: 6,
            hidden: 40,
            max_inputs: 6,
            max_hidden: 32,
        },
        BlobError::NonFiniteWeight {
            field: "w1",
            index: 3,
        },
        BlobError::InvalidRange {
            field: "input_range",
            index: 2,
        },
        BlobError::InvalidInputFilter,
        BlobError::LabelTooLong,
        BlobError::InvalidLabel,
        BlobError::BufferTooSmall {
            needed: 653,
            available: 100,
        },
    ];
    for e in errors {
        let text = e.to_string();
        assert!(text.len() > 10, "{e:?} displays as {text:?}");
        let _: &dyn core::error::Error = &e;
    }
    assert!(BlobError::TooLarge {
        inputs: 6,
        hidden: 40,
        max_inputs: 6,
        max_hidden: 32
    }
    .to_string()
    .contains("6-40-1"));
    assert!(BlobError::WrongSensorySet {
        expected: SensorySet::AllMotor,
        found: SensorySet::BioInspired
    }
    .to_string()
    .contains("Bio-Inspired"));
}

#[test]
fn model_round_trips_through_encode_and_decode() {
    let b = golden();
    let model = decode(&b).unwrap();
    let mut out = vec![0u8; blob::max_encoded_len(6, 15)];
    let n = model.encode(&mut out).unwrap();
    assert_eq!(&out[..n], &b[..]);
    let w = golden_weights();
    let again = Model::<6, 32>::from_weights(GOLDEN_SET, &w.view(), golden_provenance()).unwrap();
    assert_eq!(again, model);
}

#[test]
fn decode_into_fills_a_model_in_place_and_empties_it_on_error() {
    let b = golden();
    let mut model = Model::<6, 32>::empty();
    assert_eq!(
        model.estimate(&[0.0; 6]).unwrap_err(),
        estimator::EstimateError::WrongInputCount {
            expected: 0,
            found: 6
        }
    );
    blob::decode_into(&b, Some(SensorySet::BioInspired), &mut model).unwrap();
    assert_eq!(model, decode(&b).unwrap());
    // A failed decode leaves an empty network that refuses every estimate, not the previous one.
    let mut corrupt = b.clone();
    corrupt[300] ^= 4;
    assert!(matches!(
        blob::decode_into(&corrupt, None, &mut model),
        Err(BlobError::BadCrc { .. })
    ));
    assert_eq!(model.network.inputs(), 0);
    assert!(model.estimate(&golden_input()).is_err());
    assert_eq!(
        blob::decode_into(&b, Some(SensorySet::AllMotor), &mut model).unwrap_err(),
        BlobError::WrongSensorySet {
            expected: SensorySet::AllMotor,
            found: SensorySet::BioInspired
        }
    );
    assert_eq!(model.network.hidden(), 0);
    // And decoding again restores it exactly.
    blob::decode_into(&b, None, &mut model).unwrap();
    assert_eq!(model, decode(&b).unwrap());
}

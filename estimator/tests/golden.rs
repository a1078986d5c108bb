//! The golden blob `tests/fixtures/golden-v1.blob`: it must keep decoding, to the same values, in every later
//! version of this crate (or the format version must say why not; `BLOB.md`).
//!
//! Regenerate it (only when the format version changes, as a new file `golden-vN.blob`) with
//! `cargo test -p estimator --test golden -- --ignored regenerate_golden_blob`.

mod common;

use common::*;
use estimator::{blob, Model, SensorySet, StopReason};

fn golden_bytes() -> Vec<u8> {
    std::fs::read(GOLDEN_PATH).expect("the golden blob is committed")
}

#[test]
#[ignore = "writes tests/fixtures/golden-v1.blob; run by hand when the format changes"]
fn regenerate_golden_blob() {
    let w = golden_weights();
    let bytes = encode_vec(GOLDEN_SET, &w.view(), &golden_provenance());
    std::fs::write(GOLDEN_PATH, bytes).unwrap();
}

#[test]
fn golden_blob_header_and_provenance_decode_to_the_documented_values() {
    let bytes = golden_bytes();
    assert_eq!(&bytes[..4], b"IOWB");
    assert_eq!(bytes[4], 1);
    let header = blob::inspect(&bytes).unwrap();
    assert!(header.crc_ok());
    assert_eq!(header.format_version, 1);
    assert_eq!(header.sensory_set, SensorySet::BioInspired);
    assert_eq!((header.inputs, header.hidden), (6, 15));
    assert_eq!(header.parameter_count(), 121); // SPEC §6.2
    assert_eq!(header.encoded_len, bytes.len());
    let p = header.provenance;
    assert_eq!(p, golden_provenance());
    assert_eq!(p.seed, 20_210_527);
    assert_eq!(p.plant_preset.as_str(), "low");
    assert_eq!(p.stop_reason, StopReason::MinGradient);
    assert_eq!((p.epochs_run, p.best_epoch), (2900, 2894));
}

#[test]
fn golden_blob_weights_match_their_formulas_bit_for_bit() {
    let model: Model<6, 32> = blob::decode_expecting(&golden_bytes(), SensorySet::BioInspired).unwrap();
    let w = golden_weights();
    let net = &model.network;
    assert_eq!(net.input_min(), &w.input_min[..]);
    assert_eq!(net.input_max(), &w.input_max[..]);
    assert_eq!(net.input_min(), &[-1.0, -2.0, -3.0, -4.0, -5.0, -6.0]);
    assert_eq!(net.input_max(), &[1.0, 3.0, 5.0, 7.0, 9.0, 11.0]);
    assert_eq!(
        net.target_range_rad(),
        (GOLDEN_TARGET_MIN_RAD, GOLDEN_TARGET_MAX_RAD)
    );
    for j in 0..GOLDEN_HIDDEN {
        let row = net.w1_row(j).unwrap();
        for (i, &v) in row.iter().enumerate() {
            let k = j * GOLDEN_INPUTS + i;
            assert_eq!(
                v.to_bits(),
                ((0.5 * libm::sin((k + 1) as f64)) as f32).to_bits(),
                "w1[{k}]"
            );
        }
        assert_eq!(net.b1()[j], (0.25 * libm::cos((j + 1) as f64)) as f32, "b1[{j}]");
        assert_eq!(
            net.w2()[j],
            (0.5 * libm::cos(2.0 * (j + 1) as f64)) as f32,
            "w2[{j}]"
        );
    }
    assert!(net.w1_row(GOLDEN_HIDDEN).is_none());
    assert_eq!(net.b2(), 0.125);
    // Spot values a C or Python reader can check against: w1[0] = 0.5·sin 1, w2[0] = 0.5·cos 2.
    assert!((net.w1_row(0).unwrap()[0] - 0.420_735_5).abs() < 1e-7);
    assert!((net.w2()[0] + 0.208_073_42).abs() < 1e-7);
}

#[test]
fn golden_blob_estimate_matches_an_f64_evaluation() {
    let model: Model = blob::decode(&golden_bytes()).unwrap();
    let w = golden_weights();
    let x = golden_input();
    let estimate = model.estimate(&x).unwrap();
    let reference = estimate_f64(&w.view(), &x);
    let rel = (estimate.joint_angle_rad as f64 - reference).abs() / reference.abs();
    assert!(
        rel <= 1e-6,
        "f32 {} vs f64 {reference} (relative {rel:e})",
        estimate.joint_angle_rad
    );
    assert!(!estimate.extrapolating);
}

#[test]
fn encoding_the_golden_formulas_reproduces_the_committed_bytes() {
    // The encoder is deterministic and has not drifted from the committed format.
    let w = golden_weights();
    assert_eq!(
        encode_vec(GOLDEN_SET, &w.view(), &golden_provenance()),
        golden_bytes()
    );
}

#[test]
fn golden_blob_is_within_the_700_byte_budget() {
    let n = golden_bytes().len();
    assert!(n <= 700, "{n} bytes");
    assert!(n <= blob::max_encoded_len(6, 15));
}

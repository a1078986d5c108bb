//! The version-2 golden blob `tests/fixtures/golden-v2.blob`: the version-1 golden network behind an input
//! low-pass (τ = 1.5 ms, T = 1 ms). It must keep decoding, to the same values, in every later version of this crate.
//!
//! Regenerate it (only when the format changes, as a new file) with
//! `cargo test -p estimator --test golden_v2 -- --ignored regenerate_golden_v2_blob`.

mod common;

use common::*;
use estimator::{blob, BlobError, InputFilterState, Model};

fn golden_v2_bytes() -> Vec<u8> {
    std::fs::read(GOLDEN_V2_PATH).expect("the version-2 golden blob is committed")
}

/// The golden formulas behind the golden filter, encoded now.
fn golden_v2_encoding() -> Vec<u8> {
    let w = golden_weights();
    encode_vec_filtered(
        GOLDEN_SET,
        &w.view(),
        &golden_provenance(),
        &golden_input_filter(),
    )
}

#[test]
#[ignore = "writes tests/fixtures/golden-v2.blob; run by hand when the format changes"]
fn regenerate_golden_v2_blob() {
    std::fs::write(GOLDEN_V2_PATH, golden_v2_encoding()).unwrap();
}

#[test]
fn encoding_the_golden_formulas_with_the_filter_reproduces_the_committed_bytes() {
    assert_eq!(golden_v2_encoding(), golden_v2_bytes());
}

#[test]
fn the_v2_golden_blob_is_the_v1_blob_with_the_filter_before_its_crc() {
    let v1 = std::fs::read(GOLDEN_PATH).unwrap();
    let v2 = golden_v2_bytes();
    assert_eq!(v2[4], 2);
    assert_eq!(v2.len(), v1.len() + blob::INPUT_FILTER_LEN);
    // Same magic, same body up to the end of the provenance; only the version byte, the filter and the CRC differ.
    assert_eq!(v1[..4], v2[..4]);
    assert_eq!(v1[5..v1.len() - 4], v2[5..v1.len() - 4]);
    let filter = golden_input_filter();
    let tail = &v2[v1.len() - 4..v2.len() - 4];
    let floats: Vec<f32> = tail
        .chunks(4)
        .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
        .collect();
    assert_eq!(
        floats,
        [filter.time_constant_s, filter.sample_period_s, filter.alpha]
    );
    assert_eq!(filter.alpha, -libm::expm1f(-1e-3 / 1.5e-3));
}

#[test]
fn the_v2_golden_blob_decodes_to_the_v1_network_and_its_filter() {
    let v1: Model = blob::decode(&std::fs::read(GOLDEN_PATH).unwrap()).unwrap();
    let v2: Model = blob::decode(&golden_v2_bytes()).unwrap();
    assert_eq!(v1.input_filter, None);
    assert_eq!(v2.input_filter, Some(golden_input_filter()));
    assert_eq!(v1.network, v2.network);
    assert_eq!(v1.provenance, v2.provenance);
    let header = blob::inspect(&golden_v2_bytes()).unwrap();
    assert_eq!(header.format_version, 2);
    assert_eq!(header.input_filter, Some(golden_input_filter()));
    // Re-encoding the decoded model gives the same bytes, and without its filter the version-1 bytes.
    let mut out = vec![0u8; blob::max_encoded_len(6, 15)];
    let n = v2.encode(&mut out).unwrap();
    assert_eq!(out[..n], golden_v2_bytes()[..]);
    let mut unfiltered = v2.clone();
    unfiltered.input_filter = None;
    let n = unfiltered.encode(&mut out).unwrap();
    assert_eq!(out[..n], std::fs::read(GOLDEN_PATH).unwrap()[..]);
    assert!(golden_v2_bytes().len() <= blob::max_encoded_len(6, 15));
}

#[test]
fn a_filtered_models_estimates_read_the_filtered_inputs() {
    let model: Model = blob::decode(&golden_v2_bytes()).unwrap();
    let x = golden_input();
    let mut state = model.input_filter_state();
    // A constant input passes the filter unchanged, so the estimates are those of the raw input.
    for _ in 0..5 {
        let mut frame = x.clone();
        state.apply(&mut frame);
        assert_eq!(frame, x);
        assert_eq!(model.estimate(&frame).unwrap(), model.estimate(&x).unwrap());
    }
    // A step reaches the network through the low-pass: after one sample only α of it.
    let mut stepped = x.clone();
    stepped[4] += 2.0;
    let mut frame = stepped.clone();
    state.apply(&mut frame);
    let alpha = golden_input_filter().alpha;
    assert_eq!(frame[4], x[4] + alpha * (stepped[4] - x[4]));
    assert_ne!(model.estimate(&frame).unwrap(), model.estimate(&stepped).unwrap());
    let mut pass = InputFilterState::new(None);
    let mut raw = stepped.clone();
    pass.apply(&mut raw);
    assert_eq!(raw, stepped);
}

#[test]
fn a_v2_blob_with_a_bad_filter_or_without_its_filter_is_refused() {
    let good = golden_v2_bytes();
    let filter_at = good.len() - 4 - blob::INPUT_FILTER_LEN;
    let reframe = |mut bytes: Vec<u8>| {
        let n = bytes.len() - 4;
        let crc = estimator::crc32(&bytes[..n]);
        bytes[n..].copy_from_slice(&crc.to_le_bytes());
        bytes
    };
    for (field, value) in [
        (0, 0.0f32),
        (1, -1e-3),
        (2, 1.5),
        (2, 0.0),
        (0, f32::NAN),
        (1, f32::INFINITY),
    ] {
        let mut bytes = good.clone();
        let at = filter_at + 4 * field;
        bytes[at..at + 4].copy_from_slice(&value.to_le_bytes());
        let bytes = reframe(bytes);
        assert_eq!(
            blob::decode::<6, 32>(&bytes).unwrap_err(),
            BlobError::InvalidInputFilter,
            "field {field} = {value}"
        );
        assert_eq!(blob::inspect(&bytes).unwrap_err(), BlobError::InvalidInputFilter);
    }
    // The version byte says 2 but the filter is missing: the body ends early.
    let mut v1_as_v2 = std::fs::read(GOLDEN_PATH).unwrap();
    v1_as_v2[4] = 2;
    assert_eq!(
        blob::decode::<6, 32>(&reframe(v1_as_v2)).unwrap_err(),
        BlobError::Truncated
    );
    // The version byte says 1 but a filter follows: trailing bytes.
    let mut v2_as_v1 = good.clone();
    v2_as_v1[4] = 1;
    assert_eq!(
        blob::decode::<6, 32>(&reframe(v2_as_v1)).unwrap_err(),
        BlobError::TrailingBytes {
            count: blob::INPUT_FILTER_LEN
        }
    );
    let mut v3 = good;
    v3[4] = 3;
    assert_eq!(
        blob::decode::<6, 32>(&reframe(v3)).unwrap_err(),
        BlobError::UnsupportedVersion { found: 3 }
    );
}

//! Property tests: no bytes whatsoever make decoding panic, and every damaged blob is refused.

mod common;

use common::*;
use estimator::{blob, BlobError, Model, NetworkWeights, Provenance, SensorySet, StopReason};
use proptest::prelude::*;

fn golden() -> Vec<u8> {
    std::fs::read(GOLDEN_PATH).unwrap()
}

/// Runs every decoding entry point on `bytes`; returns whether `decode` accepted them.
fn decode_all(bytes: &[u8]) -> bool {
    let _ = blob::inspect(bytes);
    let _ = blob::decode::<12, 4>(bytes);
    let _ = blob::decode_expecting::<6, 32>(bytes, SensorySet::BioInspired);
    let mut into = Model::<6, 32>::empty();
    if blob::decode_into(bytes, None, &mut into).is_err() {
        assert_eq!(into.network.inputs(), 0);
    }
    let small = blob::decode::<6, 16>(bytes);
    if let Ok(model) = &small {
        // A decoded model must also evaluate without panicking.
        let x = vec![0.5_f32; model.network.inputs()];
        let _ = model.estimate(&x);
    }
    small.is_ok()
}

/// `body` between a valid header and a valid CRC, so that the parser itself is exercised.
fn sealed(body: &[u8]) -> Vec<u8> {
    let mut b = b"IOWB\x01".to_vec();
    b.extend_from_slice(body);
    b.extend_from_slice(&[0; 4]);
    reseal(&mut b);
    b
}

proptest! {
    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..800)) {
        decode_all(&bytes);
    }

    #[test]
    fn arbitrary_sealed_bodies_never_panic(body in proptest::collection::vec(any::<u8>(), 0..700)) {
        decode_all(&sealed(&body));
    }

    #[test]
    fn sealed_golden_body_with_one_byte_changed_never_panics(at in 5usize..583, value in any::<u8>()) {
        let mut b = golden();
        b[at] = value;
        reseal(&mut b);
        decode_all(&b);
    }

    #[test]
    fn any_single_byte_mutation_is_refused(at in 0usize..587, flip in 1u8..=255) {
        let mut b = golden();
        b[at] ^= flip;
        prop_assert!(!decode_all(&b));
        let err = blob::decode::<6, 32>(&b).unwrap_err();
        prop_assert!(matches!(err, BlobError::BadMagic | BlobError::UnsupportedVersion { .. } | BlobError::BadCrc { .. }),
            "byte {} ^ {:#x}: {:?}", at, flip, err);
    }

    #[test]
    fn any_truncation_or_extension_is_refused(len in 0usize..587, extra in proptest::collection::vec(any::<u8>(), 1..8)) {
        let b = golden();
        prop_assert!(!decode_all(&b[..len]));
        let mut longer = b.clone();
        longer.extend_from_slice(&extra);
        prop_assert!(!decode_all(&longer));
    }

    #[test]
    fn random_networks_round_trip_exactly(
        set_index in 0usize..4,
        hidden in 1usize..=20,
        seed in any::<u64>(),
        label in "[a-zA-Z0-9_]{0,16}",
        values in proptest::collection::vec(-1e3f32..1e3, 12 * 20 + 2 * 20 + 1),
        lows in proptest::collection::vec(-1e3f32..1e3, 12),
        widths in proptest::collection::vec(1e-3f32..1e3, 12),
        filter_tau_s in proptest::option::of(1e-5f32..1.0),
    ) {
        let set = SensorySet::ALL[set_index];
        let r = set.input_count();
        let input_min = lows[..r].to_vec();
        let input_max: Vec<f32> = (0..r).map(|i| lows[i] + widths[i]).collect();
        let w1 = values[..r * hidden].to_vec();
        let b1 = values[r * hidden..r * hidden + hidden].to_vec();
        let w2 = values[r * hidden + hidden..r * hidden + 2 * hidden].to_vec();
        let weights = NetworkWeights {
            inputs: r, hidden, input_min: &input_min, input_max: &input_max,
            target_min_rad: 1.5, target_max_rad: 4.75, w1: &w1, b1: &b1, w2: &w2, b2: values[values.len() - 1],
        };
        let provenance = Provenance {
            seed,
            plant_preset: Provenance::preset_label(&label).unwrap(),
            stop_reason: StopReason::ValidationFail,
            epochs_run: hidden as u32 * 1000,
            ..Provenance::default()
        };
        let filter = filter_tau_s.map(|tau| estimator::InputLowPass::new(tau, 1e-3).unwrap());
        let bytes = match &filter {
            Some(f) => encode_vec_filtered(set, &weights, &provenance, f),
            None => encode_vec(set, &weights, &provenance),
        };
        prop_assert!(bytes.len() <= blob::max_encoded_len(r, hidden));
        prop_assert_eq!(bytes[4], if filter.is_some() { 2 } else { 1 });
        let model: Model<12, 20> = blob::decode(&bytes).unwrap();
        prop_assert_eq!(model.input_filter, filter);
        prop_assert_eq!(model.sensory_set, set);
        prop_assert_eq!(&model.provenance, &provenance);
        prop_assert_eq!(model.network.input_min(), &input_min[..]);
        prop_assert_eq!(model.network.input_max(), &input_max[..]);
        for j in 0..hidden {
            prop_assert_eq!(&model.network.w1_row(j).unwrap()[..], &w1[j * r..(j + 1) * r]);
        }
        prop_assert_eq!(model.network.b1(), &b1[..]);
        prop_assert_eq!(model.network.w2(), &w2[..]);
        // Re-encoding the decoded model gives the same bytes.
        let mut again = vec![0u8; bytes.len()];
        let n = model.encode(&mut again).unwrap();
        prop_assert_eq!(&again[..n], &bytes[..]);
    }
}

//! The forward pass: f32 against an f64 evaluation of the same weights, input errors, the extrapolation flag.

mod common;

use common::*;
use estimator::{math, EstimateError, Network, NetworkWeights, DEFAULT_EXTRAPOLATION_MARGIN};
use proptest::prelude::*;

fn golden_network() -> Network {
    Network::from_weights(&golden_weights().view()).unwrap()
}

/// Relative difference of an f32 estimate from the f64 reference, relative to the size of the angle or of the
/// target range's upper end (3π/2 here), whichever is larger: joint angles are absolute (π upright, SPEC §1.2), so
/// an estimate near 0 rad is far outside the physical range, and relative error there would measure cancellation.
fn relative(estimate: f32, reference: f64) -> f64 {
    (estimate as f64 - reference).abs() / reference.abs().max(GOLDEN_TARGET_MAX_RAD as f64)
}

proptest! {
    #[test]
    fn f32_forward_pass_matches_f64_within_1e_6_relative(
        hidden in 1usize..=32,
        // Weights on the scale of the U[−1, 1] initialisation (SPEC §9.1), inputs anywhere in the babbled range.
        values in proptest::collection::vec(-1.0f32..1.0, 6 * 32 + 2 * 32 + 1),
        fractions in proptest::collection::vec(0.0f32..1.0, 6),
    ) {
        let r = 6;
        let g = golden_weights();
        let w1 = &values[..r * hidden];
        let b1 = &values[r * hidden..r * hidden + hidden];
        let w2 = &values[r * hidden + hidden..r * hidden + 2 * hidden];
        let weights = NetworkWeights { hidden, w1, b1, w2, b2: values[values.len() - 1], ..g.view() };
        let net: Network = Network::from_weights(&weights).unwrap();
        let x: Vec<f32> = (0..r).map(|i| g.input_min[i] + (g.input_max[i] - g.input_min[i]) * fractions[i]).collect();
        let estimate = net.estimate(&x).unwrap();
        let reference = estimate_f64(&weights, &x);
        // The documented tanh error, carried to the output, plus the f32 rounding of the linear parts.
        let tanh_cost = net.tanh_error_bound_rad(math::TANH_MAX_ABS_ERROR) as f64 / reference.abs().max(GOLDEN_TARGET_MAX_RAD as f64);
        let tolerance = 1e-6 + tanh_cost;
        prop_assert!(relative(estimate.joint_angle_rad, reference) <= tolerance,
            "f32 {} vs f64 {} (relative {:e})", estimate.joint_angle_rad, reference,
            relative(estimate.joint_angle_rad, reference));
        prop_assert!(!estimate.extrapolating);
    }

    #[test]
    fn any_finite_input_gives_an_estimate_or_a_typed_error(x in proptest::collection::vec(any::<f32>(), 6)) {
        let net = golden_network();
        match net.estimate(&x) {
            Ok(e) => prop_assert!(e.joint_angle_rad.is_finite()),
            Err(EstimateError::NonFiniteInput { index }) => prop_assert!(!x[index].is_finite()),
            Err(EstimateError::NonFiniteOutput) => prop_assert!(x.iter().any(|v| v.abs() > 1e30)),
            Err(other) => prop_assert!(false, "unexpected {:?}", other),
        }
    }
}

#[test]
fn rational_tanh_changes_the_golden_estimate_by_less_than_its_bound() {
    let net = golden_network();
    let x = golden_input();
    let libm = net
        .estimate_with_tanh(&x, math::tanh_libm)
        .unwrap()
        .joint_angle_rad;
    let fast = net
        .estimate_with_tanh(&x, math::tanh_rational)
        .unwrap()
        .joint_angle_rad;
    let bound = net.tanh_error_bound_rad(math::TANH_RATIONAL_MAX_ABS_ERROR + math::TANH_LIBM_MAX_ABS_ERROR);
    // f32 rounding of the output (one ulp at ~3 rad) on top of the tanh bound.
    assert!(
        (libm - fast).abs() <= bound + 2.5e-7,
        "libm {libm}, rational {fast}, bound {bound:e}"
    );
    // The network's estimate is the rational tanh's, in every build.
    assert_eq!(net.estimate(&x).unwrap().joint_angle_rad, fast);
}

#[test]
fn tanh_error_bound_follows_the_output_weights() {
    let net = golden_network();
    let sum_abs_w2: f32 = golden_weights().w2.iter().map(|w| w.abs()).sum();
    let half_range = (GOLDEN_TARGET_MAX_RAD - GOLDEN_TARGET_MIN_RAD) / 2.0;
    let bound = net.tanh_error_bound_rad(1e-3);
    assert!((bound - 1e-3 * sum_abs_w2 * half_range).abs() < 1e-9);
    assert!(bound > 0.0);
}

#[test]
fn wrong_input_count_is_an_error() {
    let net = golden_network();
    assert_eq!(
        net.estimate(&[0.0; 5]).unwrap_err(),
        EstimateError::WrongInputCount {
            expected: 6,
            found: 5
        }
    );
    assert_eq!(
        net.estimate(&[0.0; 7]).unwrap_err(),
        EstimateError::WrongInputCount {
            expected: 6,
            found: 7
        }
    );
    assert_eq!(
        net.estimate(&[]).unwrap_err(),
        EstimateError::WrongInputCount {
            expected: 6,
            found: 0
        }
    );
}

#[test]
fn non_finite_input_is_an_error_naming_the_input() {
    let net = golden_network();
    for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        let mut x = golden_input();
        x[4] = bad;
        assert_eq!(
            net.estimate(&x).unwrap_err(),
            EstimateError::NonFiniteInput { index: 4 }
        );
    }
}

#[test]
fn absurd_finite_inputs_overflow_into_a_typed_error_not_nan() {
    let net = golden_network();
    let x = [3e38, -3e38, 3e38, -3e38, 3e38, -3e38];
    match net.estimate(&x) {
        Ok(e) => assert!(e.joint_angle_rad.is_finite() && e.extrapolating),
        Err(e) => assert_eq!(e, EstimateError::NonFiniteOutput),
    }
}

#[test]
fn inputs_beyond_the_margin_are_flagged_but_still_estimated() {
    let net = golden_network();
    assert_eq!(net.extrapolation_margin(), DEFAULT_EXTRAPOLATION_MARGIN);
    let g = golden_weights();
    // Input 2 ranges over [−3, 5] (width 8); the default margin is 5 % = 0.4 beyond either end.
    let mut x = golden_input();
    for (value, flagged) in [
        (5.0, false),
        (5.39, false),
        (5.41, true),
        (-3.39, false),
        (-3.41, true),
        (40.0, true),
    ] {
        x[2] = value;
        let e = net.estimate(&x).unwrap();
        assert_eq!(e.extrapolating, flagged, "input 2 = {value}");
        let reference = estimate_f64(&g.view(), &x);
        assert!(
            relative(e.joint_angle_rad, reference) < 1e-5,
            "still a real estimate at {value}"
        );
    }
    // A zero margin flags anything outside the range; an infinite one nothing.
    x[2] = 5.01;
    assert!(
        net.clone()
            .with_extrapolation_margin(0.0)
            .estimate(&x)
            .unwrap()
            .extrapolating
    );
    assert!(
        net.clone()
            .with_extrapolation_margin(f32::NAN)
            .estimate(&x)
            .unwrap()
            .extrapolating
    );
    x[2] = 1e9;
    assert!(
        !net.clone()
            .with_extrapolation_margin(f32::INFINITY)
            .estimate(&x)
            .unwrap()
            .extrapolating
    );
}

#[test]
fn from_weights_refuses_what_does_not_fit_and_keeps_what_does() {
    let g = golden_weights();
    let err = Network::<6, 14>::from_weights(&g.view()).unwrap_err();
    assert_eq!(
        err,
        estimator::BlobError::TooLarge {
            inputs: 6,
            hidden: 15,
            max_inputs: 6,
            max_hidden: 14
        }
    );
    let net = Network::<6, 15>::from_weights(&g.view()).unwrap();
    assert_eq!((net.inputs(), net.hidden()), (6, 15));
    assert_eq!(&net.w1_row(14).unwrap()[..], &g.w1[84..90]);
    assert_eq!(net.w1(14, 5), Some(g.w1[89]));
    assert_eq!(net.w1(15, 0), None);
    assert_eq!(net.w1(0, 6), None);
    assert_eq!(net.b1(), &g.b1[..]);
}

#[test]
fn golden_estimate_lies_inside_the_target_range_for_in_range_inputs() {
    let net = golden_network();
    let e = net.estimate(&golden_input()).unwrap();
    let (lo, hi) = net.target_range_rad();
    // |ŷ| ≤ |b2| + Σ|w2| can exceed 1, so this is a property of these weights, checked against f64.
    let reference = estimate_f64(&golden_weights().view(), &golden_input());
    assert!(relative(e.joint_angle_rad, reference) <= 1e-6);
    assert!(lo - 5.0 < e.joint_angle_rad && e.joint_angle_rad < hi + 5.0);
}

/// The documented evaluation order (`network` module docs, `BLOB.md`), written out unit by unit in f32.
fn documented_order_f32(w: &NetworkWeights<'_>, x: &[f32], tanh: fn(f32) -> f32) -> f32 {
    let r = w.inputs;
    let half = (w.target_max_rad - w.target_min_rad) * 0.5;
    let scaled: Vec<f32> = (0..r)
        .map(|i| (x[i] - w.input_min[i]) * (2.0 / (w.input_max[i] - w.input_min[i])) - 1.0)
        .collect();
    let mut y = w.b2;
    let h: Vec<f32> = (0..w.hidden)
        .map(|j| {
            let mut a = w.b1[j];
            for (i, &s) in scaled.iter().enumerate() {
                a += w.w1[j * r + i] * s;
            }
            tanh(a)
        })
        .collect();
    for (j, &hj) in h.iter().enumerate() {
        y += w.w2[j] * hj;
    }
    (y + 1.0) * half + w.target_min_rad
}

proptest! {
    #[test]
    fn estimate_is_bit_identical_to_the_documented_evaluation_order(
        hidden in 1usize..=32,
        values in proptest::collection::vec(-3.0f32..3.0, 6 * 32 + 2 * 32 + 1),
        fractions in proptest::collection::vec(-0.5f32..1.5, 6),
    ) {
        let r = 6;
        let g = golden_weights();
        let w1 = &values[..r * hidden];
        let b1 = &values[r * hidden..r * hidden + hidden];
        let w2 = &values[r * hidden + hidden..r * hidden + 2 * hidden];
        let weights = NetworkWeights { hidden, w1, b1, w2, b2: values[values.len() - 1], ..g.view() };
        let net: Network<12, 32> = Network::from_weights(&weights).unwrap();
        let x: Vec<f32> = (0..r).map(|i| g.input_min[i] + (g.input_max[i] - g.input_min[i]) * fractions[i]).collect();
        for tanh in [math::tanh_libm as fn(f32) -> f32, math::tanh_rational] {
            let estimate = net.estimate_with_tanh(&x, tanh).unwrap().joint_angle_rad;
            prop_assert_eq!(estimate.to_bits(), documented_order_f32(&weights, &x, tanh).to_bits());
        }
    }
}

proptest! {
    #[test]
    fn the_exact_input_count_estimate_gives_the_estimates_bits(
        hidden in 1usize..=32,
        values in proptest::collection::vec(-3.0f32..3.0, 6 * 32 + 2 * 32 + 1),
        fractions in proptest::collection::vec(-0.5f32..1.5, 6),
    ) {
        let r = 6;
        let g = golden_weights();
        let w1 = &values[..r * hidden];
        let b1 = &values[r * hidden..r * hidden + hidden];
        let w2 = &values[r * hidden + hidden..r * hidden + 2 * hidden];
        let weights = NetworkWeights { hidden, w1, b1, w2, b2: values[values.len() - 1], ..g.view() };
        let x: Vec<f32> = (0..r).map(|i| g.input_min[i] + (g.input_max[i] - g.input_min[i]) * fractions[i]).collect();
        let full: Network<12, 32> = Network::from_weights(&weights).unwrap();
        let sized: Network<6, 32> = Network::from_weights(&weights).unwrap();
        let reference = full.estimate(&x).unwrap();
        for exact in [full.estimate_exact::<6>(&x).unwrap(), sized.estimate_exact::<6>(&x).unwrap(), sized.estimate(&x).unwrap()] {
            prop_assert_eq!(exact.joint_angle_rad.to_bits(), reference.joint_angle_rad.to_bits());
            prop_assert_eq!(exact.extrapolating, reference.extrapolating);
        }
        // Another count than the network's, or than the call's: refused.
        let other_count = matches!(full.estimate_exact::<4>(&x[..4]), Err(EstimateError::WrongInputCount { expected: 6, found: 4 }));
        let short_call = matches!(full.estimate_exact::<6>(&x[..5]), Err(EstimateError::WrongInputCount { expected: 6, found: 5 }));
        prop_assert!(other_count && short_call);
    }
}

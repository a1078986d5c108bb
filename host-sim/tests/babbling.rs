//! Motor babbling of SPEC §4: the signal, its smoothing, the acceptance rule, retries, sub-steps, reproducibility.

use core::f64::consts::PI;

use host_sim::babbling::{acceptance, babbling_inputs, filtfilt_moving_average, Acceptance};
use host_sim::{babble, BabblingConfig, PlantParams, Signal, SimError};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
    let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
    cov / (va * vb).sqrt()
}

#[test]
fn babbling_signal_is_in_0_10_starts_at_exactly_zero_and_is_zero_for_50_ms_of_levels() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let inputs = babbling_inputs(&mut rng, 15_000, 0.001, 0.5).unwrap();
    for ch in 0..2 {
        let u = &inputs.torque_nm[ch];
        assert_eq!(u.len(), 15_000);
        assert_eq!(u[0], 0.0);
        assert!(u.iter().all(|v| (0.0..=10.0).contains(v)));
        assert!(inputs.levels_nm[ch][..50].iter().all(|&v| v == 0.0));
        assert!(inputs.levels_nm[ch][50] > 0.0 || ch == 1);
        // It ramps up from 0: still small 10 ms in, because the kernel is a 99-sample triangle.
        assert!(u[10] < u[60] || u[60] == 0.0);
        // Piecewise constant over 50 ms levels: 299 levels for 15 s.
        let levels = &inputs.levels_nm[ch];
        let changes = levels.windows(2).filter(|w| w[0] != w[1]).count();
        assert!(changes <= 299 && changes > 250, "{changes} level changes");
        assert!(levels[50..].chunks(50).all(|c| c.iter().all(|&v| v == c[0])));
    }
}

#[test]
fn co_contraction_makes_the_two_motors_similar() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let inputs = babbling_inputs(&mut rng, 100_000, 0.001, 0.5).unwrap();
    let [l1, l2] = &inputs.levels_nm;
    // u2 ~ N(u1, 0.5) clipped: the difference has SD ≈ 0.5 (a bit less, from clipping) and mean ≈ 0.
    let diffs: Vec<f64> = l1[50..]
        .iter()
        .step_by(50)
        .zip(l2[50..].iter().step_by(50))
        .map(|(a, b)| b - a)
        .collect();
    let n = diffs.len() as f64;
    let mean = diffs.iter().sum::<f64>() / n;
    let sd = (diffs.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / n).sqrt();
    assert!(mean.abs() < 0.05, "mean {mean}");
    assert!((0.42..0.52).contains(&sd), "sd {sd}");
    // Levels U(0, 10): mean ≈ 5, SD ≈ 10/√12.
    let levels: Vec<f64> = l1[50..].iter().step_by(50).copied().collect();
    let m1 = levels.iter().sum::<f64>() / levels.len() as f64;
    assert!((m1 - 5.0).abs() < 0.25, "mean level {m1}");
    // So the channels are strongly correlated: ρ = √(σ²/(σ² + 0.25)) ≈ 0.985.
    let rho = correlation(&inputs.torque_nm[0], &inputs.torque_nm[1]);
    assert!(rho > 0.97 && rho < 0.999, "correlation {rho}");
    let other = babbling_inputs(&mut rng, 100_000, 0.001, 0.5).unwrap();
    assert!(
        correlation(&inputs.torque_nm[0], &other.torque_nm[1]).abs() < 0.1,
        "independent draws"
    );
}

#[test]
fn forward_backward_moving_average_is_a_99_sample_triangle() {
    let n = 1000;
    let mut x = vec![0.0; n];
    x[500] = 1.0;
    let y = filtfilt_moving_average(&x, 50).unwrap();
    for (k, v) in y.iter().enumerate() {
        let d = (k as f64 - 500.0).abs();
        let expected = if d < 50.0 { (50.0 - d) / 2500.0 } else { 0.0 };
        assert!((v - expected).abs() < 1e-15, "k = {k}: {v} vs {expected}");
    }
    // The babbling signal is its levels convolved with that triangle (away from the padded ends).
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let inputs = babbling_inputs(&mut rng, 5000, 0.001, 0.5).unwrap();
    let levels = &inputs.levels_nm[0];
    for k in [400, 1234, 2500, 4000] {
        let direct: f64 = (-49i64..=49)
            .map(|j| levels[(k as i64 + j) as usize] * (50 - j.abs()) as f64 / 2500.0)
            .sum();
        assert!((inputs.torque_nm[0][k] - direct).abs() < 1e-12, "k = {k}");
    }
    // A constant passes unchanged, a ramp too (odd padding keeps the ends linear).
    let ramp: Vec<f64> = (0..400).map(|k| 0.5 * k as f64).collect();
    let y = filtfilt_moving_average(&ramp, 50).unwrap();
    assert!(y.iter().zip(&ramp).all(|(a, b)| (a - b).abs() < 1e-9));
    assert!(matches!(
        filtfilt_moving_average(&ramp[..150], 50),
        Err(SimError::InvalidParameter { .. })
    ));
}

#[test]
fn acceptance_rule_needs_both_stops_within_5_degrees_and_no_tendon_2_cm_slack() {
    let p = PlantParams::default();
    let (lb, ub) = (PI / 2.0, 3.0 * PI / 2.0);
    let deg = PI / 180.0;
    assert_eq!(acceptance(0.0, lb, ub, &p), Acceptance::Accepted);
    assert_eq!(
        acceptance(-0.019, lb + 4.9 * deg, ub - 4.9 * deg, &p),
        Acceptance::Accepted
    );
    assert_eq!(acceptance(-0.021, lb, ub, &p), Acceptance::RejectedSlack);
    assert_eq!(acceptance(0.0, lb + 5.1 * deg, ub, &p), Acceptance::RejectedRange);
    assert_eq!(acceptance(0.0, lb, ub - 5.1 * deg, &p), Acceptance::RejectedRange);
    assert_eq!(acceptance(0.0, PI, PI, &p), Acceptance::RejectedRange);
}

#[test]
fn babbling_run_has_t_over_dt_plus_1_samples_reaches_both_stops_and_stays_inside() {
    let b = babble(&BabblingConfig {
        duration_s: 15.0,
        seed: 3,
        ..BabblingConfig::default()
    })
    .unwrap();
    let r = &b.recording;
    assert_eq!(r.len(), 15_001);
    assert_eq!(b.inputs_nm[0].len(), 15_000);
    assert_eq!(r.time_s()[15_000], 15.0);
    let x1 = r.joint_angle_rad();
    assert_eq!(x1[0], PI);
    assert!(x1.iter().all(|a| (PI / 2.0..=3.0 * PI / 2.0).contains(a)));
    let (min, max) = x1
        .iter()
        .fold((f64::MAX, f64::MIN), |(lo, hi), &a| (lo.min(a), hi.max(a)));
    assert!(min <= PI / 2.0 + 5.0 * PI / 180.0 && max >= 3.0 * PI / 2.0 - 5.0 * PI / 180.0);
    // Zero stretch at the start (u(0) = 0): x3 = r_j π/r_m.
    assert!((r.signal(Signal::Motor1Angle)[0] - 0.05 * PI / 0.02).abs() < 1e-12);
    assert_eq!(r.signal(Signal::Tendon1Tension)[0], 0.0);
    assert_eq!(b.retries, b.slack_rejections + b.range_rejections);
    // Derivatives are np.gradient of the stored samples.
    let v = r.signal(Signal::Motor1Velocity);
    let a = r.signal(Signal::Motor1Acceleration);
    assert_eq!(a[0], (v[1] - v[0]) / 0.001);
    assert_eq!(a[700], (v[701] - v[699]) / 0.002);
    let f = r.signal(Signal::Tendon2Tension);
    let df = r.signal(Signal::Tendon2TensionRate);
    let d2f = r.signal(Signal::Tendon2TensionAcceleration);
    assert_eq!(df[15_000], (f[15_000] - f[14_999]) / 0.001);
    assert_eq!(d2f[9], (df[10] - df[8]) / 0.002);
    // The link spends a good part of the run pinned on a stop (SPEC §4.5: ≈ 1/3).
    assert!((0.1..0.6).contains(&b.fraction_at_hard_stops()));
}

#[test]
fn same_seed_gives_bit_identical_babbling_and_another_seed_differs() {
    let config = BabblingConfig {
        duration_s: 5.0,
        seed: 42,
        ..BabblingConfig::default()
    };
    let a = babble(&config).unwrap();
    let b = babble(&config).unwrap();
    assert_eq!(a.retries, b.retries);
    for s in Signal::ALL {
        let (x, y) = (a.recording.signal(s), b.recording.signal(s));
        assert!(x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits()), "{s:?}");
    }
    let c = babble(&BabblingConfig { seed: 43, ..config }).unwrap();
    assert_ne!(a.recording.joint_angle_rad(), c.recording.joint_angle_rad());
}

#[test]
fn short_babbling_is_retried_and_the_retries_are_recorded() {
    // 1 s runs rarely reach both stops (SPEC §4.5: ≈ 3–60 tries); some seed among the first few needs retries.
    let runs: Vec<_> = (0..6)
        .map(|seed| {
            babble(&BabblingConfig {
                duration_s: 1.0,
                seed,
                ..BabblingConfig::default()
            })
            .unwrap()
        })
        .collect();
    assert!(runs.iter().any(|b| b.retries > 0));
    for b in &runs {
        assert_eq!(b.recording.len(), 1001);
        assert_eq!(b.retries, b.slack_rejections + b.range_rejections);
    }
}

#[test]
fn exhausted_retries_are_an_error_that_says_how_many_and_why() {
    // In 0.3 s the link cannot visit both stops.
    let config = BabblingConfig {
        duration_s: 0.3,
        seed: 1,
        max_retries: 4,
        ..BabblingConfig::default()
    };
    match babble(&config) {
        Err(
            e @ SimError::BabblingRetriesExhausted {
                attempts,
                slack_rejections,
                range_rejections,
            },
        ) => {
            assert_eq!(attempts, 5);
            assert_eq!(slack_rejections + range_rejections, 5);
            assert!(e.to_string().contains("5 attempts"));
        }
        other => panic!("expected BabblingRetriesExhausted, got {other:?}"),
    }
}

#[test]
fn sub_stepped_babbling_keeps_every_50th_sample() {
    let config = BabblingConfig::upsampled(PlantParams::default(), 5.0, 2);
    assert_eq!(config.sub_steps_per_sample, 50);
    let b = babble(&config).unwrap();
    assert_eq!(b.recording.len(), 5001);
    assert_eq!(b.inputs_nm[0].len(), 5000);
    assert_eq!(b.recording.time_s()[1], 0.001);
    assert!(b
        .recording
        .joint_angle_rad()
        .iter()
        .all(|a| (PI / 2.0..=3.0 * PI / 2.0).contains(a)));
    assert_eq!(b.inputs_nm[0][0], 0.0);
}

#[test]
fn each_invalid_babbling_setting_is_rejected_by_name() {
    let base = BabblingConfig::default();
    let cases = [
        (
            "duration_s",
            BabblingConfig {
                duration_s: 0.0,
                ..base
            },
        ),
        (
            "duration_s",
            BabblingConfig {
                duration_s: f64::NAN,
                ..base
            },
        ),
        (
            "duration_s",
            BabblingConfig {
                duration_s: 0.1,
                ..base
            },
        ),
        (
            "sub_steps_per_sample",
            BabblingConfig {
                sub_steps_per_sample: 0,
                ..base
            },
        ),
        (
            "cocontraction_sd_nm",
            BabblingConfig {
                cocontraction_sd_nm: -0.5,
                ..base
            },
        ),
        (
            "dt_s",
            BabblingConfig {
                plant: PlantParams {
                    dt_s: -0.001,
                    ..PlantParams::default()
                },
                ..base
            },
        ),
        (
            "joint_inertia_kg_m2",
            BabblingConfig {
                plant: PlantParams {
                    joint_inertia_kg_m2: 0.0,
                    ..PlantParams::default()
                },
                ..base
            },
        ),
    ];
    for (name, config) in cases {
        match babble(&config) {
            Err(SimError::InvalidParameter { name: got, .. }) => assert_eq!(got, name),
            other => panic!(
                "{name}: expected InvalidParameter, got {:?}",
                other.map(|b| b.retries)
            ),
        }
    }
}

#[test]
fn stiff_tendons_need_sub_steps_and_the_error_says_so() {
    use host_sim::{MotorDampingPreset, TendonPreset};
    let plant = PlantParams::with_presets(TendonPreset::VeryHigh, MotorDampingPreset::Nominal);
    let coarse = BabblingConfig {
        duration_s: 5.0,
        plant,
        max_retries: 2,
        ..BabblingConfig::default()
    };
    let err = babble(&coarse).unwrap_err();
    assert!(
        matches!(
            err,
            SimError::BabblingRetriesExhausted {
                range_rejections: 0,
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("sub_steps_per_sample = 50"));
    let fine = BabblingConfig {
        sub_steps_per_sample: 50,
        ..coarse
    };
    let b = babble(&fine).unwrap();
    assert_eq!(b.recording.len(), 5001);
    assert!(b
        .recording
        .signal(Signal::Tendon1Tension)
        .iter()
        .all(|t| t.is_finite() && *t < 5000.0));
}

#[test]
fn box_muller_normal_has_zero_mean_and_unit_variance() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let z: Vec<f64> = (0..200_000)
        .map(|_| host_sim::babbling::standard_normal(&mut rng))
        .collect();
    let n = z.len() as f64;
    let mean = z.iter().sum::<f64>() / n;
    let var = z.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    let within_1 = z.iter().filter(|v| v.abs() < 1.0).count() as f64 / n;
    assert!(mean.abs() < 0.01, "mean {mean}");
    assert!((var - 1.0).abs() < 0.01, "variance {var}");
    assert!((within_1 - 0.6827).abs() < 0.005, "P(|z| < 1) = {within_1}");
    assert!(z.iter().all(|v| v.is_finite()));
}

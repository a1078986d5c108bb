//! Feedback-linearised test movements (SPEC §2, §3, §9.5–§9.7): tracking, references, windows, errors.

use core::f64::consts::PI;

use host_sim::controller::{FblController, ReferenceSample};
use host_sim::trajectory::smoothstep_c4;
use host_sim::{
    simulate_movement, FblGains, Integrator, Movement, MovementConfig, Plant, PlantParams, Signal, SimError,
};

const DEG: f64 = PI / 180.0;

#[test]
fn movement_names_round_trip() {
    for m in Movement::ALL {
        assert_eq!(Movement::from_cli_name(m.cli_name()), Some(m));
        assert_eq!(Movement::from_cli_name(m.name()), Some(m));
        assert_eq!(m.cli_name().replace('-', "_"), m.name());
    }
    assert_eq!(Movement::AngleSinStiffStep.cli_name(), "angle-sin-stiff-step");
    assert_eq!(Movement::from_cli_name("angle-sin"), None);
}

#[test]
fn sample_counts_and_scoring_windows_follow_spec_9_5() {
    let expected = [
        (10_300, 7_300),
        (309_301, 9_300),
        (315_301, 15_300),
        (205_301, 5_300),
    ];
    for (m, (n, trim)) in Movement::ALL.into_iter().zip(expected) {
        let c = MovementConfig::main(m, 0);
        assert_eq!((c.sample_count(), c.trim_samples()), (n, trim), "{m:?}");
    }
    let sweep = [
        (0.5, 20_300, 14_300, 618_301, 18_300),
        (2.0, 5_300, 3_800, 154_801, 4_800),
        (4.0, 2_800, 2_050, 77_551, 2_550),
    ];
    for (f, n_ss, trim_ss, n_sst, trim_sst) in sweep {
        let ss = MovementConfig::frequency_variant(Movement::AngleSinStiffSin, f, 0).unwrap();
        assert_eq!(
            (ss.sample_count(), ss.trim_samples()),
            (n_ss, trim_ss),
            "{f} Hz sin/sin"
        );
        let sst = MovementConfig::frequency_variant(Movement::AngleSinStiffStep, f, 0).unwrap();
        assert_eq!(
            (sst.sample_count(), sst.trim_samples()),
            (n_sst, trim_sst),
            "{f} Hz sin/step"
        );
    }
}

#[test]
fn analytic_reference_derivatives_match_finite_differences() {
    let h = 1e-5;
    for m in Movement::ALL {
        let r = MovementConfig::main(m, 5).reference().unwrap();
        for t in [0.61, 1.0437, 2.2, 3.1234, 4.0537, 7.77] {
            let (a, b, c) = (r.at_time(t - h), r.at_time(t), r.at_time(t + h));
            for d in 0..4 {
                let fd = (c.angle_rad[d] - a.angle_rad[d]) / (2.0 * h);
                let scale = b.angle_rad[d + 1].abs().max(1.0);
                assert!(
                    (fd - b.angle_rad[d + 1]).abs() < 1e-4 * scale,
                    "{m:?} t={t} angle d{}",
                    d + 1
                );
            }
            for d in 0..2 {
                let fd = (c.stiffness_nm_per_rad[d] - a.stiffness_nm_per_rad[d]) / (2.0 * h);
                let scale = b.stiffness_nm_per_rad[d + 1].abs().max(1.0);
                assert!(
                    (fd - b.stiffness_nm_per_rad[d + 1]).abs() < 1e-4 * scale,
                    "{m:?} t={t} stiffness d{}",
                    d + 1
                );
            }
        }
    }
    // Eq. (13): p(0) = 0, p(1) = 1, derivatives 1–4 vanish at both ends.
    let (p0, p1) = (smoothstep_c4(0.0), smoothstep_c4(1.0));
    assert_eq!(p0, [0.0; 5]);
    assert!(
        (p1[0] - 1.0).abs() < 1e-12 && p1[1..].iter().all(|v| v.abs() < 1e-9),
        "{p1:?}"
    );
}

#[test]
fn references_have_the_spec_shapes() {
    let ss = MovementConfig::main(Movement::AngleSinStiffSin, 0)
        .reference()
        .unwrap();
    // Held at [π, 20] before the blend; ±45° sinusoid at 1 Hz after; stiffness at 2 Hz in [20, 50].
    assert_eq!(ss.at(0).angle_rad[0], PI);
    assert_eq!(ss.at(0).stiffness_nm_per_rad[0], 20.0);
    assert!(
        (ss.at(550).angle_rad[0] - (PI + PI / 4.0)).abs() < 1e-12,
        "peak at D + 1/4 period"
    );
    assert!(
        (ss.at(550).stiffness_nm_per_rad[0] - 50.0).abs() < 1e-12,
        "stiffness peaks at the extremes"
    );
    assert!((ss.at(800).stiffness_nm_per_rad[0] - 20.0).abs() < 1e-12);
    // Blend continuity at D + T_f/2 (sample 350).
    assert!((ss.at(350).angle_rad[0] - ss.at(349).angle_rad[0]).abs() < 2.0 * PI / 4.0 * 2.0 * PI * 0.001);
    // Steps: the angle targets cover the full range, each held for 3 s, transitions 0.5 s.
    let st = MovementConfig::main(Movement::AngleStepStiffSin, 1)
        .reference()
        .unwrap();
    let targets: Vec<f64> = (0..105)
        .map(|j| st.at(50 + j * 3000 + 1000).angle_rad[0])
        .collect();
    assert!(targets.iter().all(|a| (PI / 2.0..3.0 * PI / 2.0).contains(a)));
    assert!(targets.iter().any(|&a| a < PI - 1.2) && targets.iter().any(|&a| a > PI + 1.2));
    assert_eq!(
        st.at(50 + 3000 + 500).angle_rad[0],
        st.at(50 + 2 * 3000 - 1).angle_rad[0]
    );
    assert_eq!(st.at(49).angle_rad[0], PI);
}

/// Faithful default (explicit Euler, τ held over 1 ms): SPEC §2.7 reports ≈ 0.6° and 0.12 N·m/rad for
/// angle-sin/stiff-sin. The step movements track the larger full-range steps less well (max over 100–200 random
/// steps; see README).
#[test]
fn euler_tracking_matches_spec_2_7_and_stays_close_on_every_movement() {
    for m in Movement::ALL {
        let run = simulate_movement(&MovementConfig::main(m, 0)).unwrap();
        let (angle_deg, stiffness) = (run.max_angle_error_rad / DEG, run.max_stiffness_error_nm_per_rad);
        let angle_bound = if m.angle_is_sinusoid() { 1.0 } else { 1.5 };
        assert!(angle_deg < angle_bound, "{m:?}: {angle_deg}°");
        assert!(stiffness < 0.5, "{m:?}: {stiffness} N·m/rad");
        assert!(
            angle_deg > 0.01,
            "{m:?}: the 1 ms zero-order hold leaves a visible error"
        );
        if m == Movement::AngleSinStiffSin {
            assert!(
                (0.5..0.7).contains(&angle_deg) && (0.08..0.16).contains(&stiffness),
                "{angle_deg} {stiffness}"
            );
            assert!(run.tension_range_n.0 > 90.0 && run.tension_range_n.1 < 420.0);
        }
    }
}

/// With the control law evaluated at every RK4 stage the continuous-time design tracks almost exactly: this checks
/// the Lie derivatives and the decoupling matrix (any error in them would show up here).
#[test]
fn feedback_linearised_tracking_on_every_movement_is_within_1_degree_and_half_a_newton_metre() {
    for m in Movement::ALL {
        let config = MovementConfig {
            integrator: Integrator::Rk4,
            ..MovementConfig::main(m, 0)
        };
        let run = simulate_movement(&config).unwrap();
        assert!(
            run.max_angle_error_rad < 1.0 * DEG,
            "{m:?}: {}°",
            run.max_angle_error_rad / DEG
        );
        assert!(run.max_stiffness_error_nm_per_rad < 0.5, "{m:?}");
        assert!(
            run.max_angle_error_rad < 1e-3 * DEG,
            "{m:?}: {}°",
            run.max_angle_error_rad / DEG
        );
        assert!(run.max_stiffness_error_nm_per_rad < 1e-3, "{m:?}");
    }
}

#[test]
fn controller_output_gives_the_commanded_snap_and_stiffness_acceleration() {
    // At a generic taut state, τ from the control law makes x1'''' = v0 and S'' = vs (checked by differentiating
    // the closed-loop vector field numerically along the flow).
    let plant = Plant::new(PlantParams::default()).unwrap();
    let ctrl = FblController::new(plant, FblGains::default());
    let x = [PI + 0.2, 0.3, 9.7, 1.5, -6.0, -0.7];
    let t = plant.tendons(&x);
    let lie = ctrl.lie_terms(&x, &t);
    let d = plant.derivative(&x, [0.0; 2]);
    assert!((lie.f2 - d[1]).abs() < 1e-9);
    // L3 is the time derivative of f2 along the (input-free) flow.
    let h = 1e-6;
    let xp: [f64; 6] = core::array::from_fn(|i| x[i] + h * d[i]);
    let xm: [f64; 6] = core::array::from_fn(|i| x[i] - h * d[i]);
    let f2 = |y: &[f64; 6]| plant.derivative(y, [0.0; 2])[1];
    assert!(((f2(&xp) - f2(&xm)) / (2.0 * h) - lie.l3).abs() < 1e-5 * lie.l3.abs().max(1.0));
    let stiff = |y: &[f64; 6]| plant.joint_stiffness_nm_per_rad(&plant.tendons(y));
    assert!(((stiff(&xp) - stiff(&xm)) / (2.0 * h) - lie.lhs).abs() < 1e-5 * lie.lhs.abs().max(1.0));
    let r = ReferenceSample {
        angle_rad: [PI, 0.0, 0.0, 0.0, 0.0],
        stiffness_nm_per_rad: [30.0, 0.0, 0.0],
    };
    assert!(ctrl.torques(&x, &t, &r).unwrap().iter().all(|v| v.is_finite()));
}

#[test]
fn a_slack_tendon_is_an_error_naming_movement_and_time() {
    // Joint stiffness barely above the zero-stretch 10 N·m/rad cannot hold a ±45° 1 Hz swing with both tendons taut.
    let config = MovementConfig {
        stiffness_range_nm_per_rad: (10.5, 11.0),
        ..MovementConfig::main(Movement::AngleSinStiffSin, 0)
    };
    match simulate_movement(&config) {
        Err(
            e @ SimError::SlackTendon {
                movement,
                tendon,
                step,
                time_s,
            },
        ) => {
            assert_eq!(movement, "angle-sin-stiff-sin");
            assert!(tendon == 1 || tendon == 2);
            assert!(time_s > 0.2 && (time_s - step as f64 * 0.001).abs() < 1e-12);
            assert!(e.to_string().contains("angle-sin-stiff-sin") && e.to_string().contains("slack"));
        }
        other => panic!(
            "expected SlackTendon, got {:?}",
            other.map(|r| r.max_angle_error_rad)
        ),
    }
    let plant = Plant::new(PlantParams::default()).unwrap();
    let ctrl = FblController::new(plant, FblGains::default());
    let x = [PI, 0.0, 5.0, 0.0, -6.0, 0.0]; // tendon 1 slack
    let r = ReferenceSample {
        angle_rad: [PI, 0.0, 0.0, 0.0, 0.0],
        stiffness_nm_per_rad: [20.0, 0.0, 0.0],
    };
    assert_eq!(ctrl.torques(&x, &plant.tendons(&x), &r).unwrap_err().tendon, 1);
}

#[test]
fn scored_window_is_trimmed_then_filtered_to_the_bounds_with_derivatives_after_trimming() {
    let run = simulate_movement(&MovementConfig::main(Movement::AngleSinStiffSin, 0)).unwrap();
    let r = &run.recording;
    assert_eq!(r.len() + run.excluded_out_of_bounds, 3000);
    assert_eq!(run.excluded_out_of_bounds, 0);
    assert_eq!(r.time_s()[0], 7.3);
    // One-sided difference at the new first sample.
    let v = r.signal(Signal::Motor2Velocity);
    assert_eq!(r.signal(Signal::Motor2Acceleration)[0], (v[1] - v[0]) / 0.001);
    assert_eq!(r.desired_joint_angle_rad().unwrap().len(), r.len());
    assert!(r
        .joint_angle_rad()
        .iter()
        .all(|a| (PI / 2.0..=3.0 * PI / 2.0).contains(a)));
}

#[test]
fn same_seed_gives_bit_identical_movements_and_the_reference_does_not_depend_on_the_plant() {
    let c = MovementConfig::main(Movement::AngleStepStiffStep, 9);
    let (a, b) = (c.reference().unwrap(), c.reference().unwrap());
    assert_eq!(a, b);
    let other = MovementConfig::main(Movement::AngleStepStiffStep, 10)
        .reference()
        .unwrap();
    assert_ne!(a.at(2000).angle_rad[0], other.at(2000).angle_rad[0]);
    let swept = MovementConfig {
        plant: PlantParams {
            motor_damping_nms_per_rad: 0.00924,
            ..PlantParams::default()
        },
        ..c
    };
    assert_eq!(swept.reference().unwrap().at(123_456), a.at(123_456));
    let c = MovementConfig::main(Movement::AngleSinStiffSin, 9);
    let (x, y) = (simulate_movement(&c).unwrap(), simulate_movement(&c).unwrap());
    for s in Signal::ALL {
        assert!(x
            .recording
            .signal(s)
            .iter()
            .zip(y.recording.signal(s))
            .all(|(p, q)| p.to_bits() == q.to_bits()));
    }
}

#[test]
fn variants_use_the_spec_settings() {
    let vh = MovementConfig::very_high_stiffness(Movement::AngleSinStiffSin, 0);
    assert_eq!(vh.stiffness_range_nm_per_rad, (150.0, 650.0));
    assert_eq!(vh.plant.preset_name(), "very-high/1x");
    let run = simulate_movement(&vh).unwrap();
    assert!(run.max_angle_error_rad < 1.0 * DEG && run.max_stiffness_error_nm_per_rad < 5.0);
    assert!(MovementConfig::frequency_variant(Movement::AngleStepStiffSin, 2.0, 0).is_err());
    let fast = MovementConfig::frequency_variant(Movement::AngleSinStiffSin, 4.0, 0).unwrap();
    assert_eq!(fast.frequency_hz, 4.0);
}

#[test]
fn each_invalid_movement_setting_is_rejected_by_name() {
    let base = MovementConfig::main(Movement::AngleSinStiffStep, 0);
    let cases = [
        (
            "frequency_hz",
            MovementConfig {
                frequency_hz: 0.0,
                ..base
            },
        ),
        (
            "frequency_hz",
            MovementConfig {
                frequency_hz: f64::NAN,
                ..base
            },
        ),
        (
            "frequency_hz",
            MovementConfig {
                frequency_hz: 8.0,
                ..base
            },
        ),
        (
            "stiffness_range_nm_per_rad",
            MovementConfig {
                stiffness_range_nm_per_rad: (50.0, 20.0),
                ..base
            },
        ),
        (
            "stiffness_range_nm_per_rad",
            MovementConfig {
                stiffness_range_nm_per_rad: (5.0, 20.0),
                ..base
            },
        ),
        (
            "dt_s",
            MovementConfig {
                plant: PlantParams {
                    dt_s: 0.0,
                    ..PlantParams::default()
                },
                ..base
            },
        ),
    ];
    for (name, config) in cases {
        match simulate_movement(&config) {
            Err(SimError::InvalidParameter { name: got, .. }) => assert_eq!(got, name),
            other => panic!(
                "{name}: expected InvalidParameter, got {:?}",
                other.map(|r| r.max_angle_error_rad)
            ),
        }
    }
}

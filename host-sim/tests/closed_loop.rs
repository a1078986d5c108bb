//! The closed loop with the controller fed the joint angle from a source other than the true state.

use host_sim::{
    simulate_closed_loop, simulate_movement, ClosedLoopConfig, Feedback, JointAngleEstimator,
    JointStateFilter, LoopEnd, Movement, MovementConfig, Plant, PlantParams, Signal,
};

fn config(seconds: f64) -> ClosedLoopConfig {
    ClosedLoopConfig {
        seconds: Some(seconds),
        ..ClosedLoopConfig::new(MovementConfig::main(Movement::AngleSinStiffSin, 3))
    }
}

/// The joint angle from a motor angle and its tendon's tension, inverting the tension law on the more taut tendon
/// (x1 = (r_m·x3 − s1)/r_j or (s2 − r_m·x5)/r_j, SPEC §1.3): exact while that tendon is taut.
struct StaticInversion {
    plant: Plant,
    bias_rad: f64,
}

impl JointAngleEstimator for StaticInversion {
    fn estimate_rad(&mut self, s: &[f64; 12]) -> Option<f64> {
        let at = |signal: Signal| s[signal.index()];
        let p = self.plant.params();
        let (f1, f2) = (at(Signal::Tendon1Tension), at(Signal::Tendon2Tension));
        let x1 = if f1 >= f2 {
            (p.motor_moment_arm_m * at(Signal::Motor1Angle) - self.plant.stretch_for_tension_m(f1))
                / p.joint_moment_arm_m
        } else {
            (self.plant.stretch_for_tension_m(f2) - p.motor_moment_arm_m * at(Signal::Motor2Angle))
                / p.joint_moment_arm_m
        };
        Some(x1 + self.bias_rad)
    }
}

struct Refusing;

impl JointAngleEstimator for Refusing {
    fn estimate_rad(&mut self, _: &[f64; 12]) -> Option<f64> {
        None
    }
}

fn inversion(bias_rad: f64) -> StaticInversion {
    StaticInversion {
        plant: Plant::new(PlantParams::default()).unwrap(),
        bias_rad,
    }
}

#[test]
fn true_state_feedback_is_the_test_movement() {
    let whole = ClosedLoopConfig::new(MovementConfig::main(Movement::AngleSinStiffSin, 3));
    let run = simulate_closed_loop(&whole, Feedback::TrueState).unwrap();
    assert!(run.ended_early.is_none());
    let reference = simulate_movement(&whole.movement).unwrap();
    assert_eq!(run.time_s.len(), reference.simulated_samples);
    let scored = &run.joint_angle_rad[run.trimmed_samples..];
    assert_eq!(scored.len(), reference.recording.len());
    let largest_difference = scored
        .iter()
        .zip(reference.recording.joint_angle_rad())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    // The same Euler loop; the state derivative is summed in another order than the controller's, so the last bits.
    assert!(largest_difference < 1e-6, "{largest_difference} rad");
    let (_, max_deg) = run.tracking_error_deg().unwrap();
    assert!(
        (max_deg - reference.max_angle_error_rad.to_degrees()).abs() < 1e-4,
        "{max_deg}"
    );
}

#[test]
fn an_exact_estimator_tracks_like_the_true_state_and_a_biased_one_does_not() {
    let (true_rms, _) = simulate_closed_loop(&config(4.0), Feedback::TrueState)
        .unwrap()
        .tracking_error_deg()
        .unwrap();
    let mut exact = inversion(0.0);
    let run = simulate_closed_loop(
        &config(4.0),
        Feedback::Estimated {
            estimator: &mut exact,
            delay_samples: 1,
            filter: JointStateFilter::Predictor,
        },
    )
    .unwrap();
    assert!(run.ended_early.is_none(), "{:?}", run.ended_early);
    let (rms, _) = run.tracking_error_deg().unwrap();
    assert!(
        rms <= 1.1 * true_rms + 1e-3,
        "exact estimate, one sample late: {rms}° vs {true_rms}°"
    );
    // The first estimate reaches the controller one step late: step 0 runs on the start state.
    assert_eq!(run.fed_back_angle_rad[0], run.joint_angle_rad[0]);
    assert!(run.estimated_angle_rad.iter().all(|v| v.is_finite()));

    let mut biased = inversion(0.05);
    let run = simulate_closed_loop(
        &config(4.0),
        Feedback::Estimated {
            estimator: &mut biased,
            delay_samples: 1,
            filter: JointStateFilter::Predictor,
        },
    )
    .unwrap();
    // A 2.9° bias either shows in the tracking or loses the movement altogether.
    match (run.tracking_error_deg(), run.ended_early) {
        (Some((rms, _)), None) => assert!(rms > 2.0, "{rms}°"),
        (_, Some(end)) => assert!(end.time_s < 4.0),
        (None, None) => panic!("a run that neither ended early nor reached its window"),
    }
}

#[test]
fn early_ends_say_when_and_why_and_keep_no_nan() {
    let mut refusing = Refusing;
    let run = simulate_closed_loop(
        &config(1.0),
        Feedback::Estimated {
            estimator: &mut refusing,
            delay_samples: 1,
            filter: JointStateFilter::Predictor,
        },
    )
    .unwrap();
    let end = run.ended_early.unwrap();
    assert_eq!((end.step, end.reason), (0, LoopEnd::EstimatorRefused));
    assert!(run.time_s.is_empty());
    assert!(run.tracking_error_deg().is_none());

    let limited = ClosedLoopConfig {
        torque_limit_nm: 0.01,
        ..config(1.0)
    };
    let run = simulate_closed_loop(&limited, Feedback::TrueState).unwrap();
    let end = run.ended_early.unwrap();
    assert!(matches!(end.reason, LoopEnd::TorqueLimit { .. }), "{end:?}");
    assert!(end.reason.to_string().contains("beyond the torque limit"));
    assert!(run.joint_angle_rad.iter().all(|v| v.is_finite()));

    let zero_limit = ClosedLoopConfig {
        seconds: Some(-1.0),
        ..config(1.0)
    };
    assert!(simulate_closed_loop(&zero_limit, Feedback::TrueState).is_err());
}

#[test]
fn the_observer_fed_exact_estimates_tracks_like_the_true_state() {
    let seconds = 6.0;
    let (true_rms, _) = simulate_closed_loop(&config(seconds), Feedback::TrueState)
        .unwrap()
        .tracking_error_deg()
        .unwrap();
    let mut exact = inversion(0.0);
    let run = simulate_closed_loop(
        &config(seconds),
        Feedback::Estimated {
            estimator: &mut exact,
            delay_samples: 1,
            filter: JointStateFilter::Observer {
                bandwidth_hz: JointStateFilter::DEFAULT_OBSERVER_BANDWIDTH_HZ,
            },
        },
    )
    .unwrap();
    assert!(run.ended_early.is_none(), "{:?}", run.ended_early);
    let (rms, _) = run.tracking_error_deg().unwrap();
    assert!(rms <= 1.1 * true_rms, "observer {rms}° vs true state {true_rms}°");
    // The observer's angle stays within a few µrad of the joint's.
    let worst = run
        .fed_back_angle_rad
        .iter()
        .zip(&run.joint_angle_rad)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-5, "{worst} rad");
    // Too low a bandwidth leaves the joint to dead reckoning on the measured tensions, which an inverted
    // pendulum does not survive: the run is lost.
    let mut exact = inversion(0.0);
    let slow = simulate_closed_loop(
        &config(seconds),
        Feedback::Estimated {
            estimator: &mut exact,
            delay_samples: 1,
            filter: JointStateFilter::Observer { bandwidth_hz: 0.05 },
        },
    )
    .unwrap();
    let slow_rms = slow.tracking_error_deg().map_or(f64::INFINITY, |(rms, _)| rms);
    assert!(
        slow.ended_early.is_some() || slow_rms > 10.0 * true_rms,
        "{slow_rms}°"
    );
}

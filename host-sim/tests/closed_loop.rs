//! The closed loop with the controller fed the joint angle from a source other than the true state.

use host_sim::{
    reads_tensions, simulate_closed_loop, simulate_movement, ClosedLoopConfig, ControllerTensions, Feedback,
    JointAngleEstimator, JointStateFilter, LoopEnd, LoopFeedback, Movement, MovementConfig, Plant,
    PlantParams, SensorySet, Signal,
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
            tensions: ControllerTensions::Model,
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
            tensions: ControllerTensions::Model,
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
            tensions: ControllerTensions::Model,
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
            tensions: ControllerTensions::Model,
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
            tensions: ControllerTensions::Model,
        },
    )
    .unwrap();
    let slow_rms = slow.tracking_error_deg().map_or(f64::INFINITY, |(rms, _)| rms);
    assert!(
        slow.ended_early.is_some() || slow_rms > 10.0 * true_rms,
        "{slow_rms}°"
    );
}

#[test]
fn measured_tensions_keep_an_angle_error_from_being_amplified() {
    let seconds = 4.0;
    let (true_rms, _) = simulate_closed_loop(&config(seconds), Feedback::TrueState)
        .unwrap()
        .tracking_error_deg()
        .unwrap();
    let bias_rad = 2e-5;
    let run_with = |tensions| {
        let mut biased = inversion(bias_rad);
        simulate_closed_loop(
            &config(seconds),
            Feedback::Estimated {
                estimator: &mut biased,
                delay_samples: 1,
                filter: JointStateFilter::Observer {
                    bandwidth_hz: JointStateFilter::DEFAULT_OBSERVER_BANDWIDTH_HZ,
                },
                tensions,
            },
        )
        .unwrap()
    };
    let measured = run_with(ControllerTensions::Measured);
    assert!(measured.ended_early.is_none(), "{:?}", measured.ended_early);
    let (measured_rms, _) = measured.tracking_error_deg().unwrap();
    let model = run_with(ControllerTensions::Model);
    let model_rms = model.tracking_error_deg().map_or(f64::INFINITY, |(rms, _)| rms);
    // A 20 µrad bias (the size of a good network's error, 1.1e-3°). Through the load cells it reaches the joint
    // a few times over (k0's term, and gravity's in f2 and L4); through the tension law at the biased angle the
    // controller's model is wrong by S/I_j ≈ 1 700 s⁻² per radian and the loop multiplies it.
    assert!(
        measured_rms <= 1.02 * true_rms,
        "measured tensions: {measured_rms}° vs true state {true_rms}°"
    );
    assert!(
        model_rms > 10.0 * true_rms,
        "model tensions: {model_rms}° vs true state {true_rms}°"
    );
}

#[test]
fn the_load_cell_form_of_the_lie_terms_is_the_specs_at_the_true_state() {
    let plant = Plant::new(PlantParams::default()).unwrap();
    let controller = host_sim::FblController::new(plant, host_sim::FblGains::default());
    let p = plant.params();
    let c = p.tendon_stiffness_coeff_n * p.tendon_shape_coeff_per_m;
    let (rj, rm) = (p.joint_moment_arm_m, p.motor_moment_arm_m);
    // Taut states around upright, moving.
    for (k, x) in [
        [3.2, 0.7, 9.6, 3.0, -6.1, -2.0],
        [2.9, -1.3, 9.5, -4.0, -6.2, 1.5],
        [3.6, 2.1, 9.7, 0.5, -5.9, 6.0],
    ]
    .iter()
    .enumerate()
    {
        let tendons = plant.tendons(x);
        assert!(tendons.exp_factor.iter().all(|&e| e > 1.0), "state {k} is taut");
        let spec = controller.lie_terms(x, &tendons);
        let [e1, e2] = tendons.exp_factor;
        let rates = [c * e1 * (rm * x[3] - rj * x[1]), c * e2 * (rm * x[5] + rj * x[1])];
        let cells = controller.lie_terms_from_load_cells(x, tendons.tension_n, rates);
        let close = |a: f64, b: f64, what: &str| {
            assert!(
                (a - b).abs() <= 1e-9 * b.abs().max(1.0),
                "state {k}, {what}: {a} vs {b}"
            );
        };
        close(cells.f2, spec.f2, "f2");
        close(cells.l3, spec.l3, "L3");
        close(cells.l4, spec.l4, "L4");
        close(cells.stiffness, spec.stiffness, "S");
        close(cells.lhs, spec.lhs, "Lhs");
        close(cells.l2hs, spec.l2hs, "L2hs");
        for i in 0..2 {
            for j in 0..2 {
                close(cells.q[i][j], spec.q[i][j], "Q");
            }
        }
        // A velocity error moves the SPEC jerk by S/I_j per rad/s, the load-cell one by about G/I_j only.
        let mut wrong = *x;
        wrong[1] += 1e-3;
        let spec_shift = (controller.lie_terms(&wrong, &plant.tendons(&wrong)).l3 - spec.l3).abs();
        let cells_shift = (controller
            .lie_terms_from_load_cells(&wrong, tendons.tension_n, rates)
            .l3
            - cells.l3)
            .abs();
        assert!(
            spec_shift > 1.0 && cells_shift < 0.05 * spec_shift,
            "{spec_shift} vs {cells_shift}"
        );
    }
}

#[test]
fn tension_rates_are_the_parabolas_rise_over_the_next_sample() {
    let mut rates = host_sim::TensionRates::new(1e-3);
    assert_eq!(rates.update([100.0, 200.0]), [0.0, 0.0]);
    assert_eq!(rates.update([101.0, 199.0]), [1000.0, -1000.0]);
    // 100, 101, 103: the parabola's next value is 106, a rise of 3 N in 1 ms.
    let [r1, r2] = rates.update([103.0, 199.0]);
    assert!(
        (r1 - 3000.0).abs() < 1e-9 && (r2 - 1000.0).abs() < 1e-9,
        "{r1} {r2}"
    );
}

#[test]
fn load_cells_with_their_rates_track_a_biased_estimate_like_the_true_joint_state() {
    let seconds = 4.0;
    let baseline = |tensions| {
        simulate_closed_loop(&config(seconds), Feedback::TrueJointState { tensions })
            .unwrap()
            .tracking_error_deg()
            .unwrap()
            .0
    };
    let (true_rms, _) = simulate_closed_loop(&config(seconds), Feedback::TrueState)
        .unwrap()
        .tracking_error_deg()
        .unwrap();
    // The paper's controller at the true joint state is the true-state run.
    assert_eq!(baseline(ControllerTensions::Model), true_rms);
    let with_rates = baseline(ControllerTensions::MeasuredWithRates);
    assert!(
        (with_rates / true_rms - 1.0).abs() < 0.1,
        "the load-cell controller at the true joint state: {with_rates}° vs {true_rms}°"
    );
    let mut biased = inversion(2e-5);
    let run = simulate_closed_loop(
        &config(seconds),
        Feedback::Estimated {
            estimator: &mut biased,
            delay_samples: 1,
            filter: JointStateFilter::Predictor,
            tensions: ControllerTensions::MeasuredWithRates,
        },
    )
    .unwrap();
    assert!(run.ended_early.is_none(), "{:?}", run.ended_early);
    let (rms, _) = run.tracking_error_deg().unwrap();
    assert!(rms <= 1.02 * with_rates, "{rms}° vs {with_rates}°");
}

#[test]
fn the_recommended_feedback_reads_load_cells_only_where_the_set_has_them() {
    for set in SensorySet::ALL {
        let recommended = LoopFeedback::recommended(set, 1);
        assert!(recommended.check(set).is_ok(), "{set}");
        let measured = recommended.tensions == ControllerTensions::MeasuredWithRates;
        assert_eq!(measured, reads_tensions(set), "{set}");
        assert_eq!(recommended.filter, JointStateFilter::Predictor, "{set}");
    }
    assert!(reads_tensions(SensorySet::BioInspired) && reads_tensions(SensorySet::AllAvailable));
    assert!(!reads_tensions(SensorySet::MotorPosVel) && !reads_tensions(SensorySet::AllMotor));
    let observer = LoopFeedback {
        filter: JointStateFilter::Observer { bandwidth_hz: 10.0 },
        ..LoopFeedback::estimate_only(1)
    };
    let e = observer.check(SensorySet::MotorPosVel).unwrap_err().to_string();
    assert!(e.contains("joint observer") && e.contains("motor-pos-vel"), "{e}");
    let load_cells = LoopFeedback::recommended(SensorySet::BioInspired, 1);
    let e = load_cells.check(SensorySet::AllMotor).unwrap_err().to_string();
    assert!(e.contains("measured controller tensions"), "{e}");
    assert!(LoopFeedback::estimate_only(1).check(SensorySet::AllMotor).is_ok());
    assert_eq!(
        load_cells.label(),
        "predictor, measured-rates tensions, 1 sample delay"
    );
}

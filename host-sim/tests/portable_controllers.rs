//! The portable controllers of `insideout-control` in closed loop (`simulate_with_controller`): PD and
//! sliding mode on the true joint state under typical sensors, f32 against f64, the load-cell FBL with the
//! parabola's rates against the paper's controller, the supervisor ending a run on a NaN estimate, and an
//! exact estimator one sample late.

use host_sim::control::{ControlLaw, ControlSettings, ControllerKind, RateFilter, SafeReason};
use host_sim::{
    simulate_closed_loop, simulate_with_controller, ClosedLoopConfig, ClosedLoopRun, ControllerTensions,
    Feedback, JointAngleEstimator, JointStateFilter, LoopEnd, Movement, MovementConfig, Plant, PlantParams,
    PortableController, Precision, SensorModel, SensorPreset, Signal,
};

/// The runs' length: the first seconds of each movement.
const SECONDS: f64 = 3.0;
/// Long enough that the scored window is the movement's own (its trim, SPEC §9.5): a 3 s run scores its last
/// 1.5 s only, which in angle-step-stiff-sin is a hold between steps.
const LONG_SECONDS: f64 = 10.0;

fn config_for(movement: Movement, sensors: SensorModel, seconds: f64) -> ClosedLoopConfig {
    ClosedLoopConfig {
        seconds: Some(seconds),
        sensors,
        ..ClosedLoopConfig::new(MovementConfig::main(movement, 3))
    }
}

fn config(movement: Movement, sensors: SensorModel) -> ClosedLoopConfig {
    config_for(movement, sensors, SECONDS)
}

fn controller(kind: ControllerKind, precision: Precision) -> PortableController {
    PortableController {
        settings: ControlSettings::recommended(kind),
        precision,
    }
}

fn true_joint_state() -> Feedback<'static> {
    Feedback::TrueJointState {
        tensions: ControllerTensions::MeasuredWithRates,
    }
}

/// The paper's f64 FBL on the true state over `config`: the RMS tracking error, degrees.
fn paper_rms(config: &ClosedLoopConfig) -> f64 {
    let run = simulate_closed_loop(
        &ClosedLoopConfig {
            sensors: SensorModel::IDEAL,
            ..*config
        },
        Feedback::TrueState,
    )
    .unwrap();
    assert!(
        run.ended_early.is_none(),
        "{:?}: {:?}",
        config.movement.movement,
        run.ended_early
    );
    run.tracking_error_deg().unwrap().0
}

/// A whole run of `config`: every step taken, nothing non-finite; its RMS tracking error (degrees).
fn whole_run_rms(run: &ClosedLoopRun, config: &ClosedLoopConfig, what: &str) -> f64 {
    assert!(run.ended_early.is_none(), "{what}: {:?}", run.ended_early);
    let steps = (config.seconds.unwrap() / config.movement.plant.dt_s).round() as usize + 1;
    assert_eq!(run.time_s.len(), steps, "{what}");
    assert!(run.joint_angle_rad.iter().all(|v| v.is_finite()), "{what}");
    assert!(run.torque_nm.iter().flatten().all(|v| v.is_finite()), "{what}");
    run.tracking_error_deg().unwrap().0
}

/// How far the reference moves over the run's scored window, degrees.
fn scored_reference_range_deg(run: &ClosedLoopRun) -> f64 {
    let window = &run.reference_rad[run.trimmed_samples..];
    let (lo, hi) = window
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &r| {
            (lo.min(r), hi.max(r))
        });
    (hi - lo).to_degrees()
}

#[test]
fn pd_and_sliding_mode_track_every_movement_on_typical_sensors_in_f32_as_in_f64() {
    for movement in Movement::ALL {
        for seconds in [SECONDS, LONG_SECONDS] {
            let config = config_for(movement, SensorPreset::Typical.model(), seconds);
            let paper = paper_rms(&config);
            for kind in [ControllerKind::Pd, ControllerKind::SlidingMode] {
                let runs = [Precision::F32, Precision::F64].map(|precision| {
                    simulate_with_controller(&config, &controller(kind, precision), true_joint_state())
                        .unwrap()
                });
                let what = |precision: Precision| {
                    format!("{movement:?}, {seconds} s, {}, {}", kind.name(), precision.name())
                };
                // The comparisons hold where the scored window holds some of the movement. Where the reference
                // stands still (angle-step-stiff-sin's [1.5, 3] s, between its steps) the paper's run on the
                // exact true state is at the tail of its last transient (0.012°) and these at the typical
                // sensors' noise (0.03°), whose quantised readings also make the f32 and f64 runs' noise
                // differ (2.5 %).
                let moving = seconds == LONG_SECONDS || scored_reference_range_deg(&runs[0]) > 1.0;
                let mut rms = [0.0; 2];
                for (i, precision) in [Precision::F32, Precision::F64].into_iter().enumerate() {
                    rms[i] = whole_run_rms(&runs[i], &config, &what(precision));
                    let (_, max) = runs[i].tracking_error_deg().unwrap();
                    assert!(max < 5.0, "{}: max {max}°", what(precision));
                    if moving {
                        assert!(
                            rms[i] < 2.0 * paper,
                            "{}: {}° vs the paper's true-state {paper}°",
                            what(precision),
                            rms[i]
                        );
                    }
                }
                let [single, double] = rms;
                if moving {
                    assert!(
                        (single / double - 1.0).abs() < 0.02,
                        "{movement:?}, {seconds} s, {}: f32 {single}° vs f64 {double}°",
                        kind.name()
                    );
                }
            }
        }
    }
}

#[test]
fn f32_runs_are_f64_runs_to_rounding_on_ideal_sensors() {
    for movement in Movement::ALL {
        let config = config(movement, SensorModel::IDEAL);
        // (Not the FBL: its torque moves the joint's snap by ~5e6 rad/s⁴ per N·m, so its f32 rounding alone
        // keeps its trajectory some 1e-4 rad off the f64 one.)
        for kind in [ControllerKind::Pd, ControllerKind::SlidingMode] {
            let runs = [Precision::F32, Precision::F64].map(|precision| {
                simulate_with_controller(&config, &controller(kind, precision), true_joint_state()).unwrap()
            });
            let what = format!("{movement:?}, {}", kind.name());
            let rms = runs.each_ref().map(|run| whole_run_rms(run, &config, &what));
            assert!(
                (rms[0] / rms[1] - 1.0).abs() < 0.02,
                "{what}: f32 {}° vs f64 {}°",
                rms[0],
                rms[1]
            );
            // Without the sensors' quantisation to tip them apart, the two trajectories stay within a few f32
            // roundings of the angle (2.4e-7 rad at π).
            let worst = runs[0]
                .joint_angle_rad
                .iter()
                .zip(&runs[1].joint_angle_rad)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(worst < 2e-6, "{what}: {worst} rad apart");
        }
    }
}

#[test]
fn the_fbl_on_the_parabolas_rates_tracks_like_the_papers_controller() {
    let mut settings = ControlSettings::recommended(ControllerKind::Fbl);
    let ControlLaw::Fbl { rates, .. } = &mut settings.law else {
        panic!("the FBL's settings are not ControlLaw::Fbl: {:?}", settings.law);
    };
    *rates = RateFilter::Parabola;
    for movement in Movement::ALL {
        let config = config_for(movement, SensorModel::IDEAL, LONG_SECONDS);
        let paper = paper_rms(&config);
        // The simulator's own load-cell form with the same rates (host_sim::TensionRates), on the same
        // readings.
        let host = simulate_closed_loop(&config, true_joint_state()).unwrap();
        for precision in [Precision::F64, Precision::F32] {
            let what = format!("{movement:?}, {}", precision.name());
            let run = simulate_with_controller(
                &config,
                &PortableController { settings, precision },
                Feedback::TrueState,
            )
            .unwrap();
            let rms = whole_run_rms(&run, &config, &what);
            assert!(rms <= 1.2 * paper, "{what}: {rms}° vs the paper's {paper}°");
            if precision == Precision::F64 {
                let worst = run
                    .joint_angle_rad
                    .iter()
                    .zip(&host.joint_angle_rad)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                assert_eq!(run.time_s.len(), host.time_s.len(), "{what}");
                assert!(
                    worst < 1e-9,
                    "{what}: {worst} rad from the simulator's load-cell FBL"
                );
            }
        }
    }
}

/// The joint angle from a motor angle and its tendon's tension, inverting the tension law on the more taut
/// tendon (x1 = (r_m·x3 − s1)/r_j or (s2 − r_m·x5)/r_j, SPEC §1.3): exact on ideal sensors. NaN from
/// `nan_from_call` on.
struct Inversion {
    plant: Plant,
    calls: usize,
    nan_from_call: usize,
}

impl JointAngleEstimator for Inversion {
    fn estimate_rad(&mut self, s: &[f64; 12]) -> Option<f64> {
        let call = self.calls;
        self.calls += 1;
        if call >= self.nan_from_call {
            return Some(f64::NAN);
        }
        let at = |signal: Signal| s[signal.index()];
        let p = self.plant.params();
        let (f1, f2) = (at(Signal::Tendon1Tension), at(Signal::Tendon2Tension));
        Some(if f1 >= f2 {
            (p.motor_moment_arm_m * at(Signal::Motor1Angle) - self.plant.stretch_for_tension_m(f1))
                / p.joint_moment_arm_m
        } else {
            (self.plant.stretch_for_tension_m(f2) - p.motor_moment_arm_m * at(Signal::Motor2Angle))
                / p.joint_moment_arm_m
        })
    }
}

fn inversion(nan_from_call: usize) -> Inversion {
    Inversion {
        plant: Plant::new(PlantParams::default()).unwrap(),
        calls: 0,
        nan_from_call,
    }
}

fn estimated(estimator: &mut Inversion, delay_samples: u16) -> Feedback<'_> {
    Feedback::Estimated {
        estimator,
        delay_samples,
        filter: JointStateFilter::Predictor,
        tensions: ControllerTensions::MeasuredWithRates,
    }
}

#[test]
fn a_nan_estimate_ends_the_run_in_the_safe_state_when_it_arrives() {
    // The sample of step 500 (0.5 s) on is NaN; with a delay of d it reaches the controller at step 500 + d.
    for kind in ControllerKind::ALL {
        for delay in [0u16, 1, 3] {
            let what = format!("{}, delay {delay}", kind.name());
            let mut estimator = inversion(500);
            let run = simulate_with_controller(
                &config(Movement::AngleSinStiffSin, SensorModel::IDEAL),
                &controller(kind, Precision::F32),
                estimated(&mut estimator, delay),
            )
            .unwrap();
            let end = run
                .ended_early
                .unwrap_or_else(|| panic!("{what}: the run did not end"));
            let step = 500 + usize::from(delay);
            assert_eq!(
                end.reason,
                LoopEnd::SafeState(SafeReason::NonFiniteInput),
                "{what}"
            );
            assert_eq!(end.step, step, "{what}");
            assert!(
                (end.time_s - step as f64 * 1e-3).abs() < 1e-12,
                "{what}: {}",
                end.time_s
            );
            // Every step before it was taken and kept, none after; the estimator saw each sample once.
            assert_eq!(run.time_s.len(), step, "{what}");
            assert_eq!(estimator.calls, step + 1, "{what}");
            assert!(run.joint_angle_rad.iter().all(|v| v.is_finite()), "{what}");
            assert!(run.fed_back_angle_rad.iter().all(|v| v.is_finite()), "{what}");
            assert!(end.reason.to_string().contains("safe state"), "{}", end.reason);
            // Up to then the run is the run of the same estimator without the NaN, step for step.
            let mut exact = inversion(usize::MAX);
            let whole = simulate_with_controller(
                &config(Movement::AngleSinStiffSin, SensorModel::IDEAL),
                &controller(kind, Precision::F32),
                estimated(&mut exact, delay),
            )
            .unwrap();
            assert!(whole.ended_early.is_none(), "{what}: {:?}", whole.ended_early);
            assert_eq!(run.joint_angle_rad[..], whole.joint_angle_rad[..step], "{what}");
            assert_eq!(run.torque_nm[0][..], whole.torque_nm[0][..step], "{what}");
        }
    }
}

#[test]
fn an_exact_estimate_one_sample_late_tracks_like_the_true_joint_state() {
    for movement in Movement::ALL {
        for precision in [Precision::F32, Precision::F64] {
            let what = format!("{movement:?}, pd, {}", precision.name());
            let config = config(movement, SensorModel::IDEAL);
            let pd = controller(ControllerKind::Pd, precision);
            let baseline = simulate_with_controller(&config, &pd, true_joint_state()).unwrap();
            let baseline_rms = whole_run_rms(&baseline, &config, &what);
            let mut estimator = inversion(usize::MAX);
            let run = simulate_with_controller(&config, &pd, estimated(&mut estimator, 1)).unwrap();
            let rms = whole_run_rms(&run, &config, &what);
            assert!(
                rms <= 1.5 * baseline_rms,
                "{what}: estimated {rms}° vs the true joint state's {baseline_rms}°"
            );
            // The estimates were the joint's angle, and reached the controller through the predictor.
            assert!(run.estimated_angle_rad.iter().all(|v| v.is_finite()), "{what}");
            let worst_estimate = run
                .estimated_angle_rad
                .iter()
                .zip(&run.joint_angle_rad)
                .map(|(e, x)| (e - x).abs())
                .fold(0.0, f64::max);
            assert!(worst_estimate < 1e-9, "{what}: {worst_estimate} rad");
            // Step 0 runs on the start state (no estimate has arrived yet).
            assert_eq!(
                run.fed_back_angle_rad[0] as f32, run.joint_angle_rad[0] as f32,
                "{what}"
            );
        }
    }
}

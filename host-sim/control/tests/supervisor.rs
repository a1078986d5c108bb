//! The control loop's supervisor: which input reaches which `SafeReason`, the safe state's torques, its latch
//! and `rearm`, and the settings `ControlLoop::new` refuses.

use estimator::Estimate;
use insideout_control::{
    ControlInput, ControlLaw, ControlLoop, ControlOutput, ControlSettings, ControllerKind, JointFilter,
    JointInput, JointState, MotorReadings, PlantConstants, RateFilter, Reference, SafeReason, SafetyLimits,
    SettingsError, DEFAULT_SAFETY, PAPER_FBL_GAINS, PAPER_PLANT,
};

const PI: f64 = std::f64::consts::PI;

/// The motor angles at which the joint at `angle` has tendon tensions `tension_n` (the tension law inverted:
/// s = ln(fT/k_T + 1)/b_T, x3 = (s1 + r_j·x1)/r_m, x5 = (s2 − r_j·x1)/r_m; SPEC §1.3).
fn motors_for(angle: f64, tension_n: [f64; 2]) -> MotorReadings<f64> {
    let p = PAPER_PLANT;
    let s = tension_n.map(|t| (t / p.tendon_stiffness_coeff_n + 1.0).ln() / p.tendon_shape_coeff_per_m);
    let rj = p.joint_moment_arm_m;
    MotorReadings {
        angle_rad: [
            (s[0] + rj * angle) / p.motor_moment_arm_m,
            (s[1] - rj * angle) / p.motor_moment_arm_m,
        ],
        velocity_rad_per_s: [0.0; 2],
    }
}

/// The joint stiffness of two tensions, r_j²·b_T·(fT1 + fT2 + 2·k_T).
fn stiffness_of(tension_n: [f64; 2]) -> f64 {
    let p = PAPER_PLANT;
    p.joint_moment_arm_m
        * p.joint_moment_arm_m
        * p.tendon_shape_coeff_per_m
        * (tension_n[0] + tension_n[1] + 2.0 * p.tendon_stiffness_coeff_n)
}

/// A good input: the joint upright and at rest, the load cells reading `tension_n`, the encoders agreeing,
/// the reference holding the joint there at the stiffness of those tensions.
fn input(joint: JointInput<f64>, tension_n: [f64; 2]) -> ControlInput<f64> {
    ControlInput {
        joint,
        motors: motors_for(PI, tension_n),
        tension_n: Some(tension_n),
        reference: Reference {
            angle_rad: [PI, 0.0, 0.0, 0.0, 0.0],
            stiffness_nm_per_rad: [stiffness_of(tension_n), 0.0, 0.0],
        },
    }
}

fn upright() -> JointState<f64> {
    JointState {
        angle_rad: PI,
        velocity_rad_per_s: 0.0,
    }
}

fn true_state(tension_n: [f64; 2]) -> ControlInput<f64> {
    input(JointInput::TrueState(upright()), tension_n)
}

fn estimate(angle: f64, extrapolating: bool) -> ControlInput<f64> {
    input(
        JointInput::Estimate(Some(Estimate {
            joint_angle_rad: angle as f32,
            extrapolating,
        })),
        [50.0, 50.0],
    )
}

fn limits() -> SafetyLimits<f64> {
    SafetyLimits {
        torque_limit_nm: 100.0,
        max_extrapolating_steps: 4,
        slack_tension_n: 5.0,
        max_slack_steps: 3,
        default_hold_tension_n: 42.0,
    }
}

fn settings(kind: ControllerKind, safety: SafetyLimits<f64>) -> ControlSettings<f64> {
    ControlSettings {
        safety,
        ..ControlSettings::recommended(kind)
    }
}

fn control_loop(kind: ControllerKind, safety: SafetyLimits<f64>) -> ControlLoop<f64> {
    ControlLoop::new(
        PAPER_PLANT,
        settings(kind, safety),
        JointFilter::Predictor { ahead_samples: 0 },
        upright(),
    )
    .unwrap()
}

/// Both motors at r_m·`hold_n`.
fn assert_safe(output: &ControlOutput<f64>, reason: SafeReason, hold_n: f64, what: &str) {
    assert_eq!(output.safe, Some(reason), "{what}");
    let torque = PAPER_PLANT.motor_moment_arm_m * hold_n;
    assert_eq!(
        output.torque_nm,
        [torque, torque],
        "{what}: the safe state's torques"
    );
}

fn assert_tracking(output: &ControlOutput<f64>, what: &str) {
    assert_eq!(output.safe, None, "{what}");
    assert!(
        output.torque_nm.iter().all(|t| t.is_finite()),
        "{what}: {:?}",
        output.torque_nm
    );
}

#[test]
fn good_inputs_track_under_every_controller() {
    for kind in ControllerKind::ALL {
        let mut control = control_loop(kind, limits());
        for _ in 0..20 {
            let output = control.step(&true_state([50.0, 50.0]));
            assert_tracking(&output, kind.name());
            // Holding the joint at rest: about r_m·fT on each motor, never the safe state's default hold.
            for torque in output.torque_nm {
                assert!(
                    (torque - 0.02 * 50.0).abs() < 0.2,
                    "{}: {:?}",
                    kind.name(),
                    output.torque_nm
                );
            }
        }
        assert_eq!(control.safe_reason(), None);
    }
}

#[test]
fn a_non_finite_input_is_caught_on_the_first_step() {
    let cases: Vec<(&str, ControlInput<f64>)> = {
        let good = true_state([50.0, 50.0]);
        let mut cases = Vec::new();
        let mut c = good;
        c.tension_n = Some([f64::NAN, 50.0]);
        cases.push(("a NaN load cell", c));
        let mut c = good;
        c.tension_n = Some([50.0, f64::INFINITY]);
        cases.push(("an infinite load cell", c));
        let mut c = good;
        c.motors.angle_rad[1] = f64::NAN;
        cases.push(("a NaN encoder", c));
        let mut c = good;
        c.motors.velocity_rad_per_s[0] = f64::NEG_INFINITY;
        cases.push(("an infinite motor velocity", c));
        let mut c = good;
        c.reference.angle_rad[0] = f64::NAN;
        cases.push(("a NaN reference angle", c));
        let mut c = good;
        c.reference.angle_rad[4] = f64::NAN;
        cases.push(("a NaN reference snap", c));
        let mut c = good;
        c.reference.stiffness_nm_per_rad[2] = f64::INFINITY;
        cases.push(("an infinite reference stiffness rate", c));
        let mut c = good;
        c.joint = JointInput::TrueState(JointState {
            angle_rad: f64::NAN,
            velocity_rad_per_s: 0.0,
        });
        cases.push(("a NaN true angle", c));
        let mut c = good;
        c.joint = JointInput::TrueState(JointState {
            angle_rad: PI,
            velocity_rad_per_s: f64::NAN,
        });
        cases.push(("a NaN true velocity", c));
        let mut c = good;
        c.joint = JointInput::Estimate(Some(Estimate {
            joint_angle_rad: f32::NAN,
            extrapolating: false,
        }));
        cases.push(("a NaN estimate", c));
        cases
    };
    for kind in ControllerKind::ALL {
        for (what, bad) in &cases {
            let what = format!("{}: {what}", kind.name());
            let mut control = control_loop(kind, limits());
            let output = control.step(bad);
            // Nothing has tracked: the default hold tension.
            assert_safe(&output, SafeReason::NonFiniteInput, 42.0, &what);
            assert_eq!(control.safe_reason(), Some(SafeReason::NonFiniteInput), "{what}");
        }
    }
    // Without load cells as well.
    let mut control = control_loop(ControllerKind::Fbl, limits());
    let mut no_cells = true_state([50.0, 50.0]);
    no_cells.tension_n = None;
    no_cells.reference.angle_rad[2] = f64::NAN;
    assert_safe(
        &control.step(&no_cells),
        SafeReason::NonFiniteInput,
        42.0,
        "no load cells",
    );
}

#[test]
fn the_hold_tension_is_the_mean_tension_of_the_last_tracking_step() {
    for kind in ControllerKind::ALL {
        let mut control = control_loop(kind, limits());
        assert_tracking(&control.step(&true_state([30.0, 70.0])), kind.name());
        assert_tracking(&control.step(&true_state([40.0, 90.0])), kind.name());
        let mut bad = true_state([200.0, 300.0]);
        bad.reference.angle_rad[1] = f64::NAN;
        let output = control.step(&bad);
        // (40 + 90)/2 = 65 N, not this step's 250 N nor the default 42 N.
        assert_safe(&output, SafeReason::NonFiniteInput, 65.0, kind.name());
        assert_eq!(control.safe_torques_nm(), output.torque_nm);
    }
    // Without load cells, the tension law's tensions at the fed-back angle and the encoders.
    let mut control = control_loop(ControllerKind::Fbl, limits());
    let mut no_cells = true_state([30.0, 70.0]);
    no_cells.tension_n = None;
    assert_tracking(&control.step(&no_cells), "no load cells");
    control.enter_safe_state(SafeReason::LinkTimeout);
    let model = PAPER_PLANT.model_tensions_n(PI, no_cells.motors.angle_rad);
    assert!(
        (model[0] - 30.0).abs() < 1e-9 && (model[1] - 70.0).abs() < 1e-9,
        "{model:?}"
    );
    let output = control.step(&no_cells);
    assert_eq!(output.safe, Some(SafeReason::LinkTimeout));
    for torque in output.torque_nm {
        assert!((torque - 0.02 * 50.0).abs() < 1e-12, "{:?}", output.torque_nm);
    }
}

#[test]
fn extrapolating_estimates_stop_tracking_after_the_limit_in_a_row() {
    let limit = usize::from(limits().max_extrapolating_steps);
    for kind in ControllerKind::ALL {
        let what = kind.name();
        let mut control = control_loop(kind, limits());
        // One fewer than the limit tracks.
        for k in 0..limit - 1 {
            assert_tracking(&control.step(&estimate(PI, true)), &format!("{what}: {k}"));
        }
        // A good estimate restarts the count.
        assert_tracking(&control.step(&estimate(PI, false)), what);
        for k in 0..limit - 1 {
            assert_tracking(&control.step(&estimate(PI, true)), &format!("{what}: again {k}"));
        }
        // A step without an estimate neither counts nor restarts.
        let mut none = estimate(PI, false);
        none.joint = JointInput::Estimate(None);
        assert_tracking(&control.step(&none), what);
        // The limit-th in a row stops.
        let output = control.step(&estimate(PI, true));
        assert_safe(&output, SafeReason::Extrapolating, 50.0, what);
    }
    // The default: 20 in a row.
    let mut control = control_loop(ControllerKind::Pd, DEFAULT_SAFETY);
    for _ in 0..19 {
        assert_tracking(&control.step(&estimate(PI, true)), "default limits");
    }
    assert_eq!(
        control.step(&estimate(PI, true)).safe,
        Some(SafeReason::Extrapolating)
    );
}

#[test]
fn a_slack_reading_for_the_limit_in_a_row_stops_tracking_naming_the_tendon() {
    let limit = usize::from(limits().max_slack_steps);
    // The co-contraction laws run on slack readings, so only the supervisor's count stops them; the FBL runs
    // on a reading above 0 N, at or below the 5 N slack tension.
    for kind in ControllerKind::ALL {
        for tendon in [1u8, 2] {
            let slack_reading = if kind == ControllerKind::Fbl { 5.0 } else { 0.0 };
            let read = if tendon == 1 {
                [slack_reading, 60.0]
            } else {
                [60.0, slack_reading]
            };
            let what = format!("{}, tendon {tendon}", kind.name());
            let mut control = control_loop(kind, limits());
            assert_tracking(&control.step(&true_state([50.0, 50.0])), &what);
            let slack = input(JointInput::TrueState(upright()), read);
            for k in 0..limit - 1 {
                assert_tracking(&control.step(&slack), &format!("{what}: {k}"));
            }
            // Just above the slack tension restarts the count.
            let taut = input(
                JointInput::TrueState(upright()),
                read.map(|t| if t == slack_reading { 5.001 } else { t }),
            );
            assert_tracking(&control.step(&taut), &what);
            for k in 0..limit - 1 {
                assert_tracking(&control.step(&slack), &format!("{what}: again {k}"));
            }
            let output = control.step(&slack);
            // The hold is the last tracking step's: the slack reading's.
            let hold = 0.5 * (slack_reading + 60.0);
            assert_safe(&output, SafeReason::SlackTendon { tendon }, hold, &what);
        }
    }
}

#[test]
fn the_fbl_stops_at_once_on_a_reading_of_zero() {
    for tendon in [1u8, 2] {
        let mut control = control_loop(ControllerKind::Fbl, limits());
        assert_tracking(&control.step(&true_state([50.0, 50.0])), "taut");
        let read = if tendon == 1 { [0.0, 60.0] } else { [60.0, 0.0] };
        // Its decoupling matrix is singular: the first such step, before the supervisor's count of 3.
        let output = control.step(&input(JointInput::TrueState(upright()), read));
        assert_safe(
            &output,
            SafeReason::SlackTendon { tendon },
            50.0,
            "a zero reading",
        );
    }
}

#[test]
fn a_torque_beyond_the_limit_stops_tracking_naming_the_motor() {
    for kind in ControllerKind::ALL {
        let tiny = SafetyLimits {
            torque_limit_nm: 1e-3,
            ..limits()
        };
        let mut control = control_loop(kind, tiny);
        let output = control.step(&true_state([50.0, 50.0]));
        // Both ask for about 1 N·m: the first motor is named.
        assert_safe(&output, SafeReason::TorqueLimit { motor: 1 }, 42.0, kind.name());
    }
    // A limit between the two motors' torques names the one beyond it.
    for kind in ControllerKind::ALL {
        for read in [[20.0, 80.0], [80.0, 20.0]] {
            let good = true_state(read);
            let mut unlimited = control_loop(kind, limits());
            let torque = unlimited.step(&good).torque_nm;
            let (small, large) = (
                torque[0].abs().min(torque[1].abs()),
                torque[0].abs().max(torque[1].abs()),
            );
            assert!(large > 1.2 * small, "{}: {torque:?}", kind.name());
            let motor = if torque[0].abs() > torque[1].abs() { 1 } else { 2 };
            let between = SafetyLimits {
                torque_limit_nm: 0.5 * (small + large),
                ..limits()
            };
            let mut control = control_loop(kind, between);
            let output = control.step(&good);
            assert_safe(
                &output,
                SafeReason::TorqueLimit { motor },
                42.0,
                &format!("{}, {read:?}", kind.name()),
            );
            // The limit itself is allowed.
            let at = SafetyLimits {
                torque_limit_nm: large,
                ..limits()
            };
            assert_tracking(&control_loop(kind, at).step(&good), kind.name());
        }
    }
    // Both motors can be named across the two readings.
    let motors: Vec<u8> = [[20.0, 80.0], [80.0, 20.0]]
        .iter()
        .map(|&read| {
            let torque = control_loop(ControllerKind::Pd, limits())
                .step(&true_state(read))
                .torque_nm;
            if torque[0].abs() > torque[1].abs() {
                1
            } else {
                2
            }
        })
        .collect();
    assert_eq!(motors.len(), 2);
    assert_ne!(motors[0], motors[1]);
}

#[test]
fn the_safe_state_latches_until_rearmed() {
    for kind in ControllerKind::ALL {
        let what = kind.name();
        let mut control = control_loop(kind, limits());
        let good = true_state([45.0, 55.0]);
        let first = control.step(&good);
        assert_tracking(&first, what);
        control.enter_safe_state(SafeReason::LinkTimeout);
        assert_eq!(control.safe_reason(), Some(SafeReason::LinkTimeout));
        // A later reason does not replace the first.
        control.enter_safe_state(SafeReason::Extrapolating);
        for _ in 0..50 {
            let output = control.step(&good);
            assert_safe(&output, SafeReason::LinkTimeout, 50.0, what);
        }
        // A bad input while safe changes nothing either.
        let mut bad = good;
        bad.tension_n = Some([f64::NAN; 2]);
        assert_safe(&control.step(&bad), SafeReason::LinkTimeout, 50.0, what);

        control.rearm(upright());
        assert_eq!(control.safe_reason(), None, "{what}");
        // A rearmed loop is a fresh one: the same torques on the same inputs.
        let mut fresh = control_loop(kind, limits());
        for read in [[45.0, 55.0], [46.0, 54.0], [47.0, 53.0]] {
            let (a, b) = (control.step(&true_state(read)), fresh.step(&true_state(read)));
            assert_tracking(&a, what);
            assert_eq!(a, b, "{what}");
        }
        // And its counters start again: the extrapolation limit counts from the rearm.
        let mut control = control_loop(kind, limits());
        for _ in 0..3 {
            control.step(&estimate(PI, true));
        }
        control.enter_safe_state(SafeReason::LinkTimeout);
        control.rearm(upright());
        for _ in 0..3 {
            assert_tracking(&control.step(&estimate(PI, true)), what);
        }
        // Nothing has tracked since the rearm but these; a link timeout now holds their mean tension.
        control.enter_safe_state(SafeReason::LinkTimeout);
        assert_safe(&control.step(&good), SafeReason::LinkTimeout, 50.0, what);
    }
}

#[test]
fn a_rearmed_loop_holds_the_default_tension_until_it_tracks() {
    let mut control = control_loop(ControllerKind::Pd, limits());
    control.step(&true_state([30.0, 90.0]));
    control.enter_safe_state(SafeReason::LinkTimeout);
    control.rearm(upright());
    control.enter_safe_state(SafeReason::LinkTimeout);
    assert_safe(
        &control.step(&true_state([30.0, 90.0])),
        SafeReason::LinkTimeout,
        42.0,
        "rearmed",
    );
}

#[test]
fn new_refuses_invalid_settings() {
    let make = |plant: PlantConstants<f64>, settings: ControlSettings<f64>, filter: JointFilter| {
        ControlLoop::new(plant, settings, filter, upright()).map(|_| ())
    };
    let predictor = JointFilter::Predictor { ahead_samples: 1 };
    let fbl = ControlSettings::recommended(ControllerKind::Fbl);
    assert_eq!(make(PAPER_PLANT, fbl, predictor), Ok(()));

    // The plant.
    let bad_plants: [(&str, PlantConstants<f64>); 7] = [
        (
            "zero joint inertia",
            PlantConstants {
                joint_inertia_kg_m2: 0.0,
                ..PAPER_PLANT
            },
        ),
        (
            "negative joint damping",
            PlantConstants {
                joint_damping_nms_per_rad: -1e-4,
                ..PAPER_PLANT
            },
        ),
        (
            "NaN motor moment arm",
            PlantConstants {
                motor_moment_arm_m: f64::NAN,
                ..PAPER_PLANT
            },
        ),
        (
            "negative k_T",
            PlantConstants {
                tendon_stiffness_coeff_n: -100.0,
                ..PAPER_PLANT
            },
        ),
        (
            "infinite b_T",
            PlantConstants {
                tendon_shape_coeff_per_m: f64::INFINITY,
                ..PAPER_PLANT
            },
        ),
        (
            "zero dt",
            PlantConstants {
                dt_s: 0.0,
                ..PAPER_PLANT
            },
        ),
        (
            "infinite gravity",
            PlantConstants {
                gravity_torque_nm: f64::INFINITY,
                ..PAPER_PLANT
            },
        ),
    ];
    for (what, plant) in bad_plants {
        for kind in ControllerKind::ALL {
            let settings = ControlSettings::recommended(kind);
            assert_eq!(
                make(plant, settings, predictor),
                Err(SettingsError::Plant),
                "{what}"
            );
        }
    }
    // No joint damping is a valid plant.
    let undamped = PlantConstants {
        joint_damping_nms_per_rad: 0.0,
        ..PAPER_PLANT
    };
    assert_eq!(make(undamped, fbl, predictor), Ok(()));

    // The observer: a positive bandwidth with 4π·bandwidth·dt < 1 (79.6 Hz at 1 kHz), a delay of at most 15.
    let observer = |bandwidth_hz: f32, delay_samples: u16| JointFilter::Observer {
        bandwidth_hz,
        delay_samples,
    };
    assert_eq!(make(PAPER_PLANT, fbl, observer(10.0, 1)), Ok(()));
    assert_eq!(make(PAPER_PLANT, fbl, observer(79.0, 15)), Ok(()));
    for (bandwidth, delay) in [
        (0.0, 1),
        (-5.0, 1),
        (f32::NAN, 1),
        (f32::INFINITY, 1),
        (80.0, 1),
        (10.0, 16),
    ] {
        assert_eq!(
            make(PAPER_PLANT, fbl, observer(bandwidth, delay)),
            Err(SettingsError::JointFilter),
            "observer at {bandwidth} Hz, delay {delay}"
        );
    }

    // The FBL's rate filter: ω·dt in (0, 0.5), i.e. below 79.6 Hz at 1 kHz.
    let with_rates = |rates: RateFilter<f64>| ControlSettings {
        law: ControlLaw::Fbl {
            gains: PAPER_FBL_GAINS,
            rates,
        },
        safety: DEFAULT_SAFETY,
    };
    let tracking = |bandwidth_hz: f64| with_rates(RateFilter::Tracking { bandwidth_hz });
    assert_eq!(
        make(PAPER_PLANT, with_rates(RateFilter::Parabola), predictor),
        Ok(())
    );
    assert_eq!(make(PAPER_PLANT, tracking(79.0), predictor), Ok(()));
    let edge = 0.5 / (2.0 * PI * PAPER_PLANT.dt_s);
    for bandwidth in [
        edge * (1.0 + 1e-9),
        80.0,
        500.0,
        0.0,
        -70.0,
        f64::NAN,
        f64::INFINITY,
    ] {
        assert_eq!(
            make(PAPER_PLANT, tracking(bandwidth), predictor),
            Err(SettingsError::RateFilter),
            "rate filter at {bandwidth} Hz"
        );
    }
    // The same bandwidth is fine at a shorter period (ω·dt scales with dt).
    let fast = PlantConstants {
        dt_s: 1e-4,
        ..PAPER_PLANT
    };
    assert_eq!(make(fast, tracking(500.0), predictor), Ok(()));
    // In f32 too.
    assert_eq!(
        ControlLoop::new(
            PAPER_PLANT.to::<f32>(),
            tracking(80.0).to::<f32>(),
            predictor,
            JointState::default()
        )
        .map(|_| ()),
        Err(SettingsError::RateFilter)
    );
}

#[test]
fn a_non_finite_torque_from_finite_inputs_is_beyond_the_limit() {
    // In f32 a finite but huge reference overflows the PD's correction: the torque is not finite.
    let mut control = ControlLoop::new(
        PAPER_PLANT.to::<f32>(),
        settings(ControllerKind::Pd, limits()).to::<f32>(),
        JointFilter::Predictor { ahead_samples: 0 },
        JointState {
            angle_rad: PI as f32,
            velocity_rad_per_s: 0.0,
        },
    )
    .unwrap();
    let good = true_state([50.0, 50.0]);
    let mut reference = Reference {
        angle_rad: good.reference.angle_rad.map(|v| v as f32),
        stiffness_nm_per_rad: good.reference.stiffness_nm_per_rad.map(|v| v as f32),
    };
    reference.angle_rad[1] = 1e37;
    reference.angle_rad[2] = 3e38;
    assert!(reference.angle_rad.iter().all(|v| v.is_finite()));
    let input = ControlInput {
        joint: JointInput::TrueState(JointState {
            angle_rad: PI as f32,
            velocity_rad_per_s: 0.0,
        }),
        motors: MotorReadings {
            angle_rad: good.motors.angle_rad.map(|v| v as f32),
            velocity_rad_per_s: [0.0; 2],
        },
        tension_n: Some([50.0, 50.0]),
        reference,
    };
    let output = control.step(&input);
    assert!(
        matches!(output.safe, Some(SafeReason::TorqueLimit { .. })),
        "{:?}",
        output.safe
    );
    assert_eq!(output.torque_nm, [0.02f32 * 42.0; 2]);
    assert!(output.torque_nm.iter().all(|t| t.is_finite()));
}

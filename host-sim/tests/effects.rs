//! The plant effects (host_sim::effects): off they change nothing, on each moves the trajectory the way its
//! equation says.

use core::f64::consts::PI;

use host_sim::integrate::simulate_open_loop;
use host_sim::{
    babble, simulate_closed_loop, simulate_movement, BabblingConfig, ClosedLoopConfig, DriftShape, Feedback,
    Integrator, Movement, MovementConfig, Plant, PlantEffects, PlantEffectsPreset, PlantParams, Signal,
    SimError, State,
};

/// Effects that are not the default but have every magnitude 0: they run the effects' code path.
fn zero_magnitude_effects() -> PlantEffects {
    let mut effects = PlantEffects::IDEAL;
    effects.friction.smoothing_rad_per_s = 0.1;
    effects.drift.time_constant_s = 1234.0;
    effects.drift.elapsed_at_test_s = 5.0;
    effects.drift.shape = DriftShape::Linear;
    assert!(!effects.is_ideal());
    effects
}

fn with_effects(effects: PlantEffects) -> PlantParams {
    PlantParams {
        effects,
        ..PlantParams::default()
    }
}

/// The first sample at which two columns differ in their bits, with both values.
fn first_difference(a: &[f64], b: &[f64]) -> Option<(usize, f64, f64)> {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .position(|(x, y)| x.to_bits() != y.to_bits())
        .map(|i| (i, a[i], b[i]))
}

#[test]
fn zero_magnitude_effects_give_babbling_bit_identical_to_the_ideal_plant() {
    let config = |plant| BabblingConfig {
        duration_s: 3.0,
        seed: 4,
        plant,
        ..BabblingConfig::default()
    };
    let ideal = babble(&config(PlantParams::default())).unwrap();
    let zero = babble(&config(with_effects(zero_magnitude_effects()))).unwrap();
    assert!(Plant::new(zero.config.plant).unwrap().effect_state().is_some());
    assert_eq!(
        first_difference(
            ideal.recording.joint_angle_rad(),
            zero.recording.joint_angle_rad()
        ),
        None
    );
    for signal in Signal::ALL {
        assert_eq!(
            first_difference(ideal.recording.signal(signal), zero.recording.signal(signal)),
            None,
            "{signal:?}"
        );
    }
    assert_eq!(
        first_difference(
            ideal.recording.joint_stiffness_nm_per_rad(),
            zero.recording.joint_stiffness_nm_per_rad()
        ),
        None
    );
}

#[test]
fn zero_magnitude_effects_give_closed_loops_bit_identical_and_movements_equal_to_the_ideal_plant() {
    for integrator in [Integrator::Euler, Integrator::Rk4] {
        let movement = |plant| MovementConfig {
            plant,
            integrator,
            ..MovementConfig::main(Movement::AngleStepStiffSin, 2)
        };
        let ideal = simulate_movement(&movement(PlantParams::default())).unwrap();
        let zero = simulate_movement(&movement(with_effects(zero_magnitude_effects()))).unwrap();
        // With effects the controller reads the tendons back from their tensions (E = fT/k_T + 1): equal to the
        // ideal plant's up to rounding, not bit for bit.
        let (a, b) = (
            ideal.recording.joint_angle_rad(),
            zero.recording.joint_angle_rad(),
        );
        assert_eq!(a.len(), b.len());
        let worst = a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        assert!(worst < 1e-9, "{integrator:?}: {worst} rad");
    }
    let closed = |plant| ClosedLoopConfig {
        seconds: Some(2.0),
        ..ClosedLoopConfig::new(MovementConfig {
            plant,
            ..MovementConfig::main(Movement::AngleSinStiffSin, 1)
        })
    };
    let ideal = simulate_closed_loop(&closed(PlantParams::default()), Feedback::TrueState).unwrap();
    let zero = simulate_closed_loop(
        &closed(with_effects(zero_magnitude_effects())),
        Feedback::TrueState,
    )
    .unwrap();
    assert_eq!(
        first_difference(&ideal.joint_angle_rad, &zero.joint_angle_rad),
        None
    );
    assert_eq!(first_difference(&ideal.torque_nm[0], &zero.torque_nm[0]), None);
}

#[test]
fn ideal_plant_parameters_serialise_without_an_effects_field() {
    let json = serde_json::to_string(&PlantParams::default()).unwrap();
    assert!(!json.contains("effects"), "{json}");
    let back: PlantParams = serde_json::from_str(&json).unwrap();
    assert_eq!(back, PlantParams::default());
    let all = with_effects(PlantEffectsPreset::All.effects());
    let back: PlantParams = serde_json::from_str(&serde_json::to_string(&all).unwrap()).unwrap();
    assert_eq!(back, all);
    assert_eq!(all.preset_name(), "low/1x");
}

/// Joint, motor and tendon energy of the open-loop plant under zero torque, J (gravity potential −G·cos x1; tendon
/// potential ∫fT ds = k_T·((exp(b_T·s) − 1)/b_T − s) while taut).
fn energy_j(plant: &Plant, x: &State) -> f64 {
    let p = plant.params();
    let tendons = plant.tendons(x);
    let (k_t, b_t) = (p.tendon_stiffness_coeff_n, p.tendon_shape_coeff_per_m);
    let spring: f64 = tendons
        .stretch_m
        .iter()
        .filter(|&&s| s >= 0.0)
        .map(|&s| k_t * ((b_t * s).exp_m1() / b_t - s))
        .sum();
    0.5 * p.joint_inertia_kg_m2 * x[1] * x[1] + 0.5 * p.motor_inertia_kg_m2 * (x[3] * x[3] + x[5] * x[5])
        - plant.gravity_torque_nm() * x[0].cos()
        + spring
}

#[test]
fn joint_friction_dissipates_the_energy_of_a_free_swing_faster() {
    let swing = |effects: PlantEffects| {
        let plant = Plant::new(with_effects(effects)).unwrap();
        // Both tendons taut by 1 cm with the link at rest 0.3 rad from upright, the motors unpowered.
        let (x3, x5) = plant.motor_angles_for_stretch(PI, [0.01, 0.01]);
        let x0 = [PI + 0.3, 0.0, x3, 0.0, x5, 0.0];
        let states =
            simulate_open_loop(&plant, Integrator::Euler, x0, &[[0.0, 0.0]; 2000], 1e-3, false).unwrap();
        let ideal = Plant::new(PlantParams::default()).unwrap();
        (energy_j(&ideal, &x0), energy_j(&ideal, states.last().unwrap()))
    };
    let (start, ideal_end) = swing(PlantEffects::IDEAL);
    let (same_start, friction_end) = swing(PlantEffectsPreset::Friction.effects());
    assert_eq!(start, same_start);
    assert!(
        ideal_end < start,
        "the paper's damping dissipates: {ideal_end} < {start}"
    );
    assert!(
        friction_end < ideal_end - 1e-3,
        "friction dissipates more: {friction_end} J vs {ideal_end} J"
    );
}

#[test]
fn viscoelastic_tension_leads_the_elastic_tension_while_stretching() {
    let effects = PlantEffectsPreset::Viscoelastic.effects();
    let c = effects.viscoelasticity.damping_ns_per_m;
    let plant = Plant::new(with_effects(effects)).unwrap();
    let ideal = Plant::new(PlantParams::default()).unwrap();
    let (x3, x5) = ideal.motor_angles_for_stretch(PI, [0.02, 0.0]);
    let r_m = ideal.params().motor_moment_arm_m;
    for motor_velocity in [5.0, -5.0] {
        let x = [PI, 0.0, x3, motor_velocity, x5, 0.0];
        let (visco, elastic) = (plant.tendons(&x).tension_n[0], ideal.tendons(&x).tension_n[0]);
        let expected = c * r_m * motor_velocity;
        assert!(
            ((visco - elastic) - expected).abs() < 1e-9,
            "{visco} − {elastic} vs {expected}"
        );
        assert_eq!(visco > elastic, motor_velocity > 0.0);
    }
    // Shortening fast enough would make it push: the tension is clamped at 0.
    let x = [PI, 0.0, x3, -1e6, x5, 0.0];
    assert_eq!(plant.tendons(&x).tension_n[0], 0.0);
    // A slack tendon carries nothing however fast it stretches.
    let (slack3, _) = ideal.motor_angles_for_stretch(PI, [-0.001, 0.0]);
    assert_eq!(plant.tendons(&[PI, 0.0, slack3, 50.0, x5, 0.0]).tension_n[0], 0.0);
}

#[test]
fn backlash_gives_no_tendon_motion_for_motor_motion_within_the_play() {
    let effects = PlantEffectsPreset::Backlash.effects();
    let h = effects.backlash.play_rad;
    let mut plant = Plant::new(with_effects(effects)).unwrap();
    let (x3, x5) = plant.motor_angles_for_stretch(PI, [0.02, 0.02]);
    let x0 = [PI, 0.0, x3, 0.0, x5, 0.0];
    plant.start_effects(&x0, 0.0);
    let stretch0 = plant.tendons(&x0).stretch_m[0];
    let r_m = plant.params().motor_moment_arm_m;
    let at = |motor_rad: f64| [PI, 0.0, motor_rad, 0.0, x5, 0.0];
    let mut previous = x0;
    let mut move_to = |plant: &mut Plant, motor_rad: f64| {
        let x = at(motor_rad);
        plant.advance_effects(&previous, &x, 1e-3);
        previous = x;
        plant.tendons(&x).stretch_m[0]
    };
    // Within the band either way from the centre: the spool stands still.
    assert_eq!(move_to(&mut plant, x3 + 0.4 * h), stretch0);
    assert_eq!(move_to(&mut plant, x3 - 0.4 * h), stretch0);
    // Past the flank the spool follows, h/2 behind.
    let beyond = move_to(&mut plant, x3 + 1.5 * h);
    assert!((beyond - (stretch0 + r_m * h)).abs() < 1e-12, "{beyond}");
    // Back by less than the whole play: nothing moves; by more, it follows the other flank.
    assert_eq!(move_to(&mut plant, x3 + 0.6 * h), beyond);
    let back = move_to(&mut plant, x3 - h);
    assert!((back - (stretch0 - r_m * 0.5 * h)).abs() < 1e-12, "{back}");
    // The ideal plant follows the motor exactly.
    let ideal = Plant::new(PlantParams::default()).unwrap();
    assert!((ideal.tendons(&at(x3 + 0.4 * h)).stretch_m[0] - (stretch0 + r_m * 0.4 * h)).abs() < 1e-12);
}

#[test]
fn drift_changes_the_static_tension_by_the_documented_amount() {
    for shape in [DriftShape::Exponential, DriftShape::Linear] {
        let mut effects = PlantEffectsPreset::Drift.effects();
        effects.drift.shape = shape;
        let d = effects.drift;
        let mut plant = Plant::new(with_effects(effects)).unwrap();
        let p = *plant.params();
        let (x3, x5) = plant.motor_angles_for_stretch(PI, [0.01, 0.01]);
        let x = [PI, 0.0, x3, 0.0, x5, 0.0];
        plant.start_effects(&x, 0.0);
        let fresh = plant.tendons(&x).tension_n[0];
        let ideal = Plant::new(PlantParams::default()).unwrap().tendons(&x).tension_n[0];
        assert_eq!(fresh, ideal);
        // 300 s at rest, step by step.
        let dt = 1e-3;
        for _ in 0..300_000 {
            plant.advance_effects(&x, &x, dt);
        }
        let t = plant.effect_state().unwrap().clock_s();
        assert!((t - 300.0).abs() < 1e-6, "{t}");
        let phi = match shape {
            DriftShape::Exponential => 1.0 - (-300.0 / d.time_constant_s).exp(),
            DriftShape::Linear => 300.0 / d.time_constant_s,
        };
        let s = 0.01 - d.slack_creep_m * phi;
        let k_t = p.tendon_stiffness_coeff_n * (1.0 + d.stiffness_change * phi);
        let expected = k_t * (p.tendon_shape_coeff_per_m * s).exp_m1();
        let drifted = plant.tendons(&x).tension_n[0];
        assert!(
            (drifted - expected).abs() < 1e-6 * expected,
            "{shape:?}: {drifted} vs {expected}"
        );
        // At this light load 1 mm more slack outweighs 5 % more k_T: the tendon carries less.
        assert!(drifted < fresh, "{drifted} < {fresh}");
    }
}

#[test]
fn every_preset_parses_from_its_name_and_babbles() {
    for preset in PlantEffectsPreset::ALL {
        let effects: PlantEffects = preset.name().parse().unwrap();
        assert_eq!(effects, preset.effects());
        assert_eq!(effects.label(), preset.name());
        effects.validate().unwrap();
        let run = babble(&BabblingConfig {
            duration_s: 2.0,
            seed: 1,
            plant: with_effects(effects),
            ..BabblingConfig::default()
        })
        .unwrap();
        let ideal = babble(&BabblingConfig {
            duration_s: 2.0,
            seed: 1,
            ..BabblingConfig::default()
        })
        .unwrap();
        let same = run.recording.joint_angle_rad() == ideal.recording.joint_angle_rad();
        assert_eq!(same, preset == PlantEffectsPreset::Ideal, "{preset}");
    }
}

#[test]
fn every_preset_runs_the_test_movements_under_the_nominal_controller() {
    for preset in PlantEffectsPreset::ALL {
        for movement in Movement::ALL {
            let run = simulate_movement(&MovementConfig {
                plant: with_effects(preset.effects()),
                ..MovementConfig::main(movement, 0)
            })
            .unwrap_or_else(|e| panic!("{preset} {movement:?}: {e}"));
            // The controller knows only the nominal plant: the effects cost tracking (docs/plant-effects.md), but
            // the link stays within a turn of the reference.
            assert!(
                run.max_angle_error_rad < 1.0,
                "{preset} {movement:?}: {}",
                run.max_angle_error_rad
            );
            let scored = run.simulated_samples - run.trimmed_samples;
            assert!(run.excluded_out_of_bounds < scored / 2, "{preset} {movement:?}");
        }
    }
}

#[test]
fn key_values_change_a_preset_and_bad_values_name_the_field() {
    let effects: PlantEffects = "all,friction.coulomb_nm=0.05,drift.shape=linear".parse().unwrap();
    assert_eq!(effects.friction.coulomb_nm, 0.05);
    assert_eq!(effects.drift.shape, DriftShape::Linear);
    assert_eq!(effects.backlash, PlantEffectsPreset::All.effects().backlash);
    assert_eq!(effects.label(), "custom");
    let only: PlantEffects = "backlash.play_rad=0.01".parse().unwrap();
    assert_eq!(only.backlash.play_rad, 0.01);
    assert_eq!(only.friction, PlantEffects::IDEAL.friction);

    // Display is the text that reads back to the same values.
    assert_eq!(effects.to_string().parse::<PlantEffects>().unwrap(), effects);
    assert_eq!(only.to_string(), "ideal,backlash.play_rad=0.01");
    assert_eq!(PlantEffectsPreset::All.effects().to_string(), "all");
    let odd: PlantEffects = "drift.slack_creep_m=0.000123456789,friction.smoothing_rad_per_s=0.07"
        .parse()
        .unwrap();
    assert_eq!(odd.to_string().parse::<PlantEffects>().unwrap(), odd);

    let message = |text: &str| text.parse::<PlantEffects>().unwrap_err().to_string();
    let negative = message("friction,friction.coulomb_nm=-1");
    assert!(
        negative.contains("friction.coulomb_nm") && negative.contains("-1"),
        "{negative}"
    );
    let nan = message("viscoelasticity.damping_ns_per_m=NaN");
    assert!(nan.contains("viscoelasticity.damping_ns_per_m"), "{nan}");
    let word = message("drift,drift.time_constant_s=soon");
    assert!(
        word.contains("drift.time_constant_s") && word.contains("soon"),
        "{word}"
    );
    let shape = message("drift.shape=sideways");
    assert!(shape.contains("exponential|linear"), "{shape}");
    assert!(message("backlash.width=1").contains("backlash.play_rad"));
    assert!(message("sticky").contains("ideal|friction|viscoelastic|backlash|drift|all"));
    let softening = message("drift.stiffness_change=-1");
    assert!(softening.contains("drift.stiffness_change"), "{softening}");

    // Validated against the plant too: an ω_s too small for Euler at 1 ms.
    let stiff = with_effects("friction,friction.smoothing_rad_per_s=1e-5".parse().unwrap());
    match Plant::new(stiff) {
        Err(SimError::InvalidParameter { name, .. }) => assert_eq!(name, "friction.smoothing_rad_per_s"),
        other => panic!("{other:?}"),
    }
}

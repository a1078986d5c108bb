//! The physics of SPEC §1: tension law, joint stiffness, presets, equilibrium, initial states, validation.

use core::f64::consts::PI;

use host_sim::integrate::{apply_hard_stop, simulate_open_loop};
use host_sim::{Integrator, MotorDampingPreset, Plant, PlantParams, SimError, TendonPreset};

fn plant() -> Plant {
    Plant::new(PlantParams::default()).unwrap()
}

/// State with both tendons stretched by `s` m and the joint at `x1`.
fn stretched(plant: &Plant, x1: f64, s: f64) -> [f64; 6] {
    let (x3, x5) = plant.motor_angles_for_stretch(x1, [s, s]);
    [x1, 0.0, x3, 0.0, x5, 0.0]
}

#[test]
fn joint_stiffness_20_means_100_n_per_tendon_and_50_means_400_n() {
    // SPEC §1.3: S = 20 ⇒ fT = 100 N, τ = 2 N·m; S = 50 ⇒ fT = 400 N, τ = 8 N·m.
    let p = plant();
    for (stiffness, tension, torque) in [(20.0, 100.0, 2.0), (50.0, 400.0, 8.0)] {
        let x = p.static_tracking_state(PI, stiffness).unwrap();
        let t = p.tendons(&x);
        assert!((p.joint_stiffness_nm_per_rad(&t) - stiffness).abs() < 1e-9);
        for i in 0..2 {
            assert!(
                (t.tension_n[i] - tension).abs() < 1e-9,
                "tension {} for S = {stiffness}",
                t.tension_n[i]
            );
            assert!((0.02 * t.tension_n[i] - torque).abs() < 1e-11);
        }
    }
}

#[test]
fn tension_law_is_exponential_when_stretched_and_zero_when_slack() {
    let p = plant();
    assert_eq!(p.tendon_tension_n(0.0), 0.0);
    assert_eq!(p.tendon_tension_n(-0.01), 0.0);
    // k_T (exp(b_T s) − 1) with k_T = 100 N, b_T = 20 /m.
    assert!((p.tendon_tension_n(0.05) - 100.0 * (1.0f64.exp() - 1.0)).abs() < 1e-12);
    assert!((p.tendon_tension_n(6.0f64.ln() / 20.0) - 500.0).abs() < 1e-9);
    assert!((p.stretch_for_tension_m(500.0) - 6.0f64.ln() / 20.0).abs() < 1e-15);
}

#[test]
fn tendon_stretch_follows_the_moment_arms() {
    let p = plant();
    let x = [PI, 0.0, 10.0, 0.0, -7.0, 0.0];
    let s = p.tendon_stretch_m(&x);
    assert!((s[0] - (0.02 * 10.0 - 0.05 * PI)).abs() < 1e-15);
    assert!((s[1] - (0.02 * -7.0 + 0.05 * PI)).abs() < 1e-15);
}

#[test]
fn zero_stretch_stiffness_is_10_for_every_preset_and_slack_tendons_add_nothing() {
    for tendon in TendonPreset::ALL {
        let params = PlantParams::with_presets(tendon, MotorDampingPreset::Nominal);
        assert!((params.zero_stretch_joint_stiffness_nm_per_rad() - 10.0).abs() < 1e-12);
        let p = Plant::new(params).unwrap();
        let t = p.tendons(&stretched(&p, PI, 0.0));
        assert!((p.joint_stiffness_nm_per_rad(&t) - 10.0).abs() < 1e-12);
        let slack = p.tendons(&stretched(&p, PI, -0.001));
        assert_eq!(p.joint_stiffness_nm_per_rad(&slack), 0.0);
        assert_eq!(slack.exp_factor, [0.0, 0.0]);
    }
}

#[test]
fn presets_have_the_spec_values_and_labels() {
    let medium = PlantParams::with_presets(TendonPreset::Medium, MotorDampingPreset::Half);
    assert_eq!(medium.tendon_stiffness_coeff_n, 2000.0 / 60.0);
    assert_eq!(medium.tendon_shape_coeff_per_m, 60.0);
    assert_eq!(medium.motor_damping_nms_per_rad, 0.00231);
    assert_eq!(medium.preset_name(), "medium/0.5x");
    let very_high = PlantParams::with_presets(TendonPreset::VeryHigh, MotorDampingPreset::Double);
    assert_eq!(
        (
            very_high.tendon_stiffness_coeff_n,
            very_high.tendon_shape_coeff_per_m
        ),
        (2.0, 1000.0)
    );
    assert_eq!(very_high.motor_damping_nms_per_rad, 0.00924);
    assert_eq!(PlantParams::default().preset_name(), "low/1x");
    assert_eq!(
        PlantParams::with_presets(TendonPreset::High, MotorDampingPreset::Nominal).preset_name(),
        "high/1x"
    );
    let custom = PlantParams {
        joint_inertia_kg_m2: 0.02,
        ..PlantParams::default()
    };
    assert_eq!(custom.preset_name(), "custom");
    assert_eq!(TendonPreset::from_name("very-high"), Some(TendonPreset::VeryHigh));
    assert_eq!(
        MotorDampingPreset::from_name("2x"),
        Some(MotorDampingPreset::Double)
    );
}

#[test]
fn upright_with_equal_tensions_is_a_static_equilibrium() {
    let p = plant();
    for s in [0.0, 0.02, 0.05] {
        let x = stretched(&p, PI, s);
        let t = p.tendons(&x);
        assert!((t.tension_n[0] - t.tension_n[1]).abs() <= 1e-12 * t.tension_n[0].max(1.0));
        let u = [0.02 * t.tension_n[0], 0.02 * t.tension_n[1]];
        let d = p.derivative(&x, u);
        for (i, v) in d.iter().enumerate() {
            assert!(v.abs() < 1e-9, "component {i} = {v} at stretch {s}");
        }
    }
}

#[test]
fn gravity_pushes_the_link_away_from_upright_and_tendon_1_pulls_it_up() {
    let p = plant();
    let x = stretched(&p, PI + 0.1, 0.0);
    let a = p.derivative(&x, [0.0; 2])[1];
    // x2' = −m g L_cm sin(x1)/I_j = 0.541·9.81·0.085·sin(0.1)/0.0115.
    assert!((a - 0.541 * 9.81 * 0.085 * 0.1f64.sin() / 1.15e-2).abs() < 1e-9);
    let mut pulled = stretched(&p, PI, 0.0);
    pulled[2] += 1.0; // stretch tendon 1 only
    assert!(p.derivative(&pulled, [0.0; 2])[1] > 0.0);
    assert!(
        p.derivative(&pulled, [0.0; 2])[3] < 0.0,
        "the tendon pulls motor 1 back"
    );
}

#[test]
fn initial_states_match_spec_1_6() {
    let p = plant();
    // Babbling with u(0) = 0 starts at zero stretch: x3 = r_j π / r_m = 7.853982.
    let x = p.static_motor_state(PI, [0.0, 0.0]);
    assert!((x[2] - 7.853982).abs() < 1e-6 && (x[4] + 7.853982).abs() < 1e-6);
    // Tracking from S0 = 20: X0 = [π, 0, 9.586850, 0, −6.121114, 0].
    let x = p.static_tracking_state(PI, 20.0).unwrap();
    assert!((x[2] - 9.586850).abs() < 1e-6 && (x[4] + 6.121114).abs() < 1e-6);
    // Very-high plant from S0 = 150: x3 = 7.853982 + ln(15)/20.
    let vh = Plant::new(PlantParams::with_presets(
        TendonPreset::VeryHigh,
        MotorDampingPreset::Nominal,
    ))
    .unwrap();
    let x = vh.static_tracking_state(PI, 150.0).unwrap();
    assert!((x[2] - (PI * 0.05 / 0.02 + 15.0f64.ln() / 20.0)).abs() < 1e-9);
    // Off upright, the tensions balance gravity.
    let x = p.static_tracking_state(PI + 0.3, 30.0).unwrap();
    let d = p.derivative(
        &x,
        [
            0.02 * p.tendons(&x).tension_n[0],
            0.02 * p.tendons(&x).tension_n[1],
        ],
    );
    assert!(d.iter().all(|v| v.abs() < 1e-9), "{d:?}");
    assert!(matches!(
        p.static_tracking_state(PI, 9.0),
        Err(SimError::InvalidParameter { .. })
    ));
}

#[test]
fn each_invalid_parameter_is_rejected_by_name() {
    type Breaker = fn(&mut PlantParams);
    let cases: [(&str, Breaker); 8] = [
        ("joint_inertia_kg_m2", |p| p.joint_inertia_kg_m2 = 0.0),
        ("joint_inertia_kg_m2", |p| p.joint_inertia_kg_m2 = -1.0),
        ("motor_inertia_kg_m2", |p| p.motor_inertia_kg_m2 = f64::NAN),
        ("dt_s", |p| p.dt_s = 0.0),
        ("dt_s", |p| p.dt_s = f64::NAN),
        ("tendon_stiffness_coeff_n", |p| {
            p.tendon_stiffness_coeff_n = -100.0
        }),
        ("motor_damping_nms_per_rad", |p| {
            p.motor_damping_nms_per_rad = f64::INFINITY
        }),
        ("joint_angle_upper_bound_rad", |p| {
            p.joint_angle_upper_bound_rad = 1.0
        }),
    ];
    for (name, break_it) in cases {
        let mut params = PlantParams::default();
        break_it(&mut params);
        match Plant::new(params) {
            Err(e @ SimError::InvalidParameter { name: got, .. }) => {
                assert_eq!(got, name);
                assert!(e.to_string().contains(name));
            }
            other => panic!("{name}: expected InvalidParameter, got {other:?}"),
        }
    }
    assert!(PlantParams::default().validate().is_ok());
}

#[test]
fn hard_stop_rule_clips_and_sets_the_clipped_displacement_velocity() {
    let (lb, ub, dt) = (PI / 2.0, 3.0 * PI / 2.0, 0.001);
    // Impact at the upper stop: x1 = UB, x2 = (UB − x1_old)/dt.
    let mut next = [ub + 0.002, 3.0, 1.0, 2.0, 3.0, 4.0];
    apply_hard_stop(&mut next, ub - 0.001, lb, ub, dt);
    assert_eq!(next[0], ub);
    assert!((next[1] - 1.0).abs() < 1e-9);
    assert_eq!(&next[2..], &[1.0, 2.0, 3.0, 4.0], "motors untouched");
    // Lower stop, moving away (x2 > 0): only the angle is clipped.
    let mut next = [lb - 0.001, 0.5, 0.0, 0.0, 0.0, 0.0];
    apply_hard_stop(&mut next, lb, lb, ub, dt);
    assert_eq!((next[0], next[1]), (lb, 0.5));
    // Inside the range: nothing changes.
    let mut next = [PI, -2.0, 0.0, 0.0, 0.0, 0.0];
    apply_hard_stop(&mut next, PI, lb, ub, dt);
    assert_eq!((next[0], next[1]), (PI, -2.0));
}

#[test]
fn hard_stop_keeps_angle_within_bounds_and_pins_the_link_with_zero_velocity() {
    let p = plant();
    let (lb, ub, dt) = (PI / 2.0, 3.0 * PI / 2.0, 0.001);
    // Motor 1 pulls hard, motor 2 is idle: the link swings into the upper stop and stays there.
    let inputs = vec![[8.0, 0.0]; 2000];
    let x0 = p.static_motor_state(PI, [0.0, 0.0]);
    let states = simulate_open_loop(&p, Integrator::Euler, x0, &inputs, dt, true).unwrap();
    assert!(states.iter().all(|x| (lb..=ub).contains(&x[0])));
    let impact = states
        .iter()
        .position(|x| x[0] == ub)
        .expect("reaches the upper stop");
    let x_old = states[impact - 1][0];
    assert!(
        (states[impact][1] - (ub - x_old) / dt).abs() < 1e-9,
        "impact velocity = clipped displacement / dt"
    );
    assert!(states[impact][1] > 0.0);
    assert_eq!(states[impact + 1][0], ub);
    assert_eq!(
        states[impact + 1][1],
        0.0,
        "exactly zero on the step after impact"
    );
    // Without hard stops the same input leaves the range.
    let free = simulate_open_loop(&p, Integrator::Euler, x0, &inputs, dt, false).unwrap();
    assert!(free.iter().any(|x| x[0] > ub));
}

#[test]
fn rk4_and_euler_agree_on_a_smooth_open_loop_run() {
    let p = plant();
    let x0 = p.static_tracking_state(PI, 30.0).unwrap();
    let t = p.tendons(&x0);
    let inputs = vec![[0.02 * t.tension_n[0] + 0.05, 0.02 * t.tension_n[1]]; 200];
    let euler = simulate_open_loop(&p, Integrator::Euler, x0, &inputs, 1e-4, false).unwrap();
    let rk4 = simulate_open_loop(&p, Integrator::Rk4, x0, &inputs, 1e-4, false).unwrap();
    let (e, r) = (euler.last().unwrap(), rk4.last().unwrap());
    assert!(r[0] - PI > 1e-4, "tendon 1 pulls the joint up");
    assert!(
        ((e[0] - PI) / (r[0] - PI) - 1.0).abs() < 0.05,
        "euler {} rk4 {}",
        e[0],
        r[0]
    );
}

#[test]
fn a_blown_up_state_is_an_error_naming_the_step() {
    let p = plant();
    // A huge torque drives the motor (and the exponential tension) to overflow.
    let x0 = p.static_motor_state(PI, [0.0, 0.0]);
    let err = simulate_open_loop(&p, Integrator::Euler, x0, &vec![[1e6, 0.0]; 100], 0.001, true).unwrap_err();
    match err {
        SimError::NonFiniteState { step, time_s, .. } => {
            assert!(step > 0 && step <= 100);
            assert!((time_s - step as f64 * 0.001).abs() < 1e-12);
        }
        other => panic!("expected NonFiniteState, got {other:?}"),
    }
}

//! The co-contraction split (`split_tensions`) and the joint-torque laws, as properties over random plants,
//! torques, stiffnesses and floors.

use insideout_control::{
    split_tensions, JointState, JointTorqueLaw, MotorReadings, PlantConstants, Reference, TendonLoopGains,
    PAPER_PLANT,
};
use proptest::prelude::*;

/// The paper's plant with the tendon geometry and law drawn at random.
fn plant_strategy() -> impl Strategy<Value = PlantConstants<f64>> {
    (0.01f64..0.1, 1.0f64..200.0, 5.0f64..1000.0).prop_map(|(rj, kt, bt)| PlantConstants {
        joint_moment_arm_m: rj,
        tendon_stiffness_coeff_n: kt,
        tendon_shape_coeff_per_m: bt,
        ..PAPER_PLANT
    })
}

/// The joint stiffness of two tendon tensions, S = r_j²·b_T·(fT1 + fT2 + 2·k_T) (SPEC §1.3: S =
/// r_j²·k_T·b_T·(E1
/// + E2), E = fT/k_T + 1), written out here.
fn stiffness_of(plant: &PlantConstants<f64>, tensions: [f64; 2]) -> f64 {
    let rj = plant.joint_moment_arm_m;
    rj * rj
        * plant.tendon_shape_coeff_per_m
        * (tensions[0] + tensions[1] + 2.0 * plant.tendon_stiffness_coeff_n)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn the_split_gives_the_torque_keeps_the_floor_and_the_stiffness(
        plant in plant_strategy(),
        torque in -20.0f64..20.0,
        // From below the zero-stretch stiffness (a negative tension sum: the floor binds) to far above.
        stiffness_per_zero_stretch in 0.2f64..30.0,
        min_tension in 0.0f64..80.0,
    ) {
        let rj = plant.joint_moment_arm_m;
        let zero_stretch = 2.0 * rj * rj * plant.tendon_stiffness_coeff_n * plant.tendon_shape_coeff_per_m;
        let stiffness = stiffness_per_zero_stretch * zero_stretch;
        let t = split_tensions(&plant, torque, stiffness, min_tension);
        let scale = t[0].abs() + t[1].abs() + plant.tendon_stiffness_coeff_n + 1.0;
        // The net torque, to rounding.
        let difference = torque / rj;
        prop_assert!(
            (t[0] - t[1] - difference).abs() <= 1e-12 * scale.max(difference.abs()),
            "fT1 − fT2 = {} vs τ/r_j = {difference} ({t:?})", t[0] - t[1]
        );
        // The floor, exactly.
        let lowest = t[0].min(t[1]);
        prop_assert!(
            lowest >= min_tension,
            "lowest {lowest} < floor {min_tension} ({t:?})"
        );
        // The unconstrained split (both at half the sum ± half the difference) from the stiffness alone.
        let sum = stiffness / (rj * rj * plant.tendon_shape_coeff_per_m)
            - 2.0 * plant.tendon_stiffness_coeff_n;
        let free_lowest = 0.5 * (sum - difference.abs());
        let achieved = stiffness_of(&plant, t);
        if free_lowest > min_tension + 1e-9 * scale {
            // Not binding: the reference stiffness, and the tensions are the free split.
            prop_assert!(
                (achieved - stiffness).abs() <= 1e-11 * stiffness,
                "stiffness {achieved} vs reference {stiffness} ({t:?})"
            );
            prop_assert!((t[0] + t[1] - sum).abs() <= 1e-11 * scale);
        } else if free_lowest < min_tension - 1e-9 * scale {
            // Binding: the lower tendon sits on the floor and the stiffness is raised, never lowered.
            prop_assert!(
                (lowest - min_tension).abs() <= 1e-12 * scale,
                "lowest {lowest} vs floor {min_tension} ({t:?})"
            );
            prop_assert!(achieved > stiffness * (1.0 - 1e-12), "stiffness {achieved} below {stiffness}");
        }
        // The tendon that pulls the joint positive (fT1, SPEC §1.4) carries the larger tension for a positive
        // torque.
        if difference.abs() > 1e-9 * scale {
            prop_assert_eq!(t[0] > t[1], torque > 0.0);
        }
    }

    #[test]
    fn the_split_in_f32_is_the_f64_split(
        torque in -5.0f64..5.0,
        stiffness in 5.0f64..120.0,
        min_tension in 0.0f64..50.0,
    ) {
        let single =
            split_tensions(&PAPER_PLANT.to::<f32>(), torque as f32, stiffness as f32, min_tension as f32);
        let double = split_tensions(&PAPER_PLANT, torque, stiffness, min_tension);
        for i in 0..2 {
            prop_assert!(
                (f64::from(single[i]) - double[i]).abs() <= 1e-5 * (double[i].abs() + 100.0),
                "tendon {}: {} vs {}", i + 1, single[i], double[i]
            );
        }
    }

    /// τ_i = r_m·fT_i,d + b_m·ẋ_m,i + k·(fT_i,d − fT_i) − d·ṡ_i, the stretch rates ṡ1 = r_m·x4 − r_j·x̂2,
    /// ṡ2 = r_m·x6 + r_j·x̂2.
    #[test]
    fn the_tension_loops_are_the_documented_law(
        gain in 0.0f64..0.1,
        damping in 0.0f64..2.0,
        desired in [0.0f64..300.0, 0.0f64..300.0],
        read in [0.0f64..300.0, 0.0f64..300.0],
        motor_velocity in [-20.0f64..20.0, -20.0f64..20.0],
        joint_velocity in -5.0f64..5.0,
    ) {
        let plant = PAPER_PLANT;
        let loops = TendonLoopGains {
            tension_gain_nm_per_n: gain,
            stretch_damping_nms_per_m: damping,
            min_tension_n: 20.0,
        };
        let motors = MotorReadings { angle_rad: [9.6, -6.1], velocity_rad_per_s: motor_velocity };
        let torque = loops.motor_torques_nm(&plant, desired, read, &motors, joint_velocity);
        let (rj, rm) = (plant.joint_moment_arm_m, plant.motor_moment_arm_m);
        let bm = plant.motor_damping_nms_per_rad;
        let stretch_rate = [
            rm * motor_velocity[0] - rj * joint_velocity,
            rm * motor_velocity[1] + rj * joint_velocity,
        ];
        for i in 0..2 {
            let want = rm * desired[i] + bm * motor_velocity[i] + gain * (desired[i] - read[i])
                - damping * stretch_rate[i];
            prop_assert!(
                (torque[i] - want).abs() <= 1e-12 * (want.abs() + 10.0),
                "motor {}: {} vs {want}", i + 1, torque[i]
            );
        }
        // At rest on its tension the motor carries the tendon's static load, whatever the gains.
        let still = MotorReadings { angle_rad: [9.6, -6.1], velocity_rad_per_s: [0.0; 2] };
        let held = loops.motor_torques_nm(&plant, desired, desired, &still, 0.0);
        for i in 0..2 {
            prop_assert!((held[i] - rm * desired[i]).abs() <= 1e-12 * (rm * desired[i] + 1.0));
        }
    }

    /// Inside its boundary layer the sliding-mode law is the PD of kp = λ·k/φ, kd = λ + k/φ; outside, its
    /// correction is λ·ė ± k.
    #[test]
    fn sliding_mode_is_a_pd_inside_its_layer_and_bounded_outside(
        lambda in 1.0f64..50.0,
        gain in 10.0f64..300.0,
        boundary in 0.5f64..10.0,
        angle in 2.5f64..3.8,
        velocity in -3.0f64..3.0,
        error in -0.3f64..0.3,
        error_rate in -5.0f64..5.0,
        acceleration in -20.0f64..20.0,
    ) {
        let plant = PAPER_PLANT;
        let joint = JointState { angle_rad: angle, velocity_rad_per_s: velocity };
        let r = Reference {
            angle_rad: [angle + error, velocity + error_rate, acceleration, 0.0, 0.0],
            stiffness_nm_per_rad: [30.0, 0.0, 0.0],
        };
        let sliding = JointTorqueLaw::SlidingMode {
            lambda_per_s: lambda,
            gain_rad_per_s2: gain,
            boundary_rad_per_s: boundary,
        };
        let tau = sliding.joint_torque_nm(&plant, joint, &r);
        let base = plant.gravity_torque_nm * angle.sin() + plant.joint_damping_nms_per_rad * velocity;
        let sigma = error_rate + lambda * error;
        let correction = if sigma.abs() <= boundary {
            let pd = JointTorqueLaw::Pd {
                kp_per_s2: lambda * gain / boundary,
                kd_per_s: lambda + gain / boundary,
            };
            let pd_tau = pd.joint_torque_nm(&plant, joint, &r);
            prop_assert!((tau - pd_tau).abs() <= 1e-9 * (tau.abs() + 1.0), "{tau} vs PD {pd_tau}");
            gain * sigma / boundary
        } else {
            gain * sigma.signum()
        };
        let want = plant.joint_inertia_kg_m2 * (acceleration + lambda * error_rate + correction) + base;
        prop_assert!((tau - want).abs() <= 1e-9 * (want.abs() + 1.0), "{tau} vs {want}");
    }
}

#[test]
fn pd_at_the_reference_is_gravity_damping_and_the_reference_acceleration() {
    let plant = PAPER_PLANT;
    let pd = JointTorqueLaw::Pd {
        kp_per_s2: 400.0,
        kd_per_s: 40.0,
    };
    let joint = JointState {
        angle_rad: 2.7,
        velocity_rad_per_s: 1.25,
    };
    let at = |angle: f64, velocity: f64, acceleration: f64| Reference {
        angle_rad: [angle, velocity, acceleration, 0.0, 0.0],
        stiffness_nm_per_rad: [30.0, 0.0, 0.0],
    };
    let hold = plant.gravity_torque_nm * 2.7f64.sin() + plant.joint_damping_nms_per_rad * 1.25;
    let tau = pd.joint_torque_nm(&plant, joint, &at(2.7, 1.25, 3.0));
    assert!(
        (tau - (hold + plant.joint_inertia_kg_m2 * 3.0)).abs() < 1e-12,
        "{tau}"
    );
    // 0.01 rad and 0.1 rad/s behind: I_j·(400·0.01 + 40·0.1) more.
    let tau = pd.joint_torque_nm(&plant, joint, &at(2.71, 1.35, 0.0));
    assert!(
        (tau - (hold + plant.joint_inertia_kg_m2 * 8.0)).abs() < 1e-12,
        "{tau}"
    );
}

/// The documented guarantee taken literally: neither tension below the floor. With the paper's plant at the
/// zero-stretch stiffness (10 N·m/rad: a tension sum of 0), τ_j = −1.998 N·m and a 20 N floor, the free split
/// is [−19.98, 19.98] N and the raise `min − lowest` = 39.98 rounds so that `lowest + raise` would be
/// 19.999999999999996 N: the lower tension is set to the floor itself.
#[test]
fn the_floor_holds_exactly() {
    let t = split_tensions(&PAPER_PLANT, -1.998, 10.0, 20.0);
    assert!(t[0].min(t[1]) >= 20.0, "{t:?}");
    assert!(t[1] > t[0], "{t:?}");
}

//! What a controller knows of the plant (SPEC §1.1, §1.3): the joint, the motors and the tension law, in the
//! controller's float type.

use crate::Real;

/// The plant's constants as a controller uses them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantConstants<F> {
    /// I_j, kg·m².
    pub joint_inertia_kg_m2: F,
    /// b_j, N·m·s/rad.
    pub joint_damping_nms_per_rad: F,
    /// G = m_j·g·L_cm, N·m: gravity's torque on the link at x1 = π/2 (SPEC §1.4).
    pub gravity_torque_nm: F,
    /// r_j, m.
    pub joint_moment_arm_m: F,
    /// J_m, kg·m² (both motors).
    pub motor_inertia_kg_m2: F,
    /// b_m, N·m·s/rad (both motors).
    pub motor_damping_nms_per_rad: F,
    /// r_m, m (both motors).
    pub motor_moment_arm_m: F,
    /// k_T, N (tension law fT = k_T·(e^(b_T·s) − 1), SPEC §1.3).
    pub tendon_stiffness_coeff_n: F,
    /// b_T, 1/m.
    pub tendon_shape_coeff_per_m: F,
    /// The control period, s.
    pub dt_s: F,
}

/// The paper's plant in f64 (SPEC §1.1: low tendon stiffness, nominal motor damping, 1 kHz), G as m_j·g·L_cm
/// evaluated left to right as the simulator does.
pub const PAPER_PLANT: PlantConstants<f64> = PlantConstants {
    joint_inertia_kg_m2: 1.15e-2,
    joint_damping_nms_per_rad: 1.0e-4,
    gravity_torque_nm: 0.541 * 9.81 * 0.085,
    joint_moment_arm_m: 0.05,
    motor_inertia_kg_m2: 6.6e-5,
    motor_damping_nms_per_rad: 0.00462,
    motor_moment_arm_m: 0.02,
    tendon_stiffness_coeff_n: 100.0,
    tendon_shape_coeff_per_m: 20.0,
    dt_s: 0.001,
};

impl PlantConstants<f64> {
    /// These constants in `F` (each rounded once).
    pub fn to<F: Real>(&self) -> PlantConstants<F> {
        PlantConstants {
            joint_inertia_kg_m2: F::of(self.joint_inertia_kg_m2),
            joint_damping_nms_per_rad: F::of(self.joint_damping_nms_per_rad),
            gravity_torque_nm: F::of(self.gravity_torque_nm),
            joint_moment_arm_m: F::of(self.joint_moment_arm_m),
            motor_inertia_kg_m2: F::of(self.motor_inertia_kg_m2),
            motor_damping_nms_per_rad: F::of(self.motor_damping_nms_per_rad),
            motor_moment_arm_m: F::of(self.motor_moment_arm_m),
            tendon_stiffness_coeff_n: F::of(self.tendon_stiffness_coeff_n),
            tendon_shape_coeff_per_m: F::of(self.tendon_shape_coeff_per_m),
            dt_s: F::of(self.dt_s),
        }
    }
}

impl<F: Real> PlantConstants<F> {
    /// Whether every constant is positive and finite (joint damping may be 0).
    pub fn is_valid(&self) -> bool {
        let positive = |v: F| v.is_finite() && v > F::ZERO;
        positive(self.joint_inertia_kg_m2)
            && self.joint_damping_nms_per_rad.is_finite()
            && self.joint_damping_nms_per_rad >= F::ZERO
            && self.gravity_torque_nm.is_finite()
            && positive(self.joint_moment_arm_m)
            && positive(self.motor_inertia_kg_m2)
            && self.motor_damping_nms_per_rad.is_finite()
            && self.motor_damping_nms_per_rad >= F::ZERO
            && positive(self.motor_moment_arm_m)
            && positive(self.tendon_stiffness_coeff_n)
            && positive(self.tendon_shape_coeff_per_m)
            && positive(self.dt_s)
    }

    /// r_j²·k_T·b_T, the joint stiffness per unit of E1 + E2 (S = r_j²·k_T·b_T·(E1 + E2), SPEC §1.3).
    pub fn stiffness_per_exp_factor(&self) -> F {
        self.joint_moment_arm_m
            * self.joint_moment_arm_m
            * self.tendon_stiffness_coeff_n
            * self.tendon_shape_coeff_per_m
    }

    /// fT1 + fT2 (N) of a joint stiffness `stiffness_nm_per_rad` with both tendons taut:
    /// k_T·(S/(r_j²·k_T·b_T) − 2).
    pub fn tension_sum_for_stiffness_n(&self, stiffness_nm_per_rad: F) -> F {
        let two = F::ONE + F::ONE;
        self.tendon_stiffness_coeff_n * (stiffness_nm_per_rad / self.stiffness_per_exp_factor() - two)
    }

    /// E = fT/k_T + 1 of a tension reading (the tension law solved for e^(b_T·s)); 0 for a slack reading (≤ 0).
    pub fn exp_factor_of_tension(&self, tension_n: F) -> F {
        if tension_n > F::ZERO {
            tension_n / self.tendon_stiffness_coeff_n + F::ONE
        } else {
            F::ZERO
        }
    }

    /// The tendon tensions (N) of the tension law at joint angle `joint_angle_rad` and motor angles
    /// `motor_angle_rad` (s1 = r_m·x3 − r_j·x1, s2 = r_m·x5 + r_j·x1; a slack tendon carries 0).
    pub fn model_tensions_n(&self, joint_angle_rad: F, motor_angle_rad: [F; 2]) -> [F; 2] {
        let (rj, rm) = (self.joint_moment_arm_m, self.motor_moment_arm_m);
        let stretch = [
            rm * motor_angle_rad[0] - rj * joint_angle_rad,
            rm * motor_angle_rad[1] + rj * joint_angle_rad,
        ];
        stretch.map(|s| {
            if s >= F::ZERO {
                self.tendon_stiffness_coeff_n * ((self.tendon_shape_coeff_per_m * s).exp() - F::ONE)
            } else {
                F::ZERO
            }
        })
    }
}

//! Joint-torque control over two tendons, as a practitioner writes it on a joint-angle estimate: an outer law asks
//! for a joint torque ([`JointTorqueLaw`]: PD or sliding mode, with gravity compensation and the reference's
//! acceleration fed forward), the torque and the reference stiffness are split into two tendon tensions
//! ([`split_tensions`]), and each motor tracks its tendon's tension ([`TendonLoopGains`]).

use crate::{JointState, MotorReadings, PlantConstants, Real, Reference};

/// The outer law: the joint torque τ_j (N·m) asked of the tendons.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JointTorqueLaw<F> {
    /// Computed-torque PD: τ_j = I_j·(x1d'' + kd·ė + kp·e) + G·sin x̂1 + b_j·x̂2, e = x1d − x̂1.
    Pd {
        /// kp, s⁻².
        kp_per_s2: F,
        /// kd, s⁻¹.
        kd_per_s: F,
    },
    /// Sliding mode with a boundary layer: σ = ė + λ·e, τ_j = I_j·(x1d'' + λ·ė + k·sat(σ/φ)) + G·sin x̂1 + b_j·x̂2.
    /// Inside the layer it is a PD of kp = λ·k/φ, kd = λ + k/φ; outside, the correction is bounded by k.
    SlidingMode {
        /// λ, s⁻¹: the sliding surface's decay rate.
        lambda_per_s: F,
        /// k, rad/s²: the switching gain (the largest correcting acceleration).
        gain_rad_per_s2: F,
        /// φ, rad/s: the boundary layer's half-width.
        boundary_rad_per_s: F,
    },
}

impl<F: Real> JointTorqueLaw<F> {
    /// τ_j (N·m) at the fed-back joint state for the reference `r`.
    pub fn joint_torque_nm(&self, plant: &PlantConstants<F>, joint: JointState<F>, r: &Reference<F>) -> F {
        let e = r.angle_rad[0] - joint.angle_rad;
        let e_dot = r.angle_rad[1] - joint.velocity_rad_per_s;
        let correction = match *self {
            JointTorqueLaw::Pd { kp_per_s2, kd_per_s } => kd_per_s * e_dot + kp_per_s2 * e,
            JointTorqueLaw::SlidingMode {
                lambda_per_s,
                gain_rad_per_s2,
                boundary_rad_per_s,
            } => {
                let sigma = e_dot + lambda_per_s * e;
                let saturated = (sigma / boundary_rad_per_s).clamp_abs(F::ONE);
                lambda_per_s * e_dot + gain_rad_per_s2 * saturated
            }
        };
        plant.joint_inertia_kg_m2 * (r.angle_rad[2] + correction)
            + plant.gravity_torque_nm * joint.angle_rad.sin()
            + plant.joint_damping_nms_per_rad * joint.velocity_rad_per_s
    }
}

/// The tensions (N) that give joint torque `joint_torque_nm` (fT1 − fT2 = τ_j/r_j) at the reference stiffness
/// `stiffness_nm_per_rad` (fT1 + fT2 from S = r_j²·b_T·(fT1 + fT2 + 2·k_T), SPEC §1.3), both raised together where
/// needed so that neither is below `min_tension_n` (the net torque kept, the stiffness raised).
pub fn split_tensions<F: Real>(
    plant: &PlantConstants<F>,
    joint_torque_nm: F,
    stiffness_nm_per_rad: F,
    min_tension_n: F,
) -> [F; 2] {
    let half = F::of(0.5);
    let sum = plant.tension_sum_for_stiffness_n(stiffness_nm_per_rad);
    let difference = joint_torque_nm / plant.joint_moment_arm_m;
    let mut tensions = [half * (sum + difference), half * (sum - difference)];
    let lowest = tensions[0].min(tensions[1]);
    if lowest < min_tension_n {
        // The lower one exactly at the floor (`lowest + raise` may round below it), the other raised as much.
        let raise = min_tension_n - lowest;
        tensions = tensions.map(|t| if t == lowest { min_tension_n } else { t + raise });
    }
    tensions
}

/// Each motor's tension loop: τ_i = r_m·fT_i,d + b_m·ẋ_m,i + k_T·(fT_i,d − fT_i) − d·ṡ_i, with ṡ1 = r_m·x4 − r_j·x̂2,
/// ṡ2 = r_m·x6 + r_j·x̂2 the tendons' stretch rates: the tendon's static load and the motor's damping fed forward,
/// the tension error fed back, and the stretch rate damped (the motor's inertia on the tendon's spring is otherwise
/// a lightly damped 25 Hz oscillator: k_T·b_T·E·r_m²/J_m ≈ (155 rad/s)² at E = 2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TendonLoopGains<F> {
    /// k_T: motor torque per newton of tension error, N·m/N.
    pub tension_gain_nm_per_n: F,
    /// d: motor torque per m/s of stretch rate, N·m·s/m.
    pub stretch_damping_nms_per_m: F,
    /// The least tension asked of either tendon, N.
    pub min_tension_n: F,
}

impl<F: Real> TendonLoopGains<F> {
    /// The motor torques `[τ1, τ2]` (N·m) that track `desired_n` given the tensions read `tension_n`, the motor
    /// readings and the fed-back joint velocity.
    pub fn motor_torques_nm(
        &self,
        plant: &PlantConstants<F>,
        desired_n: [F; 2],
        tension_n: [F; 2],
        motors: &MotorReadings<F>,
        joint_velocity_rad_per_s: F,
    ) -> [F; 2] {
        let (rj, rm) = (plant.joint_moment_arm_m, plant.motor_moment_arm_m);
        let joint_stretch = [-rj * joint_velocity_rad_per_s, rj * joint_velocity_rad_per_s];
        core::array::from_fn(|i| {
            let stretch_rate = rm * motors.velocity_rad_per_s[i] + joint_stretch[i];
            rm * desired_n[i]
                + plant.motor_damping_nms_per_rad * motors.velocity_rad_per_s[i]
                + self.tension_gain_nm_per_n * (desired_n[i] - tension_n[i])
                - self.stretch_damping_nms_per_m * stretch_rate
        })
    }
}

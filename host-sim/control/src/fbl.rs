//! The paper's feedback-linearising controller (SPEC §2) in the controller's float type: outputs y1 = x1 (relative
//! degree 4) and y2 = S (relative degree 2), `τ = Q⁻¹·[v0 − L4, vs − L2hs]`.
//!
//! Two forms of its Lie derivatives: without load cells the paper's, with the tensions from the tension law at
//! the fed-back state, and with [`TensionReadings`] the same expressions rewritten on the load cells' readings
//! and their rates (`host_sim::FblController::lie_terms_from_load_cells` documents the algebra), where the fed-back
//! angle and velocity enter only through gravity, joint damping and the k0, k1 feedback.

use crate::{ControlFault, JointState, MotorReadings, PlantConstants, Real, Reference};

/// Gains of the linearised error dynamics (SPEC §2.5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FblGains<F> {
    /// k0 … k3 of the joint-angle loop.
    pub position: [F; 4],
    /// ks0, ks1 of the stiffness loop.
    pub stiffness: [F; 2],
}

/// The paper's gains (SPEC §1.1, §2.5): the 4th-order Butterworth polynomial at ω ≈ 7.5 rad/s for the angle, the
/// 2nd-order at ω ≈ 17.8 rad/s for the stiffness.
pub const PAPER_FBL_GAINS: FblGains<f64> = FblGains {
    position: [3162.3, 1101.9, 192.0, 19.6],
    stiffness: [316.2, 25.1],
};

impl FblGains<f64> {
    /// These gains in `F`.
    pub fn to<F: Real>(&self) -> FblGains<F> {
        FblGains {
            position: self.position.map(F::of),
            stiffness: self.stiffness.map(F::of),
        }
    }
}

/// The tendon tensions the controller reads (N) and their rates (N/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TensionReadings<F> {
    /// fT1, fT2, N.
    pub tension_n: [F; 2],
    /// Their rates, N/s.
    pub rate_n_per_s: [F; 2],
}

/// The feedback-linearising controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FblController<F> {
    plant: PlantConstants<F>,
    gains: FblGains<F>,
    inv_joint_inertia: F,
    inv_motor_inertia: F,
    /// r_j²·k_T·b_T.
    rj2_c: F,
    /// r_j²·k_T·b_T·b_T·r_m.
    cs_rm: F,
    /// r_j·r_m·k_T·b_T.
    rj_rm_c: F,
}

impl<F: Real> FblController<F> {
    /// A controller for `plant` with `gains`.
    pub fn new(plant: PlantConstants<F>, gains: FblGains<F>) -> Self {
        let (rj, rm) = (plant.joint_moment_arm_m, plant.motor_moment_arm_m);
        let c = plant.tendon_stiffness_coeff_n * plant.tendon_shape_coeff_per_m;
        FblController {
            plant,
            gains,
            inv_joint_inertia: F::ONE / plant.joint_inertia_kg_m2,
            inv_motor_inertia: F::ONE / plant.motor_inertia_kg_m2,
            rj2_c: rj * rj * c,
            cs_rm: rj * rj * c * plant.tendon_shape_coeff_per_m * rm,
            rj_rm_c: rj * rm * c,
        }
    }

    /// Motor torques `[τ1, τ2]` (N·m) for the reference `r`, at the fed-back joint state, the motor readings and
    /// (for [`FblTensions::LoadCells`]) the load cells. A slack tendon (E = 0) makes the decoupling matrix
    /// singular: [`ControlFault::SlackTendon`].
    pub fn torques(
        &self,
        joint: JointState<F>,
        motors: &MotorReadings<F>,
        tensions: Option<&TensionReadings<F>>,
        r: &Reference<F>,
    ) -> Result<[F; 2], ControlFault> {
        let p = &self.plant;
        let (rj, rm) = (p.joint_moment_arm_m, p.motor_moment_arm_m);
        let (kt, bt) = (p.tendon_stiffness_coeff_n, p.tendon_shape_coeff_per_m);
        let c = kt * bt;
        let inv_i = self.inv_joint_inertia;
        let inv_j = self.inv_motor_inertia;
        let g = p.gravity_torque_nm;
        let (x1, x2) = (joint.angle_rad, joint.velocity_rad_per_s);
        let [x3, x5] = motors.angle_rad;
        let [x4, x6] = motors.velocity_rad_per_s;
        let (sin1, cos1) = (x1.sin(), x1.cos());
        let d2 = -p.joint_damping_nms_per_rad * inv_i;
        let terms = match tensions {
            None => {
                // SPEC §2.2–§2.3 at the fed-back state.
                let stretch = [rm * x3 - rj * x1, rm * x5 + rj * x1];
                let e = stretch.map(|s| if s >= F::ZERO { (bt * s).exp() } else { F::ZERO });
                let t = e.map(|e| if e > F::ZERO { kt * (e - F::ONE) } else { F::ZERO });
                let [e1, e2] = e;
                let [t1, t2] = t;
                let f1 = x2;
                let f2 = (-p.joint_damping_nms_per_rad * x2 - g * sin1 + rj * (t1 - t2)) * inv_i;
                let f4 = (-p.motor_damping_nms_per_rad * x4 - rm * t1) * inv_j;
                let f6 = (-p.motor_damping_nms_per_rad * x6 - rm * t2) * inv_j;
                let d1 = (-g * cos1 - self.rj2_c * (e1 + e2)) * inv_i;
                let d3 = self.rj_rm_c * e1 * inv_i;
                let d5 = -self.rj_rm_c * e2 * inv_i;
                let d11 = (g * sin1 + self.rj2_c * rj * bt * (e1 - e2)) * inv_i;
                let d13 = -(self.rj2_c * rm * bt) * e1 * inv_i;
                let d15 = -(self.rj2_c * rm * bt) * e2 * inv_i;
                let d33 = self.rj_rm_c * rm * bt * e1 * inv_i;
                let d55 = -(self.rj_rm_c * rm * bt) * e2 * inv_i;
                let l3 = d1 * f1 + d2 * f2 + d3 * x4 + d5 * x6;
                let l4 = (d11 * f1 + d2 * d1 + d13 * x4 + d15 * x6) * f1
                    + (d1 + d2 * d2) * f2
                    + (d13 * f1 + d2 * d3 + d33 * x4) * x4
                    + d3 * f4
                    + (d15 * f1 + d2 * d5 + d55 * x6) * x6
                    + d5 * f6;
                let rate1 = rm * x4 - rj * x2;
                let rate2 = rm * x6 + rj * x2;
                let cs = self.rj2_c * bt;
                Terms {
                    f2,
                    l3,
                    l4,
                    stiffness: self.rj2_c * (e1 + e2),
                    lhs: cs * (rate1 * e1 + rate2 * e2),
                    l2hs: cs
                        * ((bt * rate1 * rate1 + rm * f4 - rj * f2) * e1
                            + (bt * rate2 * rate2 + rm * f6 + rj * f2) * e2),
                    e: [e1, e2],
                }
            }
            Some(readings) => {
                let [t1, t2] = readings.tension_n.map(|t| t.max(F::ZERO));
                let [r1, r2] = readings.rate_n_per_s;
                let e1 = p.exp_factor_of_tension(t1);
                let e2 = p.exp_factor_of_tension(t2);
                let f1 = x2;
                let f2 = (-p.joint_damping_nms_per_rad * x2 - g * sin1 + rj * (t1 - t2)) * inv_i;
                let f4 = (-p.motor_damping_nms_per_rad * x4 - rm * t1) * inv_j;
                let f6 = (-p.motor_damping_nms_per_rad * x6 - rm * t2) * inv_j;
                let l3 = (-g * cos1 * f1 + rj * (r1 - r2)) * inv_i + d2 * f2;
                let accel = |rate: F, e: F, motor: F| {
                    if e > F::ZERO {
                        bt * rate * rate / (c * e) + c * e * motor
                    } else {
                        F::ZERO
                    }
                };
                let a1 = accel(r1, e1, rm * f4 - rj * f2);
                let a2 = accel(r2, e2, rm * f6 + rj * f2);
                let l4 = (g * sin1 * f1 * f1 - g * cos1 * f2 + rj * (a1 - a2)) * inv_i + d2 * l3;
                let rj2_bt = rj * rj * bt;
                Terms {
                    f2,
                    l3,
                    l4,
                    stiffness: self.rj2_c * (e1 + e2),
                    lhs: rj2_bt * (r1 + r2),
                    l2hs: rj2_bt * (a1 + a2),
                    e: [e1, e2],
                }
            }
        };
        if terms.e[0] <= F::ZERO {
            return Err(ControlFault::SlackTendon { tendon: 1 });
        }
        if terms.e[1] <= F::ZERO {
            return Err(ControlFault::SlackTendon { tendon: 2 });
        }
        let [k0, k1, k2, k3] = self.gains.position;
        let [ks0, ks1] = self.gains.stiffness;
        let a = &r.angle_rad;
        let s = &r.stiffness_nm_per_rad;
        let v0 = a[4] + k3 * (a[3] - terms.l3) + k2 * (a[2] - terms.f2) + k1 * (a[1] - x2) + k0 * (a[0] - x1);
        let vs = s[2] + ks1 * (s[1] - terms.lhs) + ks0 * (s[0] - terms.stiffness);
        let (b1, b2) = (v0 - terms.l4, vs - terms.l2hs);
        let q11 = self.rj_rm_c * terms.e[0] * inv_i * inv_j;
        let q12 = -self.rj_rm_c * terms.e[1] * inv_i * inv_j;
        let q21 = self.cs_rm * terms.e[0] * inv_j;
        let q22 = self.cs_rm * terms.e[1] * inv_j;
        let inv_det = F::ONE / (q11 * q22 - q12 * q21);
        Ok([(q22 * b1 - q12 * b2) * inv_det, (q11 * b2 - q21 * b1) * inv_det])
    }
}

struct Terms<F> {
    f2: F,
    l3: F,
    l4: F,
    stiffness: F,
    lhs: F,
    l2hs: F,
    e: [F; 2],
}

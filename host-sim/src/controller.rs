//! The feedback-linearisation controller that generates the test movements (SPEC §2): outputs y1 = x1 (relative
//! degree 4) and y2 = S(X) (relative degree 2), Lie derivatives, the decoupling matrix and the control law.

use serde::{Deserialize, Serialize};

use crate::math;
use crate::plant::{Plant, State, Tendons};

/// Gains of the linearised error dynamics (SPEC §2.5).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FblGains {
    /// k0 … k3 of the joint-angle loop: the 4th-order Butterworth polynomial with ω ≈ 7.5 rad/s.
    pub position: [f64; 4],
    /// ks0, ks1 of the stiffness loop: a 2nd-order Butterworth with ω ≈ 17.8 rad/s.
    pub stiffness: [f64; 2],
}

impl Default for FblGains {
    /// The paper's gains (SPEC §1.1, §2.5).
    fn default() -> Self {
        FblGains {
            position: [3162.3, 1101.9, 192.0, 19.6],
            stiffness: [316.2, 25.1],
        }
    }
}

/// The reference at one sample: joint angle and its first four derivatives, joint stiffness and its first two.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceSample {
    /// `[x1d, x1d', x1d'', x1d''', x1d'''']`, rad, rad/s, …
    pub angle_rad: [f64; 5],
    /// `[Sd, Sd', Sd'']`, N·m/rad, N·m/rad/s, N·m/rad/s².
    pub stiffness_nm_per_rad: [f64; 3],
}

/// A tendon is slack (`E_i = 0`), so the decoupling matrix Q is singular (SPEC §2.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SlackTendon {
    /// 1 or 2.
    pub tendon: u8,
}

/// The input-free Lie derivatives and the decoupling matrix at one state (SPEC §2.3–§2.4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LieTerms {
    /// Joint acceleration f2 = x1'', rad/s².
    pub f2: f64,
    /// L3: jerk of x1 (input-free), rad/s³.
    pub l3: f64,
    /// L4: input-free part of the snap of x1, rad/s⁴.
    pub l4: f64,
    /// S(X), N·m/rad.
    pub stiffness: f64,
    /// Lhs = dS/dt, N·m/rad/s.
    pub lhs: f64,
    /// L2hs: input-free part of d²S/dt², N·m/rad/s².
    pub l2hs: f64,
    /// Decoupling matrix Q, row-major: `[x1'''' ; S''] = [L4 ; L2hs] + Q·τ`.
    pub q: [[f64; 2]; 2],
    /// The drift f(X) = Ẋ at τ = 0 (SPEC §1.4), reused by the Euler step.
    pub drift: State,
}

/// The controller's output at one state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Control {
    /// Motor torques `[τ1, τ2]`, N·m.
    pub torque_nm: [f64; 2],
    /// Ẋ = f(X) + g·τ, the state derivative under these torques (for the Euler step).
    pub derivative: State,
}

/// The feedback-linearising controller for one plant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FblController {
    plant: Plant,
    gains: FblGains,
    inv_joint_inertia: f64,
    inv_motor_inertia: f64,
    k: LieConstants,
}

/// The state-independent products of [`FblController::lie_terms`], each computed once with exactly the
/// association (left to right) the expressions use, so the per-step arithmetic gives the same bits.
#[derive(Debug, Clone, Copy, PartialEq)]
struct LieConstants {
    /// −b_j.
    neg_bj: f64,
    /// −b_m.
    neg_bm: f64,
    /// −G.
    neg_g: f64,
    /// r_j²·c (c = k_T·b_T).
    rj2_c: f64,
    /// −b_j / I_j.
    d2: f64,
    /// r_j·r_m·c.
    rj_rm_c: f64,
    /// (−r_j)·r_m·c.
    nrj_rm_c: f64,
    /// r_j²·r_j·c·b_T.
    rj3_c_bt: f64,
    /// (−r_j²)·r_m·c·b_T.
    nrj2_rm_c_bt: f64,
    /// r_j·r_m·r_m·c·b_T.
    rj_rm2_c_bt: f64,
    /// (−r_j)·r_m·r_m·c·b_T.
    nrj_rm2_c_bt: f64,
    /// cs = r_j²·c·b_T.
    cs: f64,
    /// cs·r_m.
    cs_rm: f64,
}

impl LieConstants {
    fn new(plant: &Plant, inv_i: f64) -> Self {
        let p = plant.params();
        let (rj, rm) = (p.joint_moment_arm_m, p.motor_moment_arm_m);
        let (kt, bt) = (p.tendon_stiffness_coeff_n, p.tendon_shape_coeff_per_m);
        let c = kt * bt;
        let rj2 = rj * rj;
        let cs = rj2 * c * bt;
        LieConstants {
            neg_bj: -p.joint_damping_nms_per_rad,
            neg_bm: -p.motor_damping_nms_per_rad,
            neg_g: -plant.gravity_torque_nm(),
            rj2_c: rj2 * c,
            d2: -p.joint_damping_nms_per_rad * inv_i,
            rj_rm_c: rj * rm * c,
            nrj_rm_c: -rj * rm * c,
            rj3_c_bt: rj2 * rj * c * bt,
            nrj2_rm_c_bt: -rj2 * rm * c * bt,
            rj_rm2_c_bt: rj * rm * rm * c * bt,
            nrj_rm2_c_bt: -rj * rm * rm * c * bt,
            cs,
            cs_rm: cs * rm,
        }
    }
}

impl FblController {
    /// A controller for `plant` with `gains`.
    pub fn new(plant: Plant, gains: FblGains) -> Self {
        let p = plant.params();
        let inv_joint_inertia = 1.0 / p.joint_inertia_kg_m2;
        FblController {
            plant,
            gains,
            inv_joint_inertia,
            inv_motor_inertia: 1.0 / p.motor_inertia_kg_m2,
            k: LieConstants::new(&plant, inv_joint_inertia),
        }
    }

    /// The plant this controller's model is.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The Lie derivatives and decoupling matrix at `x` (with `tendons = plant.tendons(x)`). Derivatives of the
    /// `[s ≥ 0]` indicator are ignored (SPEC §2.1).
    #[inline(always)]
    pub fn lie_terms(&self, x: &State, tendons: &Tendons) -> LieTerms {
        let p = self.plant.params();
        let (rj, rm) = (p.joint_moment_arm_m, p.motor_moment_arm_m);
        let bt = p.tendon_shape_coeff_per_m;
        let inv_i = self.inv_joint_inertia;
        let inv_j = self.inv_motor_inertia;
        let k = &self.k;
        let [e1, e2] = tendons.exp_factor;
        let [t1, t2] = tendons.tension_n;
        let (sin1, cos1) = math::sin_cos(x[0]);

        // Drift terms f1 … f6 (SPEC §1.4 with τ = 0). The constant factors come from `LieConstants`, computed with
        // the same left-to-right association as the formulas written out in the comments.
        let f1 = x[1];
        // (−b_j·x2 − G·sin x1 + r_j·(fT1 − fT2))/I_j
        let f2 = (k.neg_bj * x[1] - self.plant.gravity_torque_nm() * sin1 + rj * (t1 - t2)) * inv_i;
        let f3 = x[3];
        // (−b_m·x4 − r_m·fT1)/J_m
        let f4 = (k.neg_bm * x[3] - rm * t1) * inv_j;
        let f5 = x[5];
        let f6 = (k.neg_bm * x[5] - rm * t2) * inv_j;

        // Partial derivatives of f2 (SPEC §2.2), c = k_T·b_T.
        // (−G·cos x1 − r_j²·c·(E1 + E2))/I_j
        let d1 = (k.neg_g * cos1 - k.rj2_c * (e1 + e2)) * inv_i;
        // −b_j/I_j
        let d2 = k.d2;
        // r_j·r_m·c·E1/I_j, −r_j·r_m·c·E2/I_j
        let d3 = k.rj_rm_c * e1 * inv_i;
        let d5 = k.nrj_rm_c * e2 * inv_i;
        // (G·sin x1 + r_j³·c·b_T·(E1 − E2))/I_j
        let d11 = (self.plant.gravity_torque_nm() * sin1 + k.rj3_c_bt * (e1 - e2)) * inv_i;
        // −r_j²·r_m·c·b_T·E/I_j
        let d13 = k.nrj2_rm_c_bt * e1 * inv_i;
        let d15 = k.nrj2_rm_c_bt * e2 * inv_i;
        // ±r_j·r_m²·c·b_T·E/I_j
        let d33 = k.rj_rm2_c_bt * e1 * inv_i;
        let d55 = k.nrj_rm2_c_bt * e2 * inv_i;

        // Lie derivatives (SPEC §2.3); ∂12 = ∂22 = 0.
        let l3 = d1 * f1 + d2 * f2 + d3 * f3 + d5 * f5;
        let l4 = (d11 * f1 + d2 * d1 + d13 * f3 + d15 * f5) * f1
            + (d1 + d2 * d2) * f2
            + (d13 * f1 + d2 * d3 + d33 * f3) * f3
            + d3 * f4
            + (d15 * f1 + d2 * d5 + d55 * f5) * f5
            + d5 * f6;
        // r_j²·c·(E1 + E2)
        let stiffness = k.rj2_c * (e1 + e2);
        let rate1 = rm * x[3] - rj * x[1];
        let rate2 = rm * x[5] + rj * x[1];
        let cs = k.cs;
        let lhs = cs * (rate1 * e1 + rate2 * e2);
        let l2hs = cs
            * ((bt * rate1 * rate1 + rm * f4 - rj * f2) * e1 + (bt * rate2 * rate2 + rm * f6 + rj * f2) * e2);

        // Decoupling matrix (SPEC §2.4).
        let q = [
            [d3 * inv_j, d5 * inv_j],
            [k.cs_rm * e1 * inv_j, k.cs_rm * e2 * inv_j],
        ];
        LieTerms {
            f2,
            l3,
            l4,
            stiffness,
            lhs,
            l2hs,
            q,
            drift: [f1, f2, f3, f4, f5, f6],
        }
    }

    /// The Lie derivatives and decoupling matrix of [`FblController::lie_terms`] written with the tendon
    /// tensions `tension_n` and their rates `tension_rate_n_per_s` as measured (load cells), the angle and velocity
    /// of `x` entering only through gravity and joint damping.
    ///
    /// With E_i = fT_i/k_T + 1 and ḟT1 = k_T·b_T·E1·(r_m·x4 − r_j·x2), ḟT2 = k_T·b_T·E2·(r_m·x6 + r_j·x2)
    /// (SPEC §1.3), the expressions of SPEC §2.3 become
    /// `L3 = (−G·cos x1·x2 + r_j·(ḟT1 − ḟT2))/I_j + ∂_2·f2`,
    /// `L4 = (G·sin x1·x2² − G·cos x1·f2 + r_j·(f̈T1 − f̈T2))/I_j + ∂_2·L3`,
    /// `Lhs = r_j²·b_T·(ḟT1 + ḟT2)`, `L2hs = r_j²·b_T·(f̈T1 + f̈T2)`, with the input-free
    /// `f̈T1 = b_T·ḟT1²/(k_T·b_T·E1) + k_T·b_T·E1·(r_m·f4 − r_j·f2)` and
    /// `f̈T2 = b_T·ḟT2²/(k_T·b_T·E2) + k_T·b_T·E2·(r_m·f6 + r_j·f2)`: the same values at the true state and
    /// exact measurements (up to rounding), but an error in x2 now reaches L3 through G/I_j (≈ 39 s⁻²) instead of
    /// S/I_j (≈ 1 700 s⁻²). A slack reading (fT ≤ 0) gives E = 0.
    pub fn lie_terms_from_load_cells(
        &self,
        x: &State,
        tension_n: [f64; 2],
        tension_rate_n_per_s: [f64; 2],
    ) -> LieTerms {
        let p = self.plant.params();
        let (rj, rm) = (p.joint_moment_arm_m, p.motor_moment_arm_m);
        let (kt, bt) = (p.tendon_stiffness_coeff_n, p.tendon_shape_coeff_per_m);
        let c = kt * bt;
        let inv_i = self.inv_joint_inertia;
        let inv_j = self.inv_motor_inertia;
        let k = &self.k;
        let g = self.plant.gravity_torque_nm();
        let [t1, t2] = tension_n.map(|t| t.max(0.0));
        let [r1, r2] = tension_rate_n_per_s;
        let (e1, e2) = (
            if t1 > 0.0 { t1 / kt + 1.0 } else { 0.0 },
            if t2 > 0.0 { t2 / kt + 1.0 } else { 0.0 },
        );
        let (sin1, cos1) = math::sin_cos(x[0]);
        let f1 = x[1];
        let f2 = (k.neg_bj * x[1] - g * sin1 + rj * (t1 - t2)) * inv_i;
        let f3 = x[3];
        let f4 = (k.neg_bm * x[3] - rm * t1) * inv_j;
        let f5 = x[5];
        let f6 = (k.neg_bm * x[5] - rm * t2) * inv_j;
        let d2 = k.d2;
        let l3 = (-g * cos1 * f1 + rj * (r1 - r2)) * inv_i + d2 * f2;
        let accel = |rate: f64, e: f64, motor: f64| {
            if e > 0.0 {
                bt * rate * rate / (c * e) + c * e * motor
            } else {
                0.0
            }
        };
        let a1 = accel(r1, e1, rm * f4 - rj * f2);
        let a2 = accel(r2, e2, rm * f6 + rj * f2);
        let l4 = (g * sin1 * f1 * f1 - g * cos1 * f2 + rj * (a1 - a2)) * inv_i + d2 * l3;
        let rj2_bt = rj * rj * bt;
        let d3 = k.rj_rm_c * e1 * inv_i;
        let d5 = k.nrj_rm_c * e2 * inv_i;
        LieTerms {
            f2,
            l3,
            l4,
            stiffness: k.rj2_c * (e1 + e2),
            lhs: rj2_bt * (r1 + r2),
            l2hs: rj2_bt * (a1 + a2),
            q: [
                [d3 * inv_j, d5 * inv_j],
                [k.cs_rm * e1 * inv_j, k.cs_rm * e2 * inv_j],
            ],
            drift: [f1, f2, f3, f4, f5, f6],
        }
    }

    /// Motor torques `[τ1, τ2]` (N·m) at state `x` for the reference `r` (SPEC §2.5):
    /// `v0 = x1d⁽⁴⁾ + k3(x1d⁽³⁾ − L3) + k2(x1d'' − f2) + k1(x1d' − x2) + k0(x1d − x1)`,
    /// `vs = Sd'' + ks1(Sd' − Lhs) + ks0(Sd − S)`, `τ = Q⁻¹·[v0 − L4, vs − L2hs]`. No saturation.
    ///
    /// A slack tendon makes Q singular: [`SlackTendon`] (SPEC §9.11), never NaN torques.
    #[inline]
    pub fn torques(
        &self,
        x: &State,
        tendons: &Tendons,
        r: &ReferenceSample,
    ) -> Result<[f64; 2], SlackTendon> {
        self.control(x, tendons, r).map(|c| c.torque_nm)
    }

    /// The torques of [`FblController::torques`] and the state derivative they produce, `f(X) + g·τ` with
    /// `g = [0, 0, 0, 1/J_m, 0, 1/J_m]` (SPEC §1.5), from one evaluation of the drift.
    #[inline(always)]
    pub fn control(&self, x: &State, tendons: &Tendons, r: &ReferenceSample) -> Result<Control, SlackTendon> {
        if tendons.exp_factor[0] <= 0.0 {
            return Err(SlackTendon { tendon: 1 });
        }
        if tendons.exp_factor[1] <= 0.0 {
            return Err(SlackTendon { tendon: 2 });
        }
        let t = self.lie_terms(x, tendons);
        Ok(self.control_with(x, &t, r))
    }

    /// The control law of [`FblController::control`] on Lie terms computed elsewhere (e.g.
    /// [`FblController::lie_terms_from_load_cells`]); a slack tendon in them is [`SlackTendon`].
    pub fn control_from_terms(
        &self,
        x: &State,
        t: &LieTerms,
        r: &ReferenceSample,
    ) -> Result<Control, SlackTendon> {
        if t.q[1][0] <= 0.0 {
            return Err(SlackTendon { tendon: 1 });
        }
        if t.q[1][1] <= 0.0 {
            return Err(SlackTendon { tendon: 2 });
        }
        Ok(self.control_with(x, t, r))
    }

    #[inline(always)]
    fn control_with(&self, x: &State, t: &LieTerms, r: &ReferenceSample) -> Control {
        let [k0, k1, k2, k3] = self.gains.position;
        let [ks0, ks1] = self.gains.stiffness;
        let a = &r.angle_rad;
        let s = &r.stiffness_nm_per_rad;
        let v0 = a[4] + k3 * (a[3] - t.l3) + k2 * (a[2] - t.f2) + k1 * (a[1] - x[1]) + k0 * (a[0] - x[0]);
        let vs = s[2] + ks1 * (s[1] - t.lhs) + ks0 * (s[0] - t.stiffness);
        let (b1, b2) = (v0 - t.l4, vs - t.l2hs);
        let [[q11, q12], [q21, q22]] = t.q;
        let inv_det = 1.0 / (q11 * q22 - q12 * q21);
        let torque_nm = [(q22 * b1 - q12 * b2) * inv_det, (q11 * b2 - q21 * b1) * inv_det];
        let mut derivative = t.drift;
        derivative[3] += torque_nm[0] * self.inv_motor_inertia;
        derivative[5] += torque_nm[1] * self.inv_motor_inertia;
        Control {
            torque_nm,
            derivative,
        }
    }
}

//! The effects while a plant runs: the spools' angles behind the play, the drift clock and what they make of the
//! tendons (the equations are in the module docs of [`crate::effects`]).

use super::PlantEffects;
use crate::math;
use crate::plant::{PlantParams, State, Tendons};

/// The state the effects carry from one integration step to the next: the spool angles behind the backlash and the
/// drift clock, with the drifted tendon constants at that time. Lives inside a [`crate::Plant`] whose parameters
/// have effects; its loops advance it with [`crate::Plant::advance_effects`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EffectState {
    effects: PlantEffects,
    /// The drift clock, s.
    clock_s: f64,
    /// The spools' angles after the last committed step, rad; `None` before the first (then at the motor angles).
    spool_rad: Option<[f64; 2]>,
    /// Δℓ·φ(t), m.
    creep_m: f64,
    /// k_T(t), N.
    tendon_stiffness_coeff_n: f64,
    /// r_j·r_j·k_T(t)·b_T (left to right, as [`crate::Plant`]'s constant).
    stiffness_coeff: f64,
}

impl EffectState {
    /// The effects of `params` at drift-clock time `clock_s`, the spools still at the motors.
    pub(crate) fn new(params: &PlantParams, clock_s: f64) -> EffectState {
        let mut state = EffectState {
            effects: params.effects,
            clock_s,
            spool_rad: None,
            creep_m: 0.0,
            tendon_stiffness_coeff_n: params.tendon_stiffness_coeff_n,
            stiffness_coeff: 0.0,
        };
        state.set_clock(params, clock_s);
        state
    }

    /// The effects' parameters.
    pub fn effects(&self) -> &PlantEffects {
        &self.effects
    }

    /// The drift clock, s.
    pub fn clock_s(&self) -> f64 {
        self.clock_s
    }

    /// The spools' angles after the last committed step (`None`: at the motor angles), rad.
    pub fn spool_rad(&self) -> Option<[f64; 2]> {
        self.spool_rad
    }

    /// k_T at the drift clock, N.
    pub fn tendon_stiffness_coeff_n(&self) -> f64 {
        self.tendon_stiffness_coeff_n
    }

    pub(crate) fn set_clock(&mut self, params: &PlantParams, clock_s: f64) {
        let drift = &self.effects.drift;
        let phi = drift.fraction(clock_s);
        self.clock_s = clock_s;
        self.creep_m = drift.slack_creep_m * phi;
        self.tendon_stiffness_coeff_n =
            params.tendon_stiffness_coeff_n * (1.0 + drift.stiffness_change * phi);
        self.stiffness_coeff = params.joint_moment_arm_m
            * params.joint_moment_arm_m
            * self.tendon_stiffness_coeff_n
            * params.tendon_shape_coeff_per_m;
    }

    /// Starts a run: the spools at the motor angles of `x0` (centred in the play), the clock at `clock_s`.
    pub(crate) fn start(&mut self, params: &PlantParams, x0: &State, clock_s: f64) {
        self.spool_rad = Some([x0[2], x0[4]]);
        self.set_clock(params, clock_s);
    }

    /// Commits a step from `x_old` to `x_new` of `dt_s`: the play operator on the new motor angles, the clock on.
    pub(crate) fn advance(&mut self, params: &PlantParams, x_old: &State, x_new: &State, dt_s: f64) {
        let old = self.spool_rad.unwrap_or([x_old[2], x_old[4]]);
        self.spool_rad = Some(self.spools_at(old, x_new).0);
        if self.effects.drift.slack_creep_m != 0.0 || self.effects.drift.stiffness_change != 0.0 {
            self.set_clock(params, self.clock_s + dt_s);
        } else {
            self.clock_s += dt_s;
        }
    }

    /// The spools' angles and angular velocities at state `x`, from the committed angles `committed`.
    #[inline]
    fn spools_at(&self, committed: [f64; 2], x: &State) -> ([f64; 2], [f64; 2]) {
        let motor = [x[2], x[4]];
        let motor_velocity = [x[3], x[5]];
        let half = 0.5 * self.effects.backlash.play_rad;
        if half == 0.0 {
            return (motor, motor_velocity);
        }
        let mut angle = [0.0; 2];
        let mut velocity = [0.0; 2];
        for i in 0..2 {
            let (low, high) = (motor[i] - half, motor[i] + half);
            // The motor's lower flank pushes the spool up, its upper flank pushes it down.
            angle[i] = committed[i].clamp(low, high);
            let pushed_up = low >= committed[i] && motor_velocity[i] > 0.0;
            let pushed_down = high <= committed[i] && motor_velocity[i] < 0.0;
            velocity[i] = if pushed_up || pushed_down {
                motor_velocity[i]
            } else {
                0.0
            };
        }
        (angle, velocity)
    }

    /// Stretch, E_i and tension of both tendons at `x` with every effect (module docs of [`crate::effects`]).
    #[inline]
    pub(crate) fn tendons(&self, params: &PlantParams, x: &State) -> Tendons {
        let committed = self.spool_rad.unwrap_or([x[2], x[4]]);
        let (spool, spool_velocity) = self.spools_at(committed, x);
        let (r_m, r_j) = (params.motor_moment_arm_m, params.joint_moment_arm_m);
        let stretch_m = [
            r_m * spool[0] - r_j * x[0] - self.creep_m,
            r_m * spool[1] + r_j * x[0] - self.creep_m,
        ];
        let stretch_rate = [
            r_m * spool_velocity[0] - r_j * x[1],
            r_m * spool_velocity[1] + r_j * x[1],
        ];
        let c = self.effects.viscoelasticity.damping_ns_per_m;
        let b_t = params.tendon_shape_coeff_per_m;
        let mut exp_factor = [0.0; 2];
        let mut tension_n = [0.0; 2];
        for i in 0..2 {
            if stretch_m[i] >= 0.0 {
                let e = math::exp(b_t * stretch_m[i]);
                exp_factor[i] = e;
                tension_n[i] = (self.tendon_stiffness_coeff_n * (e - 1.0) + c * stretch_rate[i]).max(0.0);
            }
        }
        Tendons {
            stretch_m,
            exp_factor,
            tension_n,
        }
    }

    /// The joint stiffness with the drifted k_T, N·m/rad.
    #[inline]
    pub(crate) fn joint_stiffness_nm_per_rad(&self, tendons: &Tendons) -> f64 {
        self.stiffness_coeff * (tendons.exp_factor[0] + tendons.exp_factor[1])
    }

    /// The joint friction torque at joint speed `x2`, N·m.
    #[inline]
    pub(crate) fn friction_torque_nm(&self, x2_rad_per_s: f64) -> f64 {
        self.effects.friction.torque_nm(x2_rad_per_s)
    }
}

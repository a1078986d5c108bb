//! The physics: parameters of the tendon-driven pendulum, tendon stretch and tension, joint stiffness and the
//! equations of motion (SPEC §1).
//!
//! State `X = [x1, x2, x3, x4, x5, x6] = [θ_j, θ̇_j, θ_m1, θ̇_m1, θ_m2, θ̇_m2]` (rad, rad/s). **x1 = π is upright**
//! (an unstable equilibrium); the hard stops sit at π/2 and 3π/2 (SPEC §1.2). Tendon 1 pulls the joint towards
//! larger x1 and is stretched by increasing x3; tendon 2 is the antagonist.

use core::f64::consts::PI;
use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::effects::{EffectState, PlantEffects};
use crate::error::SimError;
use crate::math;

/// The state vector `[x1, …, x6]` (rad, rad/s; SPEC §1.2).
pub type State = [f64; 6];

/// Tendon stiffness presets (SPEC §1.7, §9.19). `k_T·b_T = 2000` in every preset, so the joint stiffness at zero
/// stretch stays 10 N·m/rad.
///
/// Its one spelling is [`TendonPreset::name`] (`Display`, `FromStr`, serde; serde also reads the variant names that
/// older sweep files hold).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum TendonPreset {
    /// k_T = 100 N, b_T = 20 /m: the paper's default plant (code label "kT1").
    #[serde(rename = "low", alias = "Low")]
    Low,
    /// k_T = 2000/60 N, b_T = 60 /m ("kT2").
    #[serde(rename = "medium", alias = "Medium")]
    Medium,
    /// k_T = 16 N, b_T = 125 /m ("kT3").
    #[serde(rename = "high", alias = "High")]
    High,
    /// k_T = 2 N, b_T = 1000 /m: the nearly inextensible tendons of the very-high-stiffness experiment.
    #[serde(rename = "very-high", alias = "VeryHigh")]
    VeryHigh,
}

impl TendonPreset {
    /// Every preset, softest first.
    pub const ALL: [TendonPreset; 4] = [
        TendonPreset::Low,
        TendonPreset::Medium,
        TendonPreset::High,
        TendonPreset::VeryHigh,
    ];

    /// `(k_T in N, b_T in 1/m)` of this preset (SPEC §1.7).
    pub fn coefficients(self) -> (f64, f64) {
        match self {
            TendonPreset::Low => (100.0, 20.0),
            TendonPreset::Medium => (2000.0 / 60.0, 60.0),
            TendonPreset::High => (16.0, 125.0),
            TendonPreset::VeryHigh => (2.0, 1000.0),
        }
    }

    /// Short label: `low`, `medium`, `high`, `very-high`.
    pub fn name(self) -> &'static str {
        match self {
            TendonPreset::Low => "low",
            TendonPreset::Medium => "medium",
            TendonPreset::High => "high",
            TendonPreset::VeryHigh => "very-high",
        }
    }

    /// The preset whose [`TendonPreset::name`] is `name`.
    pub fn from_name(name: &str) -> Option<TendonPreset> {
        TendonPreset::ALL.into_iter().find(|p| p.name() == name)
    }
}

/// Motor damping presets: 0.5×, 1× and 2× the default 0.00462 N·m·s/rad (SPEC §1.7, §9.19).
///
/// Its one spelling is [`MotorDampingPreset::name`] (`Display`, `FromStr`, serde; serde also reads the variant
/// names that older sweep files hold).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum MotorDampingPreset {
    /// 0.00231 N·m·s/rad (code label "bm1").
    #[serde(rename = "0.5x", alias = "Half")]
    Half,
    /// 0.00462 N·m·s/rad, the default ("bm2").
    #[serde(rename = "1x", alias = "Nominal")]
    Nominal,
    /// 0.00924 N·m·s/rad ("bm3").
    #[serde(rename = "2x", alias = "Double")]
    Double,
}

impl MotorDampingPreset {
    /// Every preset, least damped first.
    pub const ALL: [MotorDampingPreset; 3] = [
        MotorDampingPreset::Half,
        MotorDampingPreset::Nominal,
        MotorDampingPreset::Double,
    ];

    /// The motor damping b_m of this preset, N·m·s/rad.
    pub fn damping_nms_per_rad(self) -> f64 {
        match self {
            MotorDampingPreset::Half => DEFAULT_MOTOR_DAMPING_NMS_PER_RAD / 2.0,
            MotorDampingPreset::Nominal => DEFAULT_MOTOR_DAMPING_NMS_PER_RAD,
            MotorDampingPreset::Double => DEFAULT_MOTOR_DAMPING_NMS_PER_RAD * 2.0,
        }
    }

    /// Short label: `0.5x`, `1x`, `2x`.
    pub fn name(self) -> &'static str {
        match self {
            MotorDampingPreset::Half => "0.5x",
            MotorDampingPreset::Nominal => "1x",
            MotorDampingPreset::Double => "2x",
        }
    }

    /// The preset whose [`MotorDampingPreset::name`] is `name`.
    pub fn from_name(name: &str) -> Option<MotorDampingPreset> {
        MotorDampingPreset::ALL.into_iter().find(|p| p.name() == name)
    }
}

/// A name that is no preset (from the presets' `FromStr`): what was given and what is accepted.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownPreset {
    /// The text given.
    pub given: String,
    /// What the text should have been, e.g. `low|medium|high|very-high`.
    pub expected: &'static str,
}

impl fmt::Display for UnknownPreset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "unknown preset {:?}: use {}", self.given, self.expected)
    }
}

impl std::error::Error for UnknownPreset {}

impl fmt::Display for TendonPreset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for TendonPreset {
    type Err = UnknownPreset;

    fn from_str(text: &str) -> Result<Self, UnknownPreset> {
        TendonPreset::from_name(text).ok_or_else(|| UnknownPreset {
            given: text.to_string(),
            expected: "low|medium|high|very-high",
        })
    }
}

impl fmt::Display for MotorDampingPreset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for MotorDampingPreset {
    type Err = UnknownPreset;

    fn from_str(text: &str) -> Result<Self, UnknownPreset> {
        MotorDampingPreset::from_name(text).ok_or_else(|| UnknownPreset {
            given: text.to_string(),
            expected: "0.5x|1x|2x",
        })
    }
}

/// A plant made of presets: the paper's plant with one tendon and one motor-damping preset (SPEC §1.7).
///
/// Spelled `<tendon>/<damping>` (`low/1x`, `very-high/1x`): the label a weight blob's provenance records.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct PlantPreset {
    /// Tendon preset.
    pub tendon: TendonPreset,
    /// Motor-damping preset.
    pub damping: MotorDampingPreset,
}

impl PlantPreset {
    /// The paper's default plant, `low/1x`.
    pub const DEFAULT: PlantPreset = PlantPreset {
        tendon: TendonPreset::Low,
        damping: MotorDampingPreset::Nominal,
    };

    /// The plant's parameters ([`PlantParams::with_presets`]).
    pub fn params(self) -> PlantParams {
        PlantParams::with_presets(self.tendon, self.damping)
    }
}

impl Default for PlantPreset {
    fn default() -> Self {
        PlantPreset::DEFAULT
    }
}

impl fmt::Display for PlantPreset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.tendon, self.damping)
    }
}

impl FromStr for PlantPreset {
    type Err = UnknownPreset;

    /// `<tendon>/<damping>`, e.g. `high/0.5x`.
    fn from_str(text: &str) -> Result<Self, UnknownPreset> {
        let unknown = || UnknownPreset {
            given: text.to_string(),
            expected:
                "<tendon>/<damping>, e.g. low/1x (tendon low|medium|high|very-high, damping 0.5x|1x|2x)",
        };
        let (tendon, damping) = text.split_once('/').ok_or_else(unknown)?;
        Ok(PlantPreset {
            tendon: tendon.parse().map_err(|_| unknown())?,
            damping: damping.parse().map_err(|_| unknown())?,
        })
    }
}

/// b_m of the paper's plant, N·m·s/rad (SPEC §1.1; the code labels it N·s/m).
const DEFAULT_MOTOR_DAMPING_NMS_PER_RAD: f64 = 0.00462;

/// Every physical parameter of the plant, in SI units (SPEC §1.1). `Default` is the paper's plant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlantParams {
    /// I_j, kg·m².
    pub joint_inertia_kg_m2: f64,
    /// b_j, N·m·s/rad.
    pub joint_damping_nms_per_rad: f64,
    /// m_j, kg (enters gravity only).
    pub joint_mass_kg: f64,
    /// r_j, m.
    pub joint_moment_arm_m: f64,
    /// L_cm, distance from the joint to the link's centre of mass, m (gravity only).
    pub link_center_of_mass_m: f64,
    /// L, link length, m (drawing only).
    pub link_length_m: f64,
    /// J_m, kg·m² (both motors).
    pub motor_inertia_kg_m2: f64,
    /// b_m, N·m·s/rad (both motors).
    pub motor_damping_nms_per_rad: f64,
    /// r_m, m (both motors).
    pub motor_moment_arm_m: f64,
    /// k_T, N (tension law, SPEC §1.3).
    pub tendon_stiffness_coeff_n: f64,
    /// b_T, 1/m (tension law; the code labels it unit-less).
    pub tendon_shape_coeff_per_m: f64,
    /// g, m/s².
    pub gravity_m_per_s2: f64,
    /// Sample period dt, s (1 ms; SPEC §1.5).
    pub dt_s: f64,
    /// Lower hard stop / joint-angle bound LB, rad (π/2).
    pub joint_angle_lower_bound_rad: f64,
    /// Upper hard stop / joint-angle bound UB, rad (3π/2).
    pub joint_angle_upper_bound_rad: f64,
    /// What a real plant adds to the paper's ([`crate::effects`]); the default, none, is left out of the JSON.
    #[serde(default, skip_serializing_if = "PlantEffects::is_ideal")]
    pub effects: PlantEffects,
}

impl Default for PlantParams {
    /// The paper's plant (SPEC §1.1): Low tendon stiffness, nominal motor damping, dt = 1 ms.
    fn default() -> Self {
        PlantParams {
            joint_inertia_kg_m2: 1.15e-2,
            joint_damping_nms_per_rad: 1.0e-4,
            joint_mass_kg: 0.541,
            joint_moment_arm_m: 0.05,
            link_center_of_mass_m: 0.085,
            link_length_m: 0.3,
            motor_inertia_kg_m2: 6.6e-5,
            motor_damping_nms_per_rad: DEFAULT_MOTOR_DAMPING_NMS_PER_RAD,
            motor_moment_arm_m: 0.02,
            tendon_stiffness_coeff_n: 100.0,
            tendon_shape_coeff_per_m: 20.0,
            gravity_m_per_s2: 9.81,
            dt_s: 0.001,
            joint_angle_lower_bound_rad: PI / 2.0,
            joint_angle_upper_bound_rad: 3.0 * PI / 2.0,
            effects: PlantEffects::IDEAL,
        }
    }
}

fn positive(name: &'static str, value: f64) -> Result<(), SimError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(SimError::InvalidParameter {
            name,
            value,
            reason: "must be positive and finite",
        })
    }
}

fn non_negative(name: &'static str, value: f64) -> Result<(), SimError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(SimError::InvalidParameter {
            name,
            value,
            reason: "must be non-negative and finite",
        })
    }
}

impl PlantParams {
    /// The paper's plant with the given tendon and motor-damping presets (SPEC §1.7). `dt` stays 1 ms.
    pub fn with_presets(tendon: TendonPreset, damping: MotorDampingPreset) -> Self {
        let (k_t, b_t) = tendon.coefficients();
        PlantParams {
            tendon_stiffness_coeff_n: k_t,
            tendon_shape_coeff_per_m: b_t,
            motor_damping_nms_per_rad: damping.damping_nms_per_rad(),
            ..PlantParams::default()
        }
    }

    /// Checks every parameter: inertias, moment arms, tendon coefficients and dt must be positive, damping, mass,
    /// lengths and g non-negative, everything finite, LB < UB, and the effects ([`PlantEffects::validate_for`]).
    pub fn validate(&self) -> Result<(), SimError> {
        positive("joint_inertia_kg_m2", self.joint_inertia_kg_m2)?;
        non_negative("joint_damping_nms_per_rad", self.joint_damping_nms_per_rad)?;
        non_negative("joint_mass_kg", self.joint_mass_kg)?;
        positive("joint_moment_arm_m", self.joint_moment_arm_m)?;
        non_negative("link_center_of_mass_m", self.link_center_of_mass_m)?;
        non_negative("link_length_m", self.link_length_m)?;
        positive("motor_inertia_kg_m2", self.motor_inertia_kg_m2)?;
        non_negative("motor_damping_nms_per_rad", self.motor_damping_nms_per_rad)?;
        positive("motor_moment_arm_m", self.motor_moment_arm_m)?;
        positive("tendon_stiffness_coeff_n", self.tendon_stiffness_coeff_n)?;
        positive("tendon_shape_coeff_per_m", self.tendon_shape_coeff_per_m)?;
        non_negative("gravity_m_per_s2", self.gravity_m_per_s2)?;
        positive("dt_s", self.dt_s)?;
        let (lb, ub) = (self.joint_angle_lower_bound_rad, self.joint_angle_upper_bound_rad);
        if !lb.is_finite() {
            return Err(SimError::InvalidParameter {
                name: "joint_angle_lower_bound_rad",
                value: lb,
                reason: "must be finite",
            });
        }
        if !(ub.is_finite() && ub > lb) {
            return Err(SimError::InvalidParameter {
                name: "joint_angle_upper_bound_rad",
                value: ub,
                reason: "must be finite and above the lower bound",
            });
        }
        self.effects.validate_for(self.dt_s, self.joint_inertia_kg_m2)
    }

    /// The tendon preset these coefficients match exactly, if any.
    pub fn tendon_preset(&self) -> Option<TendonPreset> {
        TendonPreset::ALL
            .into_iter()
            .find(|p| p.coefficients() == (self.tendon_stiffness_coeff_n, self.tendon_shape_coeff_per_m))
    }

    /// The motor-damping preset b_m matches exactly, if any.
    pub fn motor_damping_preset(&self) -> Option<MotorDampingPreset> {
        MotorDampingPreset::ALL
            .into_iter()
            .find(|p| p.damping_nms_per_rad() == self.motor_damping_nms_per_rad)
    }

    /// The presets this plant is made of, if every parameter but the [`PlantEffects`] (recorded on their own)
    /// matches a preset combination exactly.
    pub fn preset(&self) -> Option<PlantPreset> {
        let preset = PlantPreset {
            tendon: self.tendon_preset()?,
            damping: self.motor_damping_preset()?,
        };
        (self.nominal() == preset.params()).then_some(preset)
    }

    /// These parameters without the effects: the nominal plant a controller and the start states assume.
    pub fn nominal(&self) -> PlantParams {
        PlantParams {
            effects: PlantEffects::IDEAL,
            ..*self
        }
    }

    /// A short provenance label: the [`PlantPreset`] (`"low/1x"`, `"very-high/1x"`), or `"custom"` when any
    /// parameter differs from a preset combination.
    pub fn preset_name(&self) -> String {
        self.preset()
            .map_or_else(|| "custom".to_string(), |p| p.to_string())
    }

    /// Joint stiffness at zero tendon stretch, 2·r_j²·k_T·b_T (10 N·m/rad for every preset; SPEC §1.3).
    pub fn zero_stretch_joint_stiffness_nm_per_rad(&self) -> f64 {
        2.0 * self.joint_moment_arm_m
            * self.joint_moment_arm_m
            * self.tendon_stiffness_coeff_n
            * self.tendon_shape_coeff_per_m
    }
}

/// Stretch, exponential factor and tension of both tendons at one state (SPEC §1.3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tendons {
    /// s1, s2: tendon stretch, m (negative = slack).
    pub stretch_m: [f64; 2],
    /// E_i = exp(b_T·s_i)·[s_i ≥ 0] (dimensionless; 0 when slack).
    pub exp_factor: [f64; 2],
    /// fT1, fT2: tension, N.
    pub tension_n: [f64; 2],
}

/// A validated plant with its derived constants, ready to integrate. Built by [`Plant::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plant {
    params: PlantParams,
    inv_joint_inertia: f64,
    inv_motor_inertia: f64,
    gravity_torque_nm: f64,
    /// r_j·r_j·k_T·b_T (left to right), the factor of `E1 + E2` in the joint stiffness.
    stiffness_coeff: f64,
    /// The effects' state when the parameters have effects; `None` runs the ideal plant's code exactly.
    effects: Option<EffectState>,
}

impl Plant {
    /// Validates `params` ([`PlantParams::validate`]) and precomputes the constants of the equations of motion.
    pub fn new(params: PlantParams) -> Result<Plant, SimError> {
        params.validate()?;
        Ok(Plant {
            params,
            inv_joint_inertia: 1.0 / params.joint_inertia_kg_m2,
            inv_motor_inertia: 1.0 / params.motor_inertia_kg_m2,
            gravity_torque_nm: params.joint_mass_kg * params.gravity_m_per_s2 * params.link_center_of_mass_m,
            stiffness_coeff: params.joint_moment_arm_m
                * params.joint_moment_arm_m
                * params.tendon_stiffness_coeff_n
                * params.tendon_shape_coeff_per_m,
            effects: (!params.effects.is_ideal()).then(|| EffectState::new(&params, 0.0)),
        })
    }

    /// The effects' state (`None` for the ideal plant).
    pub fn effect_state(&self) -> Option<&EffectState> {
        self.effects.as_ref()
    }

    /// Starts a run from `x0` with the drift clock at `clock_s`: the spools at the motor angles (centred in the
    /// play). Every loop calls it before its first step (and again for each new attempt); a no-op without effects.
    pub fn start_effects(&mut self, x0: &State, clock_s: f64) {
        let params = self.params;
        if let Some(e) = &mut self.effects {
            e.start(&params, x0, clock_s);
        }
    }

    /// Commits one integration step from `x_old` to `x_new` of `dt_s` seconds to the effects (the play operator on
    /// the new motor angles, the drift clock on). Every loop calls it after each step; a no-op without effects.
    #[inline]
    pub fn advance_effects(&mut self, x_old: &State, x_new: &State, dt_s: f64) {
        let params = self.params;
        if let Some(e) = &mut self.effects {
            e.advance(&params, x_old, x_new, dt_s);
        }
    }

    /// The drift clock at which test movements and closed-loop runs start, s
    /// ([`crate::effects::TendonDrift::elapsed_at_test_s`]; 0 without effects).
    pub fn test_clock_s(&self) -> f64 {
        self.effects
            .as_ref()
            .map_or(0.0, |e| e.effects().drift.elapsed_at_test_s)
    }

    /// The parameters.
    pub fn params(&self) -> &PlantParams {
        &self.params
    }

    /// G = m_j·g·L_cm, N·m: the peak gravity torque (at the horizontal).
    pub fn gravity_torque_nm(&self) -> f64 {
        self.gravity_torque_nm
    }

    /// Tendon stretch `s1 = r_m·x3 − r_j·x1`, `s2 = r_m·x5 + r_j·x1`, m (SPEC §1.3).
    #[inline]
    pub fn tendon_stretch_m(&self, x: &State) -> [f64; 2] {
        let p = &self.params;
        [
            p.motor_moment_arm_m * x[2] - p.joint_moment_arm_m * x[0],
            p.motor_moment_arm_m * x[4] + p.joint_moment_arm_m * x[0],
        ]
    }

    /// Tension law `fT = k_T·(exp(b_T·s) − 1)` for `s ≥ 0`, else 0, N (SPEC §1.3, paper eq. 1).
    #[inline]
    pub fn tendon_tension_n(&self, stretch_m: f64) -> f64 {
        if stretch_m >= 0.0 {
            self.params.tendon_stiffness_coeff_n
                * (math::exp(self.params.tendon_shape_coeff_per_m * stretch_m) - 1.0)
        } else {
            0.0
        }
    }

    /// Stretch, E_i and tension of both tendons at `x`; computes `exp` once per tendon. With effects, the stretch
    /// is the spools' behind the play less the creep, and the tension has the drifted k_T and the damping.
    #[inline]
    pub fn tendons(&self, x: &State) -> Tendons {
        if let Some(e) = &self.effects {
            return e.tendons(&self.params, x);
        }
        let stretch_m = self.tendon_stretch_m(x);
        let k_t = self.params.tendon_stiffness_coeff_n;
        let b_t = self.params.tendon_shape_coeff_per_m;
        let mut exp_factor = [0.0; 2];
        let mut tension_n = [0.0; 2];
        for i in 0..2 {
            if stretch_m[i] >= 0.0 {
                let e = math::exp(b_t * stretch_m[i]);
                exp_factor[i] = e;
                tension_n[i] = k_t * (e - 1.0);
            }
        }
        Tendons {
            stretch_m,
            exp_factor,
            tension_n,
        }
    }

    /// Joint stiffness `S = r_j²·k_T·b_T·(E1 + E2)`, N·m/rad, with the `[s ≥ 0]` indicator (SPEC §1.3, §9.12).
    #[inline]
    pub fn joint_stiffness_nm_per_rad(&self, tendons: &Tendons) -> f64 {
        if let Some(e) = &self.effects {
            return e.joint_stiffness_nm_per_rad(tendons);
        }
        self.stiffness_coeff * (tendons.exp_factor[0] + tendons.exp_factor[1])
    }

    /// One explicit Euler step of `dt` seconds from `x` (the tendons at `x` from [`Plant::tendons`], motor torques
    /// `u`, N·m): the closed loops' integration, committed to the effects ([`Plant::advance_effects`]). `None` when
    /// the new state is not finite (the run diverged).
    #[inline]
    pub fn euler_step(&mut self, x: &State, tendons: &Tendons, u: [f64; 2], dt: f64) -> Option<State> {
        let derivative = self.derivative_with(x, tendons, u);
        let next: State = core::array::from_fn(|i| x[i] + dt * derivative[i]);
        let finite = next.iter().all(|v| v.is_finite());
        if finite {
            self.advance_effects(x, &next, dt);
        }
        finite.then_some(next)
    }

    /// Right-hand side `Ẋ = F(X, τ)` of the equations of motion (SPEC §1.4, no contact), given the tendons at
    /// `x` (from [`Plant::tendons`]) and the motor torques `u = [τ1, τ2]`, N·m.
    #[inline]
    pub fn derivative_with(&self, x: &State, tendons: &Tendons, u: [f64; 2]) -> State {
        let p = &self.params;
        let [f1, f2] = tendons.tension_n;
        let mut joint_torque_nm = -p.joint_damping_nms_per_rad * x[1]
            - self.gravity_torque_nm * math::sin(x[0])
            + p.joint_moment_arm_m * (f1 - f2);
        if let Some(e) = &self.effects {
            joint_torque_nm -= e.friction_torque_nm(x[1]);
        }
        [
            x[1],
            joint_torque_nm * self.inv_joint_inertia,
            x[3],
            (-p.motor_damping_nms_per_rad * x[3] - p.motor_moment_arm_m * f1 + u[0]) * self.inv_motor_inertia,
            x[5],
            (-p.motor_damping_nms_per_rad * x[5] - p.motor_moment_arm_m * f2 + u[1]) * self.inv_motor_inertia,
        ]
    }

    /// Right-hand side `Ẋ = F(X, τ)` (computes the tendons itself).
    #[inline]
    pub fn derivative(&self, x: &State, u: [f64; 2]) -> State {
        self.derivative_with(x, &self.tendons(x), u)
    }

    /// The tendons as load cells reading `tension_n` make them under this plant's tension law: E_i solved from the
    /// law (`fT/k_T + 1`, 0 for a non-positive reading), the stretch from E_i (−1 m when slack), the tensions
    /// clamped at 0. What a controller reading load cells knows of the tendons.
    pub fn tendons_from_tensions(&self, tension_n: [f64; 2]) -> Tendons {
        let (k_t, b_t) = (
            self.params.tendon_stiffness_coeff_n,
            self.params.tendon_shape_coeff_per_m,
        );
        let exp_factor = tension_n.map(|t| if t > 0.0 { t / k_t + 1.0 } else { 0.0 });
        Tendons {
            stretch_m: exp_factor.map(|e| if e > 0.0 { math::ln(e) / b_t } else { -1.0 }),
            exp_factor,
            tension_n: tension_n.map(|t| t.max(0.0)),
        }
    }

    /// The motor angles `(x3, x5)` at which both tendons carry the given stretches with the joint at `x1`, rad.
    pub fn motor_angles_for_stretch(&self, x1_rad: f64, stretch_m: [f64; 2]) -> (f64, f64) {
        let p = &self.params;
        (
            (stretch_m[0] + p.joint_moment_arm_m * x1_rad) / p.motor_moment_arm_m,
            (stretch_m[1] - p.joint_moment_arm_m * x1_rad) / p.motor_moment_arm_m,
        )
    }

    /// The tendon stretch that carries `tension_n` (inverse of the tension law), m; 0 for a non-positive tension.
    pub fn stretch_for_tension_m(&self, tension_n: f64) -> f64 {
        if tension_n <= 0.0 {
            0.0
        } else {
            math::ln_1p(tension_n / self.params.tendon_stiffness_coeff_n)
                / self.params.tendon_shape_coeff_per_m
        }
    }

    /// Babbling initial state (SPEC §1.6): joint at `x1_rad` at rest, each motor at static equilibrium for the
    /// constant torques `u0` (N·m): `s_i0 = ln(u_i/(k_T·r_m) + 1)/b_T`.
    pub fn static_motor_state(&self, x1_rad: f64, u0: [f64; 2]) -> State {
        let r_m = self.params.motor_moment_arm_m;
        let s = [
            self.stretch_for_tension_m(u0[0] / r_m),
            self.stretch_for_tension_m(u0[1] / r_m),
        ];
        let (x3, x5) = self.motor_angles_for_stretch(x1_rad, s);
        [x1_rad, 0.0, x3, 0.0, x5, 0.0]
    }

    /// Tracking initial state (SPEC §1.6): the joint at rest at `x1_rad` with joint stiffness
    /// `stiffness_nm_per_rad`, the tendon tensions balancing gravity (`r_j·(fT1 − fT2) = G·sin x1`). At x1 = π the
    /// stretches are equal, `s* = ln(S0/(2·r_j²·k_T·b_T))/b_T` (closed form; no iterative solver needed).
    ///
    /// Fails if the requested stiffness cannot hold the joint there with both tendons taut.
    pub fn static_tracking_state(&self, x1_rad: f64, stiffness_nm_per_rad: f64) -> Result<State, SimError> {
        let p = &self.params;
        let c = p.joint_moment_arm_m
            * p.joint_moment_arm_m
            * p.tendon_stiffness_coeff_n
            * p.tendon_shape_coeff_per_m;
        let sum = stiffness_nm_per_rad / c; // E1 + E2
        let diff =
            self.gravity_torque_nm * math::sin(x1_rad) / (p.joint_moment_arm_m * p.tendon_stiffness_coeff_n); // E1 − E2
        let e = [(sum + diff) / 2.0, (sum - diff) / 2.0];
        if !(e[0] >= 1.0 && e[1] >= 1.0 && e[0].is_finite() && e[1].is_finite()) {
            return Err(SimError::InvalidParameter {
                name: "initial_joint_stiffness_nm_per_rad",
                value: stiffness_nm_per_rad,
                reason: "too low to hold the initial joint angle with both tendons taut",
            });
        }
        let s = [
            math::ln(e[0]) / p.tendon_shape_coeff_per_m,
            math::ln(e[1]) / p.tendon_shape_coeff_per_m,
        ];
        let (x3, x5) = self.motor_angles_for_stretch(x1_rad, s);
        Ok([x1_rad, 0.0, x3, 0.0, x5, 0.0])
    }
}

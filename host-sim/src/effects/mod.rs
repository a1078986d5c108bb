//! Plants as they are (issue #28 part 2): the imperfections a real tendon-driven pendulum has and the paper's
//! plant (SPEC §1) leaves out. All are off by default: [`PlantEffects::default`] is the paper's ideal plant, and
//! with it every simulation runs exactly the code it ran before these effects existed (bit-identical trajectories).
//!
//! Each effect is a small set of parameters in SI units; [`PlantEffectsPreset`] names a set of values for each and
//! [`PlantEffects`]' `FromStr` reads `preset[,key=value…]` (`friction`, `all,backlash.play_rad=0.01`). The magnitudes
//! and where they come from are in docs/plant-effects.md; the equations are here.
//!
//! # Joint friction (Coulomb + viscous)
//! A torque opposing the joint's motion, added to the joint equation of SPEC §1.4:
//!
//! `τ_f = τ_c·tanh(x2/ω_s) + b_v·x2`, `ẋ2 = (… − τ_f)/I_j`
//!
//! — the classical static model "Coulomb plus viscous" (Olsson, Åström, Canudas de Wit, Gäfvert, Lischinsky 1998,
//! *Friction models and friction compensation*, Eur. J. Control 4(3)), its sign function smoothed by `tanh` over
//! `ω_s` so that the explicit Euler step stays stable (the slope at rest, `τ_c/ω_s`, is a damping; Euler needs
//! `dt·τ_c/(ω_s·I_j) < 2`; [`PlantEffects::validate_for`] asks for half that at the plant's dt and I_j). `b_v` adds
//! to the paper's b_j. Parameters: [`JointFriction`].
//!
//! # Tendon viscoelasticity (Kelvin–Voigt)
//! A rate-dependent tension in parallel with the exponential spring of SPEC §1.3, only while the tendon is taut:
//!
//! `fT_i = max(0, k_T·(exp(b_T·s_i) − 1) + c·ṡ_i)` for `s_i ≥ 0`, else 0, with `ṡ1 = r_m·θ̇_spool1 − r_j·x2`,
//! `ṡ2 = r_m·θ̇_spool2 + r_j·x2`.
//!
//! The viscous tension leads the elastic one while the tendon stretches and lags it while it shortens (a hysteresis
//! loop whose area grows with the rate). The load cells read the total tension; the joint stiffness S stays the
//! elastic one (SPEC §1.3). Parameters: [`TendonViscoelasticity`].
//!
//! # Motor-side backlash (play)
//! A dead band of total width `h` between a motor's angle x3 (x5), which its encoder reads, and the angle of the
//! spool its tendon winds on, which sets the stretch: the play operator (Nordin & Gutman 2002, *Controlling
//! mechanical systems with backlash — a survey*, Automatica 38(10))
//!
//! `θ_spool ← clamp(θ_spool, θ_m − h/2, θ_m + h/2)`, applied after every integration step (and at every RK4 stage
//! to the stage's motor angle), the spool starting at the motor angle (centred in the band);
//! `s1 = r_m·θ_spool1 − r_j·x1`, `s2 = r_m·θ_spool2 + r_j·x1`. The spool turns with the motor while a flank is
//! engaged and the motor pushes on it (`θ̇_spool = θ̇_m`), and stands still inside the band (`θ̇_spool = 0`).
//!
//! A kinematic model (a judgement): the spool is massless and the tendon's tension still loads the motor
//! (`−r_m·fT` in the motor equations) inside the band. A tensioned tendon in a real gearbox keeps one flank
//! engaged, so the play shows mostly on reversals of a lightly loaded tendon: this model is an upper bound.
//! Parameters: [`MotorBacklash`].
//!
//! # Slow drift (tendon creep)
//! The tendons' slack length grows and their stiffness coefficient changes over minutes:
//!
//! `s_i(t) = s_i − Δℓ·φ(t)`, `k_T(t) = k_T·(1 + κ·φ(t))`, with `φ(t) = 1 − exp(−t/τ)` (exponential) or
//! `φ(t) = min(t/τ, 1)` (linear ramp), t on the drift clock.
//!
//! b_T is unchanged, so the joint stiffness scales with k_T(t). The drift clock starts at 0 with the babbling
//! (training data from fresh tendons) and at [`TendonDrift::elapsed_at_test_s`] with every test movement and
//! closed-loop run (the robot tested that long after it was trained). At a fixed state the static tension after
//! time t is `k_T·(1 + κ·φ(t))·(exp(b_T·(s − Δℓ·φ(t))) − 1)`. Parameters: [`TendonDrift`].
//!
//! The controller (feedback linearisation) and the start states keep the nominal plant (SPEC §1.1): they are what the
//! experimenter believes the robot to be.

mod runtime;
mod spec;

use core::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::error::SimError;
use crate::plant::UnknownPreset;

pub use runtime::EffectState;
pub use spec::{PlantEffectsSpecError, KEYS};

/// Joint Coulomb and viscous friction: `τ_f = τ_c·tanh(x2/ω_s) + b_v·x2` (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct JointFriction {
    /// τ_c, the Coulomb friction torque, N·m (0: none).
    pub coulomb_nm: f64,
    /// ω_s, the joint speed over which the Coulomb torque's sign is smoothed by `tanh`, rad/s.
    pub smoothing_rad_per_s: f64,
    /// b_v, viscous friction added to the paper's b_j, N·m·s/rad (0: none).
    pub viscous_nms_per_rad: f64,
}

impl JointFriction {
    /// No friction beyond the paper's b_j (ω_s = 0.05 rad/s, used once τ_c is set).
    pub const NONE: JointFriction = JointFriction {
        coulomb_nm: 0.0,
        smoothing_rad_per_s: 0.05,
        viscous_nms_per_rad: 0.0,
    };

    /// The friction torque at joint speed `x2_rad_per_s`, N·m (opposes the motion).
    #[inline]
    pub fn torque_nm(&self, x2_rad_per_s: f64) -> f64 {
        self.coulomb_nm * crate::math::tanh(x2_rad_per_s / self.smoothing_rad_per_s)
            + self.viscous_nms_per_rad * x2_rad_per_s
    }
}

impl Default for JointFriction {
    fn default() -> Self {
        JointFriction::NONE
    }
}

/// Kelvin–Voigt tendon damping: `c·ṡ` added to the tension while taut (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TendonViscoelasticity {
    /// c, N·s/m (0: none).
    pub damping_ns_per_m: f64,
}

/// Play between each motor and its tendon's spool (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MotorBacklash {
    /// h, the total width of the dead band, rad of motor angle (0: none).
    pub play_rad: f64,
}

/// How the drift approaches its full value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DriftShape {
    /// `φ(t) = 1 − exp(−t/τ)` (creep under a steady load).
    #[default]
    Exponential,
    /// `φ(t) = min(t/τ, 1)`.
    Linear,
}

impl DriftShape {
    /// `exponential`, `linear`.
    pub const fn name(self) -> &'static str {
        match self {
            DriftShape::Exponential => "exponential",
            DriftShape::Linear => "linear",
        }
    }
}

/// Tendon creep: slack length and stiffness changing with time on the drift clock (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TendonDrift {
    /// Δℓ, the growth of each tendon's slack length at full drift, m (0: none; positive: the tendon lengthens).
    pub slack_creep_m: f64,
    /// κ, the relative change of k_T at full drift (0: none; 0.05: 5 % stiffer), above −1.
    pub stiffness_change: f64,
    /// τ, the drift's time constant (exponential) or ramp duration (linear), s.
    pub time_constant_s: f64,
    /// φ(t).
    pub shape: DriftShape,
    /// The drift clock at the start of every test movement and closed-loop run, s (babbling starts at 0).
    pub elapsed_at_test_s: f64,
}

impl TendonDrift {
    /// No drift (τ = 600 s, tests at 600 s, used once a magnitude is set).
    pub const NONE: TendonDrift = TendonDrift {
        slack_creep_m: 0.0,
        stiffness_change: 0.0,
        time_constant_s: 600.0,
        shape: DriftShape::Exponential,
        elapsed_at_test_s: 600.0,
    };

    /// φ(t) at drift-clock time `t_s`, in [0, 1].
    #[inline]
    pub fn fraction(&self, t_s: f64) -> f64 {
        match self.shape {
            DriftShape::Exponential => 1.0 - crate::math::exp(-t_s / self.time_constant_s),
            DriftShape::Linear => (t_s / self.time_constant_s).min(1.0),
        }
    }
}

impl Default for TendonDrift {
    fn default() -> Self {
        TendonDrift::NONE
    }
}

/// Every effect of a real plant the paper's model leaves out (module docs). `Default` is the paper's ideal plant.
///
/// Any value other than the default runs the effects' code path; with every magnitude 0 that path reproduces the
/// ideal plant bit for bit (tested).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlantEffects {
    /// Joint Coulomb and viscous friction.
    pub friction: JointFriction,
    /// Tendon damping.
    pub viscoelasticity: TendonViscoelasticity,
    /// Motor-side play.
    pub backlash: MotorBacklash,
    /// Tendon creep.
    pub drift: TendonDrift,
}

impl PlantEffects {
    /// The paper's ideal plant (the default).
    pub const IDEAL: PlantEffects = PlantEffects {
        friction: JointFriction::NONE,
        viscoelasticity: TendonViscoelasticity {
            damping_ns_per_m: 0.0,
        },
        backlash: MotorBacklash { play_rad: 0.0 },
        drift: TendonDrift::NONE,
    };

    /// Whether these are exactly the defaults (the ideal plant's code path; serde leaves such a field out).
    pub fn is_ideal(&self) -> bool {
        *self == PlantEffects::IDEAL
    }

    /// The preset these effects equal, if any.
    pub fn preset(&self) -> Option<PlantEffectsPreset> {
        PlantEffectsPreset::ALL.into_iter().find(|p| p.effects() == *self)
    }

    /// A provenance label: the preset's name, or `custom`.
    pub fn label(&self) -> &'static str {
        self.preset().map_or("custom", PlantEffectsPreset::name)
    }

    /// Checks every parameter on its own (finite, non-negative magnitudes, positive ω_s and τ, κ above −1), with
    /// errors naming the field (`friction.coulomb_nm`, …) and the value.
    pub fn validate(&self) -> Result<(), SimError> {
        let check = |name: &'static str, value: f64, ok: bool, reason: &'static str| {
            if value.is_finite() && ok {
                Ok(())
            } else {
                Err(SimError::InvalidParameter { name, value, reason })
            }
        };
        const NON_NEGATIVE: &str = "must be non-negative and finite";
        const POSITIVE: &str = "must be positive and finite";
        let f = &self.friction;
        check(
            "friction.coulomb_nm",
            f.coulomb_nm,
            f.coulomb_nm >= 0.0,
            NON_NEGATIVE,
        )?;
        check(
            "friction.smoothing_rad_per_s",
            f.smoothing_rad_per_s,
            f.smoothing_rad_per_s > 0.0,
            POSITIVE,
        )?;
        check(
            "friction.viscous_nms_per_rad",
            f.viscous_nms_per_rad,
            f.viscous_nms_per_rad >= 0.0,
            NON_NEGATIVE,
        )?;
        let c = self.viscoelasticity.damping_ns_per_m;
        check("viscoelasticity.damping_ns_per_m", c, c >= 0.0, NON_NEGATIVE)?;
        let h = self.backlash.play_rad;
        check("backlash.play_rad", h, h >= 0.0, NON_NEGATIVE)?;
        let d = &self.drift;
        check("drift.slack_creep_m", d.slack_creep_m, true, "must be finite")?;
        check(
            "drift.stiffness_change",
            d.stiffness_change,
            d.stiffness_change > -1.0,
            "must be finite and above -1 (k_T must stay positive)",
        )?;
        check(
            "drift.time_constant_s",
            d.time_constant_s,
            d.time_constant_s > 0.0,
            POSITIVE,
        )?;
        check(
            "drift.elapsed_at_test_s",
            d.elapsed_at_test_s,
            d.elapsed_at_test_s >= 0.0,
            NON_NEGATIVE,
        )?;
        Ok(())
    }

    /// [`PlantEffects::validate`], and the Euler stability of the smoothed Coulomb term on this plant:
    /// `dt·τ_c/(ω_s·I_j) < 1` (half the stability limit of 2).
    pub fn validate_for(&self, dt_s: f64, joint_inertia_kg_m2: f64) -> Result<(), SimError> {
        self.validate()?;
        let f = &self.friction;
        let stiffness = dt_s * f.coulomb_nm / (f.smoothing_rad_per_s * joint_inertia_kg_m2);
        if stiffness >= 1.0 {
            return Err(SimError::InvalidParameter {
                name: "friction.smoothing_rad_per_s",
                value: f.smoothing_rad_per_s,
                reason: "too small for this Coulomb torque: the explicit step needs dt·τ_c/(ω_s·I_j) < 1",
            });
        }
        Ok(())
    }
}

/// The named sets of plant effects (`--plant-effects`). Magnitudes and their sources: docs/plant-effects.md.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlantEffectsPreset {
    /// The paper's ideal plant (the default: every result of the reproduction).
    #[default]
    Ideal,
    /// Joint friction: τ_c = 1e-3 N·m (smoothed over ω_s = 0.05 rad/s), b_v = 1e-4 N·m·s/rad (twice the paper's b_j).
    Friction,
    /// Tendon damping c = 2 N·s/m.
    Viscoelastic,
    /// 1° (0.017 45 rad) of play between each motor and its spool.
    Backlash,
    /// Tendon creep: slack length +1 mm and k_T +5 % with τ = 600 s (exponential); tests 600 s after training.
    Drift,
    /// All four at once.
    All,
}

impl PlantEffectsPreset {
    /// Every preset, the ideal plant first.
    pub const ALL: [PlantEffectsPreset; 6] = [
        PlantEffectsPreset::Ideal,
        PlantEffectsPreset::Friction,
        PlantEffectsPreset::Viscoelastic,
        PlantEffectsPreset::Backlash,
        PlantEffectsPreset::Drift,
        PlantEffectsPreset::All,
    ];

    /// `ideal`, `friction`, `viscoelastic`, `backlash`, `drift`, `all`.
    pub const fn name(self) -> &'static str {
        match self {
            PlantEffectsPreset::Ideal => "ideal",
            PlantEffectsPreset::Friction => "friction",
            PlantEffectsPreset::Viscoelastic => "viscoelastic",
            PlantEffectsPreset::Backlash => "backlash",
            PlantEffectsPreset::Drift => "drift",
            PlantEffectsPreset::All => "all",
        }
    }

    /// The preset's parameters (sources: docs/plant-effects.md).
    pub const fn effects(self) -> PlantEffects {
        const FRICTION: JointFriction = JointFriction {
            coulomb_nm: 1.0e-3,
            smoothing_rad_per_s: 0.05,
            viscous_nms_per_rad: 1.0e-4,
        };
        const VISCOELASTIC: TendonViscoelasticity = TendonViscoelasticity {
            damping_ns_per_m: 2.0,
        };
        const BACKLASH: MotorBacklash = MotorBacklash {
            play_rad: core::f64::consts::PI / 180.0,
        };
        const DRIFT: TendonDrift = TendonDrift {
            slack_creep_m: 1.0e-3,
            stiffness_change: 0.05,
            ..TendonDrift::NONE
        };
        let ideal = PlantEffects::IDEAL;
        match self {
            PlantEffectsPreset::Ideal => ideal,
            PlantEffectsPreset::Friction => PlantEffects {
                friction: FRICTION,
                ..ideal
            },
            PlantEffectsPreset::Viscoelastic => PlantEffects {
                viscoelasticity: VISCOELASTIC,
                ..ideal
            },
            PlantEffectsPreset::Backlash => PlantEffects {
                backlash: BACKLASH,
                ..ideal
            },
            PlantEffectsPreset::Drift => PlantEffects {
                drift: DRIFT,
                ..ideal
            },
            PlantEffectsPreset::All => PlantEffects {
                friction: FRICTION,
                viscoelasticity: VISCOELASTIC,
                backlash: BACKLASH,
                drift: DRIFT,
            },
        }
    }
}

impl fmt::Display for PlantEffectsPreset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for PlantEffectsPreset {
    type Err = UnknownPreset;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        PlantEffectsPreset::ALL
            .into_iter()
            .find(|p| p.name() == text)
            .ok_or_else(|| UnknownPreset {
                given: text.to_string(),
                expected: "ideal|friction|viscoelastic|backlash|drift|all",
            })
    }
}

impl fmt::Display for PlantEffects {
    /// The text `FromStr` reads back to the same values: a preset's name, or `ideal,key=value…` of every value that
    /// differs from the ideal plant (`ideal,backlash.play_rad=0.01`).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&spec::to_text(self))
    }
}

impl FromStr for PlantEffects {
    type Err = PlantEffectsSpecError;

    /// `preset[,key=value…]`: a [`PlantEffectsPreset`] and any parameters changed from it, keys as the fields'
    /// serde paths (`friction.coulomb_nm=0.05`, `drift.shape=linear`); the result validated.
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        spec::parse(text)
    }
}

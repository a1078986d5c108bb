//! The four feedback-linearised test movements (SPEC §3.5–§3.7): their references, simulation (explicit Euler at
//! 1 ms, no hard stops), scoring window (SPEC §9.5) and in-bounds filter (SPEC §9.6).

use core::f64::consts::PI;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::controller::{FblController, FblGains, ReferenceSample, SlackTendon};
use crate::error::SimError;
use crate::integrate::{check_finite, Integrator};
use crate::plant::{MotorDampingPreset, Plant, PlantParams, State, TendonPreset, Tendons};
use crate::signals::{Recording, RecordingBuilder};
use crate::trajectory::{
    AngleReference, BlendedSinusoid, CosineStiffness, PointToPoint, StiffnessReference, DELAY_S, TRANSITION_S,
};

/// Amplitude of the sinusoidal joint-angle movements, rad: ±45° about π (SPEC §3.5).
pub const SINUSOID_AMPLITUDE_RAD: f64 = PI / 4.0;
/// Random steps per point-to-point movement before the extra ones (SPEC §3.5): 100 (200 in angle-step/stiff-step).
const STEPS: usize = 100;

/// One of the four test movements (SPEC §3.5, paper eqs 14–17).
///
/// Its one spelling is [`Movement::name`] (`Display`, serde, JSON keys); `FromStr` also takes the command line's
/// [`Movement::cli_name`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Movement {
    /// Sinusoidal angle (±45°, f), cosine stiffness at 2f (eq. 14).
    AngleSinStiffSin,
    /// Sinusoidal angle, point-to-point stiffness with 3/f steps (eq. 15).
    AngleSinStiffStep,
    /// Point-to-point angle over the full range with 3/f steps, cosine stiffness at f (eq. 16).
    AngleStepStiffSin,
    /// Point-to-point angle and stiffness, 1/f steps (eq. 17).
    AngleStepStiffStep,
}

impl Movement {
    /// The four movements, in this order.
    pub const ALL: [Movement; 4] = [
        Movement::AngleSinStiffSin,
        Movement::AngleSinStiffStep,
        Movement::AngleStepStiffSin,
        Movement::AngleStepStiffStep,
    ];

    /// Snake-case name, used as a JSON key: `angle_sin_stiff_sin`, …
    pub fn name(self) -> &'static str {
        match self {
            Movement::AngleSinStiffSin => "angle_sin_stiff_sin",
            Movement::AngleSinStiffStep => "angle_sin_stiff_step",
            Movement::AngleStepStiffSin => "angle_step_stiff_sin",
            Movement::AngleStepStiffStep => "angle_step_stiff_step",
        }
    }

    /// Command-line name: `angle-sin-stiff-sin`, …
    pub fn cli_name(self) -> &'static str {
        match self {
            Movement::AngleSinStiffSin => "angle-sin-stiff-sin",
            Movement::AngleSinStiffStep => "angle-sin-stiff-step",
            Movement::AngleStepStiffSin => "angle-step-stiff-sin",
            Movement::AngleStepStiffStep => "angle-step-stiff-step",
        }
    }

    /// The movement whose [`Movement::cli_name`] (or [`Movement::name`]) is `name`.
    pub fn from_cli_name(name: &str) -> Option<Movement> {
        Movement::ALL
            .into_iter()
            .find(|m| m.cli_name() == name || m.name() == name)
    }

    /// Whether the joint angle follows a sinusoid (the movements of the frequency sweep).
    pub fn angle_is_sinusoid(self) -> bool {
        matches!(self, Movement::AngleSinStiffSin | Movement::AngleSinStiffStep)
    }
}

impl std::fmt::Display for Movement {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A name that is no movement (from [`Movement`]'s `FromStr`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownMovement(pub String);

impl std::fmt::Display for UnknownMovement {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let names: Vec<&str> = Movement::ALL.iter().map(|m| m.cli_name()).collect();
        write!(
            f,
            "unknown movement `{}`; use one of: {}",
            self.0,
            names.join(", ")
        )
    }
}

impl std::error::Error for UnknownMovement {}

impl std::str::FromStr for Movement {
    type Err = UnknownMovement;

    /// [`Movement::from_cli_name`]: the command-line or the snake-case name.
    fn from_str(name: &str) -> Result<Movement, UnknownMovement> {
        Movement::from_cli_name(name).ok_or_else(|| UnknownMovement(name.to_string()))
    }
}

/// Settings of one test movement.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MovementConfig {
    /// Which movement.
    pub movement: Movement,
    /// Movement frequency f, Hz (1 Hz in the main experiment; SPEC §3.6).
    pub frequency_hz: f64,
    /// Joint-stiffness range `(lo, hi)`, N·m/rad: (20, 50), or (150, 650) for very-high stiffness. The movement
    /// starts at `lo`.
    pub stiffness_range_nm_per_rad: (f64, f64),
    /// The plant tracked (the reference depends only on the movement, f, the stiffness range, the plant's angle
    /// bounds, dt and the seed, so one realisation can be tracked by several plants; SPEC §3.7).
    pub plant: PlantParams,
    /// Seed of the ChaCha8 generator the random step targets come from (angle targets first, then stiffness).
    pub seed: u64,
    /// Integration scheme (Euler by default).
    pub integrator: Integrator,
    /// Controller gains.
    pub gains: FblGains,
}

impl MovementConfig {
    /// The main experiment (SPEC §3.5): the paper's plant, 1 Hz, stiffness [20, 50] N·m/rad, Euler.
    pub fn main(movement: Movement, seed: u64) -> Self {
        MovementConfig {
            movement,
            frequency_hz: 1.0,
            stiffness_range_nm_per_rad: (20.0, 50.0),
            plant: PlantParams::default(),
            seed,
            integrator: Integrator::Euler,
            gains: FblGains::default(),
        }
    }

    /// A frequency-sweep movement (SPEC §3.6, §9.14): f ∈ {0.5, 1, 2, 4} Hz in the paper; only the two
    /// sinusoidal-angle movements.
    pub fn frequency_variant(movement: Movement, frequency_hz: f64, seed: u64) -> Result<Self, SimError> {
        if !movement.angle_is_sinusoid() {
            return Err(SimError::InvalidParameter {
                name: "movement",
                value: frequency_hz,
                reason: "the frequency sweep has only the sinusoidal-angle movements",
            });
        }
        let config = MovementConfig {
            frequency_hz,
            ..MovementConfig::main(movement, seed)
        };
        config.validate()?;
        Ok(config)
    }

    /// A movement of the plant sweep (SPEC §3.7): the main-experiment reference tracked by a preset plant.
    pub fn plant_variant(
        movement: Movement,
        tendon: TendonPreset,
        damping: MotorDampingPreset,
        seed: u64,
    ) -> Self {
        MovementConfig {
            plant: PlantParams::with_presets(tendon, damping),
            ..MovementConfig::main(movement, seed)
        }
    }

    /// The very-high-stiffness movement (SPEC §3.7): k_T = 2 N, b_T = 1000 /m, stiffness [150, 650] N·m/rad, 1 ms.
    pub fn very_high_stiffness(movement: Movement, seed: u64) -> Self {
        MovementConfig {
            stiffness_range_nm_per_rad: (150.0, 650.0),
            plant: PlantParams::with_presets(TendonPreset::VeryHigh, MotorDampingPreset::Nominal),
            ..MovementConfig::main(movement, seed)
        }
    }

    /// Checks the plant, the frequency and the stiffness range (the lower end must exceed the zero-stretch
    /// stiffness 2·r_j²·k_T·b_T so both tendons start taut).
    pub fn validate(&self) -> Result<(), SimError> {
        self.plant.validate()?;
        let f = self.frequency_hz;
        if !(f.is_finite() && f > 0.0) || (1.0 / (f * self.plant.dt_s)).round() < 1.0 {
            return Err(SimError::InvalidParameter {
                name: "frequency_hz",
                value: f,
                reason: "must be positive, finite and below the sample rate",
            });
        }
        let (lo, hi) = self.stiffness_range_nm_per_rad;
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(SimError::InvalidParameter {
                name: "stiffness_range_nm_per_rad",
                value: lo,
                reason: "must be a finite range with lo < hi",
            });
        }
        if lo <= self.plant.zero_stretch_joint_stiffness_nm_per_rad() {
            return Err(SimError::InvalidParameter {
                name: "stiffness_range_nm_per_rad",
                value: lo,
                reason: "the lower end must exceed the zero-stretch joint stiffness 2·r_j²·k_T·b_T",
            });
        }
        if self
            .layout()
            .step_samples
            .is_some_and(|s| s < self.transition_samples())
        {
            return Err(SimError::InvalidParameter {
                name: "frequency_hz",
                value: f,
                reason: "too high: a step would be shorter than the 0.5 s point-to-point transition",
            });
        }
        for g in self.gains.position.iter().chain(&self.gains.stiffness) {
            if !g.is_finite() {
                return Err(SimError::InvalidParameter {
                    name: "gains",
                    value: *g,
                    reason: "must be finite",
                });
            }
        }
        Ok(())
    }

    fn samples(&self, seconds: f64) -> usize {
        (seconds / self.plant.dt_s).round() as usize
    }

    fn transition_samples(&self) -> usize {
        self.samples(TRANSITION_S)
    }

    fn layout(&self) -> Layout {
        let dt = self.plant.dt_s;
        let delay = self.samples(DELAY_S);
        let period = (1.0 / (self.frequency_hz * dt)).round() as usize;
        match self.movement {
            // 10 periods, scored: the last 3 (trim D + 7 periods).
            Movement::AngleSinStiffSin => Layout {
                samples: delay + 10 * period,
                trim: delay + 7 * period,
                step_samples: None,
                segments: 0,
            },
            // Steps of 3/f, 100 + 3 extra (+1 segment, truncated); trim D + 3 steps (SPEC §9.5).
            Movement::AngleSinStiffStep => Layout {
                samples: delay + (STEPS + 3) * 3 * period + 1,
                trim: delay + 3 * 3 * period,
                step_samples: Some(3 * period),
                segments: STEPS + 3 + 1,
            },
            // Steps of 3/f, 100 + 5 extra; trim D + 5 steps.
            Movement::AngleStepStiffSin => Layout {
                samples: delay + (STEPS + 5) * 3 * period + 1,
                trim: delay + 5 * 3 * period,
                step_samples: Some(3 * period),
                segments: STEPS + 5 + 1,
            },
            // Steps of 1/f, 200 + 5 extra; trim D + 5 steps.
            Movement::AngleStepStiffStep => Layout {
                samples: delay + (2 * STEPS + 5) * period + 1,
                trim: delay + 5 * period,
                step_samples: Some(period),
                segments: 2 * STEPS + 5 + 1,
            },
        }
    }

    /// Samples simulated (SPEC §3.5 with exact integers): 10300, 309301, 315301, 205301 at 1 Hz.
    pub fn sample_count(&self) -> usize {
        self.layout().samples
    }

    /// Samples dropped at the start (SPEC §9.5): 7300, 9300, 15300, 5300 at 1 Hz.
    pub fn trim_samples(&self) -> usize {
        self.layout().trim
    }

    /// The reference trajectories (random step targets drawn from `seed`).
    pub fn reference(&self) -> Result<MovementReference, SimError> {
        self.validate()?;
        let dt = self.plant.dt_s;
        let layout = self.layout();
        let (lb, ub) = (
            self.plant.joint_angle_lower_bound_rad,
            self.plant.joint_angle_upper_bound_rad,
        );
        let center = (lb + ub) / 2.0;
        let (lo, hi) = self.stiffness_range_nm_per_rad;
        let f = self.frequency_hz;
        let transition = self.transition_samples();
        let first_start = self.samples(DELAY_S).saturating_sub(transition / 2);
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let steps = |rng: &mut ChaCha8Rng, lo: f64, hi: f64, initial: f64| {
            PointToPoint::random(
                rng,
                lo,
                hi,
                initial,
                layout.segments,
                first_start,
                layout.step_samples.unwrap_or(1),
                transition,
                dt,
            )
        };
        let sinusoid = |blend_s: f64| {
            AngleReference::Sinusoid(BlendedSinusoid::new(
                center,
                SINUSOID_AMPLITUDE_RAD,
                f,
                DELAY_S,
                blend_s,
                dt,
            ))
        };
        let (angle, stiffness) = match self.movement {
            Movement::AngleSinStiffSin => {
                // Stiffness at 2f (SPEC §9.14, §9.18); blend T_f = 0.1 s.
                (
                    sinusoid(0.1),
                    StiffnessReference::Cosine(CosineStiffness::new(lo, hi, 2.0 * f, DELAY_S, dt)),
                )
            }
            Movement::AngleSinStiffStep => (
                sinusoid(1.0 / 6.0),
                StiffnessReference::PointToPoint(steps(&mut rng, lo, hi, lo)),
            ),
            Movement::AngleStepStiffSin => (
                AngleReference::PointToPoint(steps(&mut rng, lb, ub, center)),
                StiffnessReference::Cosine(CosineStiffness::new(lo, hi, f, DELAY_S, dt)),
            ),
            Movement::AngleStepStiffStep => {
                let angle = steps(&mut rng, lb, ub, center);
                let stiffness = steps(&mut rng, lo, hi, lo);
                (
                    AngleReference::PointToPoint(angle),
                    StiffnessReference::PointToPoint(stiffness),
                )
            }
        };
        Ok(MovementReference {
            angle,
            stiffness,
            samples: layout.samples,
            trim: layout.trim,
            dt_s: dt,
        })
    }
}

#[derive(Debug, Clone, Copy)]
struct Layout {
    samples: usize,
    trim: usize,
    step_samples: Option<usize>,
    segments: usize,
}

/// The sampled reference of one movement.
#[derive(Debug, Clone, PartialEq)]
pub struct MovementReference {
    /// Joint-angle reference.
    pub angle: AngleReference,
    /// Joint-stiffness reference.
    pub stiffness: StiffnessReference,
    /// Samples simulated.
    pub samples: usize,
    /// Samples dropped at the start before scoring.
    pub trim: usize,
    /// Sample period, s.
    pub dt_s: f64,
}

impl MovementReference {
    /// The reference at sample `k` (time `k·dt`).
    #[inline]
    pub fn at(&self, k: usize) -> ReferenceSample {
        ReferenceSample {
            angle_rad: self.angle.eval_sample(k),
            stiffness_nm_per_rad: self.stiffness.eval_sample(k),
        }
    }

    /// The reference at time `t_s` (between samples too: the RK4 stages use it).
    #[inline]
    pub fn at_time(&self, t_s: f64) -> ReferenceSample {
        ReferenceSample {
            angle_rad: self.angle.eval(t_s),
            stiffness_nm_per_rad: self.stiffness.eval(t_s),
        }
    }
}

/// A simulated movement, reduced to its scored window.
#[derive(Debug, Clone, PartialEq)]
pub struct MovementRun {
    /// The scored window: the first `trimmed_samples` dropped (SPEC §9.5), derivatives computed after trimming,
    /// then only samples with LB ≤ x1 ≤ UB kept (SPEC §9.6).
    pub recording: Recording,
    /// Samples removed by the in-bounds filter.
    pub excluded_out_of_bounds: usize,
    /// Samples simulated.
    pub simulated_samples: usize,
    /// Samples dropped at the start.
    pub trimmed_samples: usize,
    /// max |x1 − x1d| over the trimmed window (before the in-bounds filter), rad.
    pub max_angle_error_rad: f64,
    /// max |S − Sd| over the trimmed window, N·m/rad.
    pub max_stiffness_error_nm_per_rad: f64,
    /// (min, max) tendon tension over the trimmed window, both tendons, N.
    pub tension_range_n: (f64, f64),
    /// (min, max) motor torque over the trimmed window, both motors, N·m.
    pub torque_range_nm: (f64, f64),
    /// The configuration that produced it.
    pub config: MovementConfig,
}

/// Simulates a test movement under feedback linearisation (SPEC §2, §3): from the static state at the reference's
/// start, step k computes τ_k from X_k and the reference at k, then takes one step (no hard stops, SPEC §9.6).
///
/// With [`Integrator::Euler`] (the default, faithful) τ_k is held over the step. With [`Integrator::Rk4`] the
/// control law is evaluated again at every RK4 stage with the (analytic) reference at the stage's time, i.e. the
/// closed loop of a continuous-time controller is integrated; holding τ_k over an RK4 step instead does not track
/// (errors over 100° in a trial run: the sampled relative-degree-4 loop is not the loop the gains were designed
/// for), so that combination is not offered.
/// A slack tendon is [`SimError::SlackTendon`]; a non-finite state is [`SimError::NonFiniteState`].
///
/// With [`crate::effects`], the controller and the start state are the nominal plant's, the controller reads the
/// tendons from their tensions as load cells would ([`Plant::tendons_from_tensions`]: the nominal tension law no
/// longer maps stretch to tension), the drift clock starts at [`crate::effects::TendonDrift::elapsed_at_test_s`],
/// and the plant with its effects is integrated (the controller's derivative plus what the effects change).
pub fn simulate_movement(config: &MovementConfig) -> Result<MovementRun, SimError> {
    let reference = config.reference()?;
    let mut plant = Plant::new(config.plant)?;
    let nominal = Plant::new(config.plant.nominal())?;
    let controller = FblController::new(nominal, config.gains);
    let dt = config.plant.dt_s;
    let n = reference.samples;
    let trim = reference.trim.min(n);
    let start = reference.at(0);
    let mut x = nominal.static_tracking_state(start.angle_rad[0], start.stiffness_nm_per_rad[0])?;
    plant.start_effects(&x, plant.test_clock_s());
    let has_effects = plant.effect_state().is_some();
    let movement = config.movement.cli_name();
    let context = || format!("movement {movement}");
    check_finite(&x, &context, 0, dt)?;

    let mut raw = RecordingBuilder::with_capacity(n - trim, true, dt);
    let (mut max_angle_error, mut max_stiffness_error) = (0.0f64, 0.0f64);
    // (min, max) of fT1, fT2, τ1, τ2 over the recorded samples, one column each, merged in column order below.
    let mut ranges = [(f64::INFINITY, f64::NEG_INFINITY); 4];
    for k in 0..n {
        let r = reference.at(k);
        let tendons = plant.tendons(&x);
        // With effects the controller reads the tensions as load cells do: its model's law does not hold.
        let fed = if has_effects {
            nominal.tendons_from_tensions(tendons.tension_n)
        } else {
            tendons
        };
        let control = controller
            .control(&x, &fed, &r)
            .map_err(|slack| SimError::SlackTendon {
                movement,
                tendon: slack.tendon,
                step: k,
                time_s: k as f64 * dt,
            })?;
        let u = control.torque_nm;
        if k >= trim {
            let stiffness = plant.joint_stiffness_nm_per_rad(&tendons);
            max_angle_error = max_angle_error.max((x[0] - r.angle_rad[0]).abs());
            max_stiffness_error = max_stiffness_error.max((stiffness - r.stiffness_nm_per_rad[0]).abs());
            let [f1, f2] = tendons.tension_n;
            for (range, v) in ranges.iter_mut().zip([f1, f2, u[0], u[1]]) {
                *range = (range.0.min(v), range.1.max(v));
            }
            raw.push(
                k as f64 * dt,
                &x,
                [f1, f2],
                u,
                stiffness,
                Some([r.angle_rad[0], r.stiffness_nm_per_rad[0]]),
            );
        }
        if k + 1 < n {
            let next = match config.integrator {
                // The controller's derivative is the nominal plant's; the effects add what they change.
                Integrator::Euler if has_effects => {
                    let real = plant.derivative_with(&x, &tendons, u);
                    let model = nominal.derivative_with(&x, &fed, u);
                    core::array::from_fn(|i| x[i] + dt * (control.derivative[i] + (real[i] - model[i])))
                }
                Integrator::Euler => core::array::from_fn(|i| x[i] + dt * control.derivative[i]),
                Integrator::Rk4 => closed_loop_rk4(&plant, &controller, &reference, &x, &tendons, u, k, dt)
                    .map_err(|(slack, t)| SimError::SlackTendon {
                    movement,
                    tendon: slack.tendon,
                    step: k,
                    time_s: t,
                })?,
            };
            check_finite(&next, &context, k + 1, dt)?;
            plant.advance_effects(&x, &next, dt);
            x = next;
        }
    }
    // Each pair is a fold over its column in sample order; folding the second column's pair into the first's is
    // the fold over both columns in turn.
    let merge = |a: (f64, f64), b: (f64, f64)| (a.0.min(b.0), a.1.max(b.1));
    let tension_range_n = merge(ranges[0], ranges[1]);
    let torque_range_nm = merge(ranges[2], ranges[3]);
    let mut recording: Recording = raw.finish();
    let (lb, ub) = (
        config.plant.joint_angle_lower_bound_rad,
        config.plant.joint_angle_upper_bound_rad,
    );
    let in_bounds = |a: &f64| (lb..=ub).contains(a);
    let excluded_out_of_bounds = if recording.joint_angle_rad().iter().all(in_bounds) {
        0
    } else {
        let keep: Vec<bool> = recording.joint_angle_rad().iter().map(in_bounds).collect();
        recording.retain(&keep)
    };
    Ok(MovementRun {
        recording,
        excluded_out_of_bounds,
        simulated_samples: n,
        trimmed_samples: trim,
        max_angle_error_rad: max_angle_error,
        max_stiffness_error_nm_per_rad: max_stiffness_error,
        tension_range_n,
        torque_range_nm,
        config: *config,
    })
}

/// One RK4 step of the closed loop `Ẋ = F(X, τ(X, r(t)))` from sample `k` (τ at the first stage is `u`).
#[allow(clippy::too_many_arguments)]
fn closed_loop_rk4(
    plant: &Plant,
    controller: &FblController,
    reference: &MovementReference,
    x: &State,
    tendons: &Tendons,
    u: [f64; 2],
    k: usize,
    dt: f64,
) -> Result<State, (SlackTendon, f64)> {
    let t = k as f64 * dt;
    let stage = |xs: &State, ts: f64| -> Result<State, (SlackTendon, f64)> {
        let tend = plant.tendons(xs);
        let fed = if plant.effect_state().is_some() {
            controller.plant().tendons_from_tensions(tend.tension_n)
        } else {
            tend
        };
        let us = controller
            .torques(xs, &fed, &reference.at_time(ts))
            .map_err(|e| (e, ts))?;
        Ok(plant.derivative_with(xs, &tend, us))
    };
    let add = |a: &State, h: f64, d: &State| -> State { core::array::from_fn(|i| a[i] + h * d[i]) };
    let k1 = plant.derivative_with(x, tendons, u);
    let k2 = stage(&add(x, dt / 2.0, &k1), t + dt / 2.0)?;
    let k3 = stage(&add(x, dt / 2.0, &k2), t + dt / 2.0)?;
    let k4 = stage(&add(x, dt, &k3), t + dt)?;
    Ok(core::array::from_fn(|i| {
        x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    }))
}

//! A test movement under feedback linearisation (SPEC §2) with the controller fed the joint angle from a pluggable
//! source: the true state (as [`crate::simulate_movement`]) or an estimator reading the sensor signals, its
//! estimates reaching the controller a configurable number of samples late (1 on real hardware).
//!
//! Each 1 ms step k: the sensors ([`SensorStream`] of the config's [`SensorModel`]) sample the true state; the
//! estimator turns the sample into x̂1, which arrives `delay` steps later; the [`JointStateFilter`] (code a firmware
//! runs) makes from the estimates that have arrived the angle and velocity at step k; the controller computes τ_k
//! from them, the measured motor states (encoders) and the tendon tensions — the tension law at the fed-back angle,
//! or the load cells' readings ([`ControllerTensions`]); the plant integrates one Euler step under τ_k with the true
//! dynamics. (The controller is very sensitive to lag: fed a one-step-late angle, or a backward-difference velocity,
//! it loses the movement within half a second; the filters remove that lag.)
//!
//! A slack tendon (at the state the controller sees), a torque beyond the limit, a refused estimate or a non-finite
//! state ends the run early with the step, time and reason; the samples so far are kept.
//!
//! The sensor signals are causal. Under ideal sensors: angles, velocities and tensions from the state, accelerations,
//! tension rates and their rates as backward differences (the training recordings' derivatives are central
//! differences, so the two sets that read derivatives, `all` and `all-motor`, see slightly different inputs here).
//! Under a real sensor model every rate is derived from the measured signals as in training ([`SensorStream`]).

use std::fmt;

use estimator::{JointModel, JointObserver, JointStatePredictor, SensorySet, Signal};

use crate::controller::FblController;
use crate::error::SimError;
use crate::integrate::check_finite;
use crate::movement::MovementConfig;
use crate::plant::{Plant, State};
use crate::sensors::{SensorModel, SensorStream};

mod portable;

pub use portable::{
    joint_filter, plant_constants, reference_in, simulate_with_controller, simulate_with_remote_controller,
    PortableController, Precision, RemoteController,
};

/// Turns one sample of the twelve sensor signals ([`Signal::ALL`] order) into a joint-angle estimate (rad).
pub trait JointAngleEstimator {
    /// The estimate, or `None` if the estimator refuses the sample (e.g. a non-finite input).
    fn estimate_rad(&mut self, signals: &[f64; 12]) -> Option<f64>;

    /// (estimates flagged as extrapolating, estimates made) so far; `(0, 0)` for an estimator that does not count
    /// them.
    fn extrapolation_counts(&self) -> (usize, usize) {
        (0, 0)
    }

    /// The estimate and whether it extrapolates (the supervisor of the portable controllers counts those); by
    /// default [`JointAngleEstimator::estimate_rad`], never extrapolating.
    fn estimate(&mut self, signals: &[f64; 12]) -> Option<(f64, bool)> {
        self.estimate_rad(signals).map(|angle| (angle, false))
    }
}

/// Where the controller's joint angle and velocity come from.
pub enum Feedback<'a> {
    /// The true state, as in the paper's test movements.
    TrueState,
    /// The true joint angle and velocity, at once, with the measured motor states and the controller's tensions
    /// from `tensions`: the baseline of a controller form, without the estimator.
    TrueJointState {
        /// Where the controller's tendon tensions come from.
        tensions: ControllerTensions,
    },
    /// An estimator's angles, `delay_samples` late, turned into the angle and velocity at the control step by
    /// `filter`.
    Estimated {
        /// The estimator.
        estimator: &'a mut dyn JointAngleEstimator,
        /// Samples between a measurement and the control step that uses it (1 on real hardware).
        delay_samples: u16,
        /// How the angle and velocity at the control step are made from the estimates that have arrived.
        filter: JointStateFilter,
        /// Where the controller's tendon tensions come from.
        tensions: ControllerTensions,
    },
}

/// Where a controller fed estimated angles takes the tendon tensions of its Lie derivatives (SPEC §2.2–§2.4) from.
///
/// The controller's model multiplies an angle error by the tendons' stiffness: at the fed-back angle the tension law
/// (SPEC §1.3) is off by k_T·b_T·E·r_j per radian, and the joint acceleration it predicts by S/I_j ≈ 1 700 s⁻² per
/// radian, which the 4th-order loop feeds back. Reading the load cells instead leaves the angle only in gravity's
/// terms and in the k0, k1 feedback (docs/closed-loop.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ControllerTensions {
    /// The tension law at the fed-back angle and the measured motor angles: what a controller without load cells
    /// must do (the motor-only sensory sets).
    #[default]
    Model,
    /// The load cells' readings of this step (the sensor sample), with E_i = fT_i/k_T + 1 (the tension law solved
    /// for E_i; a reading ≤ 0 is a slack tendon), in SPEC §2's expressions: the tension rates still come from the
    /// fed-back velocity, which reaches the jerk L3 through S/I_j.
    Measured,
    /// The load cells' readings and their rates ([`TensionRates`]) in the load-cell form of the Lie derivatives
    /// ([`crate::FblController::lie_terms_from_load_cells`]): the fed-back angle and velocity enter only through
    /// gravity, joint damping and the k0, k1 feedback.
    MeasuredWithRates,
}

impl ControllerTensions {
    /// `model`, `measured` or `measured-rates`.
    pub const fn name(self) -> &'static str {
        match self {
            ControllerTensions::Model => "model",
            ControllerTensions::Measured => "measured",
            ControllerTensions::MeasuredWithRates => "measured-rates",
        }
    }
}

/// How a controller fed estimated angles gets its joint angle and velocity.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum JointStateFilter {
    /// [`JointStatePredictor`]: the parabola through the last three estimates, carried to the control step.
    #[default]
    Predictor,
    /// [`JointObserver`]: the joint's equation of motion driven by the measured tensions, corrected by the estimates
    /// at `bandwidth_hz`.
    Observer {
        /// Correction bandwidth, Hz.
        bandwidth_hz: f64,
    },
}

impl JointStateFilter {
    /// The observer's default correction bandwidth, Hz: the lowest at which exact estimates track like the true
    /// state (docs/closed-loop.md: below it the joint, an inverted pendulum near x1 = π, is left to dead reckoning
    /// on the measured tensions, whose least error grows e-fold every 0.2 s).
    pub const DEFAULT_OBSERVER_BANDWIDTH_HZ: f64 = 10.0;

    /// `predictor`, or `observer-<bandwidth>hz`.
    pub fn label(self) -> String {
        match self {
            JointStateFilter::Predictor => "predictor".to_string(),
            JointStateFilter::Observer { bandwidth_hz } => format!("observer-{bandwidth_hz}hz"),
        }
    }

    /// The f32 joint model of `plant` the observer runs on.
    pub fn joint_model(plant: &Plant) -> JointModel {
        let p = plant.params();
        JointModel {
            inertia_kg_m2: p.joint_inertia_kg_m2 as f32,
            damping_nms_per_rad: p.joint_damping_nms_per_rad as f32,
            gravity_torque_nm: plant.gravity_torque_nm() as f32,
            moment_arm_m: p.joint_moment_arm_m as f32,
        }
    }
}

/// How a controller is fed from an estimator: the measurement delay, the filter that makes the angle and velocity
/// at the control step, and where the tensions of its model come from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopFeedback {
    /// Samples between a sensor sample and the control step that uses its estimate (1 on real hardware).
    pub delay_samples: u16,
    /// The angle and velocity filter.
    pub filter: JointStateFilter,
    /// The controller's tensions.
    pub tensions: ControllerTensions,
}

impl LoopFeedback {
    /// What a network of `set` controls best on (docs/closed-loop.md): the quadratic predictor over the estimates,
    /// and where the set reads both tendon tensions the load cells' readings and rates in the controller's
    /// model ([`ControllerTensions::MeasuredWithRates`]), otherwise the tension law at the estimated angle.
    pub fn recommended(set: SensorySet, delay_samples: u16) -> LoopFeedback {
        if reads_tensions(set) {
            LoopFeedback {
                delay_samples,
                filter: JointStateFilter::Predictor,
                tensions: ControllerTensions::MeasuredWithRates,
            }
        } else {
            LoopFeedback::estimate_only(delay_samples)
        }
    }

    /// The feedbacks `insideout sweep closed-loop` runs a network of `set` on: [`LoopFeedback::estimate_only`]
    /// and, where the set reads the tensions, the load cells in SPEC §2's expressions with the joint observer
    /// (at its default bandwidth), and [`LoopFeedback::recommended`].
    pub fn studied(set: SensorySet, delay_samples: u16) -> Vec<LoopFeedback> {
        let mut feedbacks = vec![LoopFeedback::estimate_only(delay_samples)];
        if reads_tensions(set) {
            feedbacks.push(LoopFeedback {
                delay_samples,
                filter: JointStateFilter::Observer {
                    bandwidth_hz: JointStateFilter::DEFAULT_OBSERVER_BANDWIDTH_HZ,
                },
                tensions: ControllerTensions::Measured,
            });
            feedbacks.push(LoopFeedback::recommended(set, delay_samples));
        }
        feedbacks
    }

    /// What a portable controller (`insideout-control`, [`PortableController`]) of a network of `set` runs on
    /// under `sensors`: the joint observer at [`LoopFeedback::portable_observer_bandwidth_hz`] (driven by the load
    /// cells, or by the tension law at its own angle for a set without them) and the load cells where the set has
    /// them. The predictor differentiates the estimate's noise: under typical sensors the PD controller on it asks
    /// for torques beyond the limit within 12 ms (docs/closed-loop.md).
    pub fn portable(set: SensorySet, sensors: crate::SensorPreset, delay_samples: u16) -> LoopFeedback {
        LoopFeedback {
            delay_samples,
            filter: JointStateFilter::Observer {
                bandwidth_hz: Self::portable_observer_bandwidth_hz(set, sensors),
            },
            tensions: if reads_tensions(set) {
                ControllerTensions::MeasuredWithRates
            } else {
                ControllerTensions::Model
            },
        }
    }

    /// The observer bandwidth of [`LoopFeedback::portable`], Hz: for a set with load cells 40 (the estimate
    /// followed closely) except under harsh sensors, 5 (their estimate's error, 0.23° MAE, made the loop leave the
    /// babbled range at 20 Hz and track at 4° at 10 Hz); for a motor-only set 2 (its estimate is off by about 1°:
    /// under typical sensors PD tracked at 1.7° at 2 Hz, 3.5° at 5 Hz, 4.6° at 10 Hz; docs/closed-loop.md).
    pub fn portable_observer_bandwidth_hz(set: SensorySet, sensors: crate::SensorPreset) -> f64 {
        match (reads_tensions(set), sensors) {
            (false, _) => 2.0,
            (true, crate::SensorPreset::Harsh) => 5.0,
            (true, _) => 40.0,
        }
    }

    /// Refuses, for a portable controller, a feedback that reads load cells `set` does not have (the observer
    /// runs on the tension law there, so only measured tensions are refused).
    pub fn check_portable(&self, set: SensorySet) -> Result<(), MissingLoadCells> {
        match self.tensions {
            ControllerTensions::Measured | ControllerTensions::MeasuredWithRates if !reads_tensions(set) => {
                Err(MissingLoadCells {
                    what: "measured controller tensions",
                    set: set.cli_name(),
                })
            }
            _ => Ok(()),
        }
    }

    /// The controller fed only the estimated angle: the quadratic predictor and the tension law at the estimate.
    pub fn estimate_only(delay_samples: u16) -> LoopFeedback {
        LoopFeedback {
            delay_samples,
            filter: JointStateFilter::Predictor,
            tensions: ControllerTensions::Model,
        }
    }

    /// Refuses a feedback that reads a load cell the network's set does not have (the observer and measured
    /// tensions both do), naming what is missing.
    pub fn check(&self, set: SensorySet) -> Result<(), MissingLoadCells> {
        if reads_tensions(set) {
            return Ok(());
        }
        let what = match (self.filter, self.tensions) {
            (JointStateFilter::Observer { .. }, _) => "the joint observer",
            (_, ControllerTensions::Measured | ControllerTensions::MeasuredWithRates) => {
                "measured controller tensions"
            }
            _ => return Ok(()),
        };
        Err(MissingLoadCells {
            what,
            set: set.cli_name(),
        })
    }

    /// `observer-10hz, measured tensions`: the filter and the tensions, for records and tables (the delay is
    /// recorded beside it).
    pub fn recipe_label(&self) -> String {
        format!("{}, {} tensions", self.filter.label(), self.tensions.name())
    }

    /// `observer-10hz, measured tensions, 1 sample delay`, for titles and tables.
    pub fn label(&self) -> String {
        format!(
            "{}, {} tensions, {} sample delay",
            self.filter.label(),
            self.tensions.name(),
            self.delay_samples
        )
    }
}

/// Whether the set reads both tendon tensions.
pub fn reads_tensions(set: SensorySet) -> bool {
    let signals = set.signals();
    signals.contains(&Signal::Tendon1Tension) && signals.contains(&Signal::Tendon2Tension)
}

/// A feedback that reads load cells a network's sensory set does not have ([`LoopFeedback::check`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MissingLoadCells {
    /// The part that needs them.
    pub what: &'static str,
    /// The set's CLI name.
    pub set: &'static str,
}

impl fmt::Display for MissingLoadCells {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} reads the tendon tensions, which a `{}` network's robot does not measure; use the predictor and \
             model tensions",
            self.what, self.set
        )
    }
}

impl std::error::Error for MissingLoadCells {}

/// The rates of the load cells' readings for [`ControllerTensions::MeasuredWithRates`], in f64: the rise over the
/// next sample of the parabola through the last three readings, (2·f_k − 3·f_k−1 + f_k−2)/dt — the velocity of
/// [`JointStatePredictor`] — which under the plant's Euler step (s_k+1 = s_k + dt·ṡ_k) is the tension law's rate
/// k_T·b_T·E·ṡ to a relative 1e-3. After one reading 0, after two the backward difference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TensionRates {
    history: [[f64; 2]; 3],
    readings: usize,
    dt_s: f64,
}

impl TensionRates {
    /// Rates of readings `dt_s` apart.
    pub fn new(dt_s: f64) -> Self {
        TensionRates {
            history: [[0.0; 2]; 3],
            readings: 0,
            dt_s,
        }
    }

    /// Adds this step's readings of both tendons (N) and returns their rates (N/s).
    pub fn update(&mut self, read_n: [f64; 2]) -> [f64; 2] {
        self.history = [read_n, self.history[0], self.history[1]];
        self.readings = (self.readings + 1).min(3);
        let [a, b, c] = self.history;
        core::array::from_fn(|i| match self.readings {
            3 => (2.0 * a[i] - 3.0 * b[i] + c[i]) / self.dt_s,
            2 => (a[i] - b[i]) / self.dt_s,
            _ => 0.0,
        })
    }
}

/// The filter's state during a run.
enum FilterState {
    Predictor(JointStatePredictor),
    Observer(JointObserver),
}

/// Settings of a closed-loop run besides the movement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosedLoopConfig {
    /// The movement, plant and gains.
    pub movement: MovementConfig,
    /// Simulate only this many seconds from the start (`None`: the whole movement).
    pub seconds: Option<f64>,
    /// |τ| above this, N·m, ends the run ([`LoopEnd::TorqueLimit`]).
    pub torque_limit_nm: f64,
    /// What the robot's sensors make of the state under estimate feedback (the estimator's inputs, the motor
    /// states and, with measured [`ControllerTensions`], the tensions the controller reads). True-state feedback
    /// reads the state itself.
    pub sensors: SensorModel,
    /// Seed of the sensors' noise.
    pub sensor_seed: u64,
}

impl ClosedLoopConfig {
    /// The whole movement of `movement` with a torque limit of [`DEFAULT_TORQUE_LIMIT_NM`].
    pub fn new(movement: MovementConfig) -> Self {
        ClosedLoopConfig {
            movement,
            seconds: None,
            torque_limit_nm: DEFAULT_TORQUE_LIMIT_NM,
            sensors: SensorModel::IDEAL,
            sensor_seed: 0,
        }
    }
}

/// The default torque limit, N·m: ten times the babbling's largest torque (SPEC §4.2), far beyond what the test
/// movements need under true-state feedback.
pub const DEFAULT_TORQUE_LIMIT_NM: f64 = 100.0;

/// Why a closed-loop run ended early.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LoopEnd {
    /// A tendon went slack at the state the controller saw, so its decoupling matrix is singular.
    SlackTendon {
        /// 1 or 2.
        tendon: u8,
    },
    /// A motor torque beyond the limit.
    TorqueLimit {
        /// 1 or 2.
        motor: u8,
        /// The torque asked for, N·m.
        torque_nm: f64,
    },
    /// The estimator refused a sample.
    EstimatorRefused,
    /// The state became non-finite (the loop diverged).
    Diverged,
    /// A portable controller's supervisor stopped tracking ([`insideout_control::SafeReason`]).
    SafeState(insideout_control::SafeReason),
    /// A remote controller (a firmware) gave no step ([`ClosedLoopRun::remote_failure`] says why).
    RemoteFailed,
}

impl fmt::Display for LoopEnd {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LoopEnd::SlackTendon { tendon } => write!(f, "tendon {tendon} went slack at the fed-back state"),
            LoopEnd::TorqueLimit { motor, torque_nm } => {
                write!(
                    f,
                    "motor {motor} asked for {torque_nm:.1} N·m, beyond the torque limit"
                )
            }
            LoopEnd::EstimatorRefused => f.write_str("the estimator refused a sensor sample"),
            LoopEnd::Diverged => f.write_str("the state became non-finite (the loop diverged)"),
            LoopEnd::SafeState(reason) => write!(f, "the controller went to its safe state: {reason}"),
            LoopEnd::RemoteFailed => f.write_str("the remote controller gave no step"),
        }
    }
}

/// Where and why a run ended early.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EarlyEnd {
    /// The step that could not be taken.
    pub step: usize,
    /// Its time, s.
    pub time_s: f64,
    /// Why.
    pub reason: LoopEnd,
}

/// The samples of a closed-loop run (every step from the start, trimmed window included).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ClosedLoopRun {
    /// Time of each step, s.
    pub time_s: Vec<f64>,
    /// The reference joint angle x1d, rad.
    pub reference_rad: Vec<f64>,
    /// The true joint angle x1, rad.
    pub joint_angle_rad: Vec<f64>,
    /// The angle the controller used at that step (the prediction from the delayed estimates; the true angle under
    /// true-state feedback).
    pub fed_back_angle_rad: Vec<f64>,
    /// The estimator's output for the sensor sample of that step (NaN under true-state feedback).
    pub estimated_angle_rad: Vec<f64>,
    /// Motor torques τ1, τ2, N·m.
    pub torque_nm: [Vec<f64>; 2],
    /// Tendon tensions, N.
    pub tension_n: [Vec<f64>; 2],
    /// Steps before the scored window: the movement's trim (SPEC §9.5), or half the steps of a run shorter than
    /// twice the trim (`seconds`).
    pub trimmed_samples: usize,
    /// Set when the run ended before the movement did.
    pub ended_early: Option<EarlyEnd>,
    /// Why a remote controller gave no step ([`LoopEnd::RemoteFailed`]).
    pub remote_failure: Option<String>,
}

impl ClosedLoopRun {
    /// RMS and max of |x1 − x1d| over the scored window (after the trim), degrees; `None` if the run ended before
    /// the window.
    pub fn tracking_error_deg(&self) -> Option<(f64, f64)> {
        let start = self.trimmed_samples.min(self.time_s.len());
        let errors: Vec<f64> = self.joint_angle_rad[start..]
            .iter()
            .zip(&self.reference_rad[start..])
            .map(|(x, r)| (x - r).abs().to_degrees())
            .collect();
        if errors.is_empty() {
            return None;
        }
        let rms = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
        Some((rms, errors.iter().copied().fold(0.0, f64::max)))
    }
}

/// The steps a run of `config` takes of a movement of `samples`.
fn step_count(config: &ClosedLoopConfig, samples: usize, dt: f64) -> Result<usize, SimError> {
    match config.seconds {
        Some(s) if s.is_finite() && s > 0.0 => Ok(samples.min((s / dt).round() as usize + 1)),
        Some(s) => Err(SimError::InvalidParameter {
            name: "seconds",
            value: s,
            reason: "must be positive and finite",
        }),
        None => Ok(samples),
    }
}

/// Runs `config`'s movement in closed loop with `feedback` (see the module documentation).
///
/// Errors are for settings that cannot run at all (a bad plant, reference or start state); everything that goes
/// wrong during the run is an [`EarlyEnd`].
pub fn simulate_closed_loop(
    config: &ClosedLoopConfig,
    mut feedback: Feedback<'_>,
) -> Result<ClosedLoopRun, SimError> {
    let movement = &config.movement;
    let reference = movement.reference()?;
    let mut plant = Plant::new(movement.plant)?;
    // The controller, its model tensions and the start state are the nominal plant's (crate::effects).
    let nominal = Plant::new(movement.plant.nominal())?;
    let controller = FblController::new(nominal, movement.gains);
    let dt = movement.plant.dt_s;
    let steps = step_count(config, reference.samples, dt)?;
    let start = reference.at(0);
    let mut x = nominal.static_tracking_state(start.angle_rad[0], start.stiffness_nm_per_rad[0])?;
    plant.start_effects(&x, plant.test_clock_s());
    let name = movement.movement.cli_name();
    check_finite(&x, &|| format!("closed-loop movement {name}"), 0, dt)?;

    let mut run = ClosedLoopRun {
        trimmed_samples: if reference.trim < steps {
            reference.trim
        } else {
            steps / 2
        },
        ..ClosedLoopRun::default()
    };
    // The estimates on their way to the controller, oldest first, and the predictor they go into on arrival.
    let mut in_flight: std::collections::VecDeque<f64> = std::collections::VecDeque::new();
    let bad_dt = SimError::InvalidParameter {
        name: "dt_s",
        value: dt,
        reason: "must be positive and finite",
    };
    let mut sensors = SensorStream::new(config.sensors, config.sensor_seed, dt).ok_or(bad_dt.clone())?;
    let mut filter = match &feedback {
        Feedback::Estimated {
            filter: JointStateFilter::Observer { bandwidth_hz },
            delay_samples,
            ..
        } => FilterState::Observer(
            JointObserver::new(
                JointStateFilter::joint_model(&plant),
                dt as f32,
                *bandwidth_hz as f32,
                *delay_samples,
            )
            .ok_or(SimError::InvalidParameter {
                name: "observer bandwidth_hz",
                value: *bandwidth_hz,
                reason: "must be positive, below 1/(4π·dt), with a delay of at most 15 samples",
            })?,
        ),
        _ => FilterState::Predictor(JointStatePredictor::new(dt as f32).ok_or(bad_dt)?),
    };
    let (mut fed_angle, mut fed_velocity) = (x[0], x[1]);
    let mut tension_rates = TensionRates::new(dt);
    for k in 0..steps {
        let end = |reason| EarlyEnd {
            step: k,
            time_s: k as f64 * dt,
            reason,
        };
        let r = reference.at(k);
        let tendons = plant.tendons(&x);
        let signals = sensors.measure(&x, &tendons);
        let mut estimated = f64::NAN;
        let at = |signal: Signal| signals[signal.index()];
        let measured_motors = |angle: f64, velocity: f64| -> State {
            [
                angle,
                velocity,
                at(Signal::Motor1Angle),
                at(Signal::Motor1Velocity),
                at(Signal::Motor2Angle),
                at(Signal::Motor2Velocity),
            ]
        };
        let (x_fed, tensions): (State, ControllerTensions) = match &mut feedback {
            Feedback::TrueState => (x, ControllerTensions::Model),
            Feedback::TrueJointState { tensions } => (measured_motors(x[0], x[1]), *tensions),
            Feedback::Estimated {
                estimator,
                delay_samples,
                tensions,
                ..
            } => {
                let Some(estimate) = estimator.estimate_rad(&signals) else {
                    run.ended_early = Some(end(LoopEnd::EstimatorRefused));
                    break;
                };
                estimated = estimate;
                in_flight.push_back(estimate);
                // Until the first estimate arrives, the controller holds the start state.
                if in_flight.len() > usize::from(*delay_samples) {
                    let arrived = in_flight.pop_front().unwrap_or(estimate);
                    let (angle, velocity) = match &mut filter {
                        FilterState::Predictor(predictor) => predictor.update(arrived as f32, *delay_samples),
                        FilterState::Observer(observer) => {
                            if observer.started() {
                                observer.correct(arrived as f32);
                            } else {
                                // The movement starts at rest: the observer starts at the first estimate.
                                observer.start(arrived as f32, 0.0);
                            }
                            observer.state()
                        }
                    };
                    (fed_angle, fed_velocity) = (f64::from(angle), f64::from(velocity));
                }
                (measured_motors(fed_angle, fed_velocity), *tensions)
            }
        };
        let read = [at(Signal::Tendon1Tension), at(Signal::Tendon2Tension)];
        let read_rates = tension_rates.update(read);
        let result = match tensions {
            // Under true-state feedback of the ideal plant, `nominal.tendons(&x)` is `tendons`.
            ControllerTensions::Model => controller.torques(&x_fed, &nominal.tendons(&x_fed), &r),
            ControllerTensions::Measured => {
                controller.torques(&x_fed, &nominal.tendons_from_tensions(read), &r)
            }
            ControllerTensions::MeasuredWithRates => {
                let terms = controller.lie_terms_from_load_cells(&x_fed, read, read_rates);
                controller
                    .control_from_terms(&x_fed, &terms, &r)
                    .map(|c| c.torque_nm)
            }
        };
        let u = match result {
            Ok(u) => u,
            Err(slack) => {
                run.ended_early = Some(end(LoopEnd::SlackTendon { tendon: slack.tendon }));
                break;
            }
        };
        // A NaN torque counts as beyond the limit.
        let within = |t: f64| t.abs() <= config.torque_limit_nm;
        if let Some(motor) = (0..2).find(|&m| !within(u[m])) {
            run.ended_early = Some(end(LoopEnd::TorqueLimit {
                motor: motor as u8 + 1,
                torque_nm: u[motor],
            }));
            break;
        }
        run.time_s.push(k as f64 * dt);
        run.reference_rad.push(r.angle_rad[0]);
        run.joint_angle_rad.push(x[0]);
        run.fed_back_angle_rad.push(x_fed[0]);
        run.estimated_angle_rad.push(estimated);
        for (m, &torque) in u.iter().enumerate() {
            run.torque_nm[m].push(torque);
            run.tension_n[m].push(tendons.tension_n[m]);
        }
        if let FilterState::Observer(observer) = &mut filter {
            if observer.started() {
                observer.advance([
                    signals[Signal::Tendon1Tension.index()] as f32,
                    signals[Signal::Tendon2Tension.index()] as f32,
                ]);
            }
        }
        if k + 1 < steps {
            let Some(next) = plant.euler_step(&x, &tendons, u, dt) else {
                run.ended_early = Some(EarlyEnd {
                    step: k + 1,
                    time_s: (k + 1) as f64 * dt,
                    reason: LoopEnd::Diverged,
                });
                break;
            };
            x = next;
        }
    }
    Ok(run)
}

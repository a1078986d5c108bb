//! A test movement under feedback linearisation (SPEC §2) with the controller fed the joint angle from a pluggable
//! source: the true state (as [`crate::simulate_movement`]) or an estimator reading the sensor signals, its
//! estimates reaching the controller a configurable number of samples late (1 on real hardware).
//!
//! Each 1 ms step k: the sensors sample the true state; the estimator turns the sample into x̂1, which arrives
//! `delay` steps later; [`estimator::JointStatePredictor`] (the code a firmware runs) predicts from the estimates that
//! have arrived the angle and velocity at step k; the controller computes τ_k from them, the motor states
//! (encoders) and the tendons' model at the predicted angle; the plant integrates one Euler step under τ_k with the
//! true dynamics. (The controller is very sensitive to lag: fed a one-step-late angle, or a backward-difference
//! velocity, it loses the movement within half a second; the prediction removes that lag.)
//!
//! A slack tendon (at the state the controller sees), a torque beyond the limit, a refused estimate or a non-finite
//! state ends the run early with the step, time and reason; the samples so far are kept.
//!
//! The sensor signals are causal: angles, velocities and tensions from the state, accelerations, tension rates and
//! their rates as backward differences. (The training recordings' derivatives are central differences, so the two sets that read
//! derivatives, `all` and `all-motor`, see slightly different inputs here.)

use std::fmt;

use estimator::{JointModel, JointObserver, JointStatePredictor, Signal};

use crate::controller::FblController;
use crate::error::SimError;
use crate::integrate::check_finite;
use crate::movement::MovementConfig;
use crate::plant::{Plant, State, Tendons};
use crate::sensors::derived_from;

/// Turns one sample of the twelve sensor signals ([`Signal::ALL`] order) into a joint-angle estimate (rad).
pub trait JointAngleEstimator {
    /// The estimate, or `None` if the estimator refuses the sample (e.g. a non-finite input).
    fn estimate_rad(&mut self, signals: &[f64; 12]) -> Option<f64>;
}

/// Where the controller's joint angle and velocity come from.
pub enum Feedback<'a> {
    /// The true state, as in the paper's test movements.
    TrueState,
    /// An estimator's angles, `delay_samples` late, turned into the angle and velocity at the control step by
    /// `filter`.
    Estimated {
        /// The estimator.
        estimator: &'a mut dyn JointAngleEstimator,
        /// Samples between a measurement and the control step that uses it (1 on real hardware).
        delay_samples: u16,
        /// How the angle and velocity at the control step are made from the estimates that have arrived.
        filter: JointStateFilter,
    },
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
}

impl ClosedLoopConfig {
    /// The whole movement of `movement` with a torque limit of [`DEFAULT_TORQUE_LIMIT_NM`].
    pub fn new(movement: MovementConfig) -> Self {
        ClosedLoopConfig {
            movement,
            seconds: None,
            torque_limit_nm: DEFAULT_TORQUE_LIMIT_NM,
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

/// The twelve sensor signals at a state, in [`Signal::ALL`] order: angles, velocities and tensions from the state,
/// every other signal the backward difference of the one it derives from ([`derived_from`]) over `previous` (the
/// last sample's signals; 0 at the first step).
fn sensor_sample(x: &State, tendons: &Tendons, previous: Option<&[f64; 12]>, dt: f64) -> [f64; 12] {
    let mut s = [0.0; 12];
    for signal in Signal::ALL {
        let i = signal.index();
        s[i] = match signal {
            Signal::Motor1Angle => x[2],
            Signal::Motor1Velocity => x[3],
            Signal::Motor2Angle => x[4],
            Signal::Motor2Velocity => x[5],
            Signal::Tendon1Tension => tendons.tension_n[0],
            Signal::Tendon2Tension => tendons.tension_n[1],
            // Sources come first in `Signal::ALL`, so `s[source]` is already this sample's.
            _ => match (derived_from(signal), previous) {
                (Some(source), Some(p)) => (s[source.index()] - p[source.index()]) / dt,
                _ => 0.0,
            },
        };
    }
    s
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
    let plant = Plant::new(movement.plant)?;
    let controller = FblController::new(plant, movement.gains);
    let dt = movement.plant.dt_s;
    let steps = match config.seconds {
        Some(s) if s.is_finite() && s > 0.0 => reference.samples.min((s / dt).round() as usize + 1),
        Some(s) => {
            return Err(SimError::InvalidParameter {
                name: "seconds",
                value: s,
                reason: "must be positive and finite",
            })
        }
        None => reference.samples,
    };
    let start = reference.at(0);
    let mut x = plant.static_tracking_state(start.angle_rad[0], start.stiffness_nm_per_rad[0])?;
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
    let mut previous: Option<[f64; 12]> = None;
    // The estimates on their way to the controller, oldest first, and the predictor they go into on arrival.
    let mut in_flight: std::collections::VecDeque<f64> = std::collections::VecDeque::new();
    let bad_dt = SimError::InvalidParameter {
        name: "dt_s",
        value: dt,
        reason: "must be positive and finite",
    };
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
    for k in 0..steps {
        let end = |reason| EarlyEnd {
            step: k,
            time_s: k as f64 * dt,
            reason,
        };
        let r = reference.at(k);
        let tendons = plant.tendons(&x);
        let signals = sensor_sample(&x, &tendons, previous.as_ref(), dt);
        previous = Some(signals);
        let mut estimated = f64::NAN;
        let x_fed: State = match &mut feedback {
            Feedback::TrueState => x,
            Feedback::Estimated {
                estimator,
                delay_samples,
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
                [fed_angle, fed_velocity, x[2], x[3], x[4], x[5]]
            }
        };
        let tendons_fed = plant.tendons(&x_fed);
        let u = match controller.torques(&x_fed, &tendons_fed, &r) {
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
            let derivative = plant.derivative_with(&x, &tendons, u);
            let next: State = core::array::from_fn(|i| x[i] + dt * derivative[i]);
            if next.iter().any(|v| !v.is_finite()) {
                run.ended_early = Some(EarlyEnd {
                    step: k + 1,
                    time_s: (k + 1) as f64 * dt,
                    reason: LoopEnd::Diverged,
                });
                break;
            }
            x = next;
        }
    }
    Ok(run)
}

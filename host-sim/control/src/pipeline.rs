//! One control step from the sensor readings and the joint-angle estimate to the motor torques, with the supervisor
//! that puts the robot in its safe state: what the firmware's control task runs, and what the simulator runs to
//! predict it bit for bit.

use estimator::{JointModel, JointObserver, JointStatePredictor};

use crate::cocontraction::{split_tensions, JointTorqueLaw, TendonLoopGains};
use crate::fbl::{FblController, FblGains, TensionReadings, PAPER_FBL_GAINS};
use crate::rates::{RateFilter, TensionRateState};
use crate::{JointState, MotorReadings, PlantConstants, Real, Reference};

/// The controllers, by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum ControllerKind {
    /// The paper's feedback linearisation (SPEC §2) on the load cells with tracking-filtered tension rates, or on
    /// the tension law where the robot has no load cells.
    Fbl,
    /// Computed-torque PD on the joint angle over the co-contraction split and the motors' tension loops.
    Pd,
    /// Sliding mode with a boundary layer over the same split and tension loops.
    SlidingMode,
}

impl ControllerKind {
    /// Every controller.
    pub const ALL: [ControllerKind; 3] = [
        ControllerKind::Fbl,
        ControllerKind::Pd,
        ControllerKind::SlidingMode,
    ];

    /// `fbl`, `pd`, `sliding-mode`.
    pub const fn name(self) -> &'static str {
        match self {
            ControllerKind::Fbl => "fbl",
            ControllerKind::Pd => "pd",
            ControllerKind::SlidingMode => "sliding-mode",
        }
    }

    /// The controller called `name` ([`ControllerKind::name`]).
    pub fn from_name(name: &str) -> Option<ControllerKind> {
        ControllerKind::ALL.into_iter().find(|k| k.name() == name)
    }
}

/// A control law with its gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ControlLaw<F> {
    /// [`FblController`], its tension rates from `rates`.
    Fbl {
        /// k0 … k3, ks0, ks1.
        gains: FblGains<F>,
        /// How the load cells' rates are made.
        rates: RateFilter<F>,
    },
    /// A joint-torque law over [`split_tensions`] and the motors' tension loops.
    CoContraction {
        /// PD or sliding mode.
        law: JointTorqueLaw<F>,
        /// The tension loops.
        tendons: TendonLoopGains<F>,
    },
}

/// When the supervisor puts the robot in its safe state ([`SafeReason`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyLimits<F> {
    /// A motor torque beyond this (N·m) is not commanded.
    pub torque_limit_nm: F,
    /// This many estimates in a row flagged as extrapolating (outside the babbled range) stop tracking.
    pub max_extrapolating_steps: u16,
    /// A tendon reading at or below this (N) counts as slack.
    pub slack_tension_n: F,
    /// This many slack readings in a row of one tendon stop tracking.
    pub max_slack_steps: u16,
    /// The hold tension (N) of the safe state when no step has tracked yet.
    pub default_hold_tension_n: F,
}

/// The supervisor's defaults: 100 N·m (ten times the babbling's largest torque, SPEC §4.2), 20 ms of extrapolating
/// estimates, 5 ms of a tendon at or below 0 N, and 50 N of hold tension.
pub const DEFAULT_SAFETY: SafetyLimits<f64> = SafetyLimits {
    torque_limit_nm: 100.0,
    max_extrapolating_steps: 20,
    slack_tension_n: 0.0,
    max_slack_steps: 5,
    default_hold_tension_n: 50.0,
};

impl SafetyLimits<f64> {
    /// These limits in `F`.
    pub fn to<F: Real>(&self) -> SafetyLimits<F> {
        SafetyLimits {
            torque_limit_nm: F::of(self.torque_limit_nm),
            max_extrapolating_steps: self.max_extrapolating_steps,
            slack_tension_n: F::of(self.slack_tension_n),
            max_slack_steps: self.max_slack_steps,
            default_hold_tension_n: F::of(self.default_hold_tension_n),
        }
    }
}

/// A controller with its gains and supervisor limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlSettings<F> {
    /// The law.
    pub law: ControlLaw<F>,
    /// The supervisor.
    pub safety: SafetyLimits<F>,
}

impl ControlSettings<f64> {
    /// The documented gains of each controller (docs/closed-loop.md, "Controllers for real sensors").
    pub fn recommended(kind: ControllerKind) -> ControlSettings<f64> {
        let tendons = TendonLoopGains {
            tension_gain_nm_per_n: 0.02,
            stretch_damping_nms_per_m: 0.7,
            min_tension_n: 20.0,
        };
        let law = match kind {
            ControllerKind::Fbl => ControlLaw::Fbl {
                gains: PAPER_FBL_GAINS,
                rates: RateFilter::Tracking { bandwidth_hz: 70.0 },
            },
            ControllerKind::Pd => ControlLaw::CoContraction {
                law: JointTorqueLaw::Pd {
                    kp_per_s2: 400.0,
                    kd_per_s: 40.0,
                },
                tendons,
            },
            ControllerKind::SlidingMode => ControlLaw::CoContraction {
                law: JointTorqueLaw::SlidingMode {
                    lambda_per_s: 25.0,
                    gain_rad_per_s2: 150.0,
                    boundary_rad_per_s: 3.0,
                },
                tendons,
            },
        };
        ControlSettings {
            law,
            safety: DEFAULT_SAFETY,
        }
    }

    /// These settings in `F`.
    pub fn to<F: Real>(&self) -> ControlSettings<F> {
        self.convert()
    }
}

impl<F: Real> ControlSettings<F> {
    /// The controller these settings are of.
    pub fn kind(&self) -> ControllerKind {
        match self.law {
            ControlLaw::Fbl { .. } => ControllerKind::Fbl,
            ControlLaw::CoContraction {
                law: JointTorqueLaw::Pd { .. },
                ..
            } => ControllerKind::Pd,
            ControlLaw::CoContraction {
                law: JointTorqueLaw::SlidingMode { .. },
                ..
            } => ControllerKind::SlidingMode,
        }
    }
}

impl ControlSettings<f64> {
    fn convert<F: Real>(&self) -> ControlSettings<F> {
        let law = match self.law {
            ControlLaw::Fbl { gains, rates } => ControlLaw::Fbl {
                gains: gains.to(),
                rates: match rates {
                    RateFilter::Parabola => RateFilter::Parabola,
                    RateFilter::Tracking { bandwidth_hz } => RateFilter::Tracking {
                        bandwidth_hz: F::of(bandwidth_hz),
                    },
                },
            },
            ControlLaw::CoContraction { law, tendons } => ControlLaw::CoContraction {
                law: match law {
                    JointTorqueLaw::Pd { kp_per_s2, kd_per_s } => JointTorqueLaw::Pd {
                        kp_per_s2: F::of(kp_per_s2),
                        kd_per_s: F::of(kd_per_s),
                    },
                    JointTorqueLaw::SlidingMode {
                        lambda_per_s,
                        gain_rad_per_s2,
                        boundary_rad_per_s,
                    } => JointTorqueLaw::SlidingMode {
                        lambda_per_s: F::of(lambda_per_s),
                        gain_rad_per_s2: F::of(gain_rad_per_s2),
                        boundary_rad_per_s: F::of(boundary_rad_per_s),
                    },
                },
                tendons: TendonLoopGains {
                    tension_gain_nm_per_n: F::of(tendons.tension_gain_nm_per_n),
                    stretch_damping_nms_per_m: F::of(tendons.stretch_damping_nms_per_m),
                    min_tension_n: F::of(tendons.min_tension_n),
                },
            },
        };
        ControlSettings {
            law,
            safety: self.safety.to(),
        }
    }
}

/// How the joint angle and velocity at the control step are made from the estimates (always in f32: the
/// estimator's filters).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JointFilter {
    /// [`JointStatePredictor`], carried `ahead_samples` past the newest estimate (the estimate's delay).
    Predictor {
        /// Samples between the sensor sample an estimate is of and the control step that uses it.
        ahead_samples: u16,
    },
    /// [`JointObserver`] on the measured tensions, corrected by the estimates at `bandwidth_hz`.
    Observer {
        /// Correction bandwidth, Hz.
        bandwidth_hz: f32,
        /// As in `Predictor`.
        delay_samples: u16,
    },
}

/// Where this step's joint angle comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JointInput<F> {
    /// The network's estimate that arrives at this step, if one does.
    Estimate(Option<estimator::Estimate>),
    /// The true joint angle and velocity (the baseline of a controller, without the estimator).
    TrueState(JointState<F>),
}

/// One control step's inputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlInput<F> {
    /// The joint angle.
    pub joint: JointInput<F>,
    /// The encoders.
    pub motors: MotorReadings<F>,
    /// The load cells (`None`: a robot without them; the tensions then come from the tension law).
    pub tension_n: Option<[F; 2]>,
    /// The reference.
    pub reference: Reference<F>,
}

/// Why the supervisor stopped tracking. The safe state it then commands until [`ControlLoop::rearm`]: both motors
/// at r_m·fT_hold (fT_hold the mean tendon tension of the last tracking step): zero net joint torque by symmetry,
/// the co-contraction (the joint's stiffness) held, no sensor reading needed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum SafeReason {
    /// A reading, the reference or the estimate was NaN or infinite.
    NonFiniteInput,
    /// The estimate extrapolated for [`SafetyLimits::max_extrapolating_steps`] steps in a row.
    Extrapolating,
    /// A tendon read slack for [`SafetyLimits::max_slack_steps`] steps in a row, or went slack under the
    /// feedback-linearising controller (its decoupling matrix is then singular).
    SlackTendon {
        /// 1 or 2.
        tendon: u8,
    },
    /// A motor torque beyond [`SafetyLimits::torque_limit_nm`], or not finite.
    TorqueLimit {
        /// 1 or 2.
        motor: u8,
    },
    /// The firmware's control frames stopped arriving.
    LinkTimeout,
}

impl core::fmt::Display for SafeReason {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            SafeReason::NonFiniteInput => {
                f.write_str("a reading, the reference or the estimate was not finite")
            }
            SafeReason::Extrapolating => f.write_str("the estimate extrapolated for too long"),
            SafeReason::SlackTendon { tendon } => write!(f, "tendon {tendon} went slack"),
            SafeReason::TorqueLimit { motor } => {
                write!(f, "motor {motor} was asked for a torque beyond the limit")
            }
            SafeReason::LinkTimeout => f.write_str("the control frames stopped arriving"),
        }
    }
}

/// One control step's outputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlOutput<F> {
    /// The motor torques commanded, N·m.
    pub torque_nm: [F; 2],
    /// The joint angle and velocity the controller used.
    pub joint: JointState<F>,
    /// Set once the supervisor has stopped tracking (the torques are then the safe state's).
    pub safe: Option<SafeReason>,
}

/// Invalid [`ControlLoop::new`] settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SettingsError {
    /// A plant constant is not positive and finite.
    Plant,
    /// The joint filter's period, bandwidth or delay ([`JointObserver::new`]).
    JointFilter,
    /// The tension-rate filter's bandwidth (ω·dt must be in (0, 0.5)).
    RateFilter,
}

impl core::fmt::Display for SettingsError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            SettingsError::Plant => "a plant constant is not positive and finite",
            SettingsError::JointFilter => {
                "the joint filter's bandwidth must be positive with 4π·bandwidth·dt < 1 and its delay at most 15 samples"
            }
            SettingsError::RateFilter => "the tension-rate filter's bandwidth must be positive with 2π·bandwidth·dt < 0.5",
        })
    }
}

impl core::error::Error for SettingsError {}

#[derive(Debug, Clone, Copy, PartialEq)]
enum FilterState {
    Predictor(JointStatePredictor, u16),
    Observer(JointObserver),
}

/// The control step with its state: the joint filter, the tension-rate filter, the supervisor's counters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlLoop<F> {
    plant: PlantConstants<F>,
    settings: ControlSettings<F>,
    filter: FilterState,
    rates: TensionRateState<F>,
    fbl: FblController<F>,
    joint: JointState<F>,
    hold_tension_n: F,
    extrapolating_steps: u16,
    slack_steps: [u16; 2],
    safe: Option<SafeReason>,
}

impl<F: Real> ControlLoop<F> {
    /// A loop of `settings` on `plant`, its joint state from `filter`, starting (until the first estimate arrives)
    /// at `initial`.
    pub fn new(
        plant: PlantConstants<F>,
        settings: ControlSettings<F>,
        filter: JointFilter,
        initial: JointState<F>,
    ) -> Result<ControlLoop<F>, SettingsError> {
        if !plant.is_valid() {
            return Err(SettingsError::Plant);
        }
        let dt = plant.dt_s.to_f64() as f32;
        let filter = match filter {
            JointFilter::Predictor { ahead_samples } => FilterState::Predictor(
                JointStatePredictor::new(dt).ok_or(SettingsError::JointFilter)?,
                ahead_samples,
            ),
            JointFilter::Observer {
                bandwidth_hz,
                delay_samples,
            } => {
                let model = JointModel {
                    inertia_kg_m2: plant.joint_inertia_kg_m2.to_f64() as f32,
                    damping_nms_per_rad: plant.joint_damping_nms_per_rad.to_f64() as f32,
                    gravity_torque_nm: plant.gravity_torque_nm.to_f64() as f32,
                    moment_arm_m: plant.joint_moment_arm_m.to_f64() as f32,
                };
                FilterState::Observer(
                    JointObserver::new(model, dt, bandwidth_hz, delay_samples)
                        .ok_or(SettingsError::JointFilter)?,
                )
            }
        };
        let (gains, rate_filter) = match settings.law {
            ControlLaw::Fbl { gains, rates } => {
                if let RateFilter::Tracking { bandwidth_hz } = rates {
                    let omega_dt = bandwidth_hz.to_f64() * 2.0 * core::f64::consts::PI * plant.dt_s.to_f64();
                    if !(omega_dt > 0.0 && omega_dt < 0.5) {
                        return Err(SettingsError::RateFilter);
                    }
                }
                (gains, rates)
            }
            ControlLaw::CoContraction { .. } => (PAPER_FBL_GAINS.to(), RateFilter::Parabola),
        };
        Ok(ControlLoop {
            plant,
            settings,
            filter,
            rates: TensionRateState::new(rate_filter, plant.dt_s),
            fbl: FblController::new(plant, gains),
            joint: initial,
            hold_tension_n: settings.safety.default_hold_tension_n,
            extrapolating_steps: 0,
            slack_steps: [0; 2],
            safe: None,
        })
    }

    /// The settings.
    pub fn settings(&self) -> &ControlSettings<F> {
        &self.settings
    }

    /// Why the loop is in its safe state, if it is.
    pub fn safe_reason(&self) -> Option<SafeReason> {
        self.safe
    }

    /// Stops tracking for `reason` (the firmware's link watchdog); a loop already safe keeps its first reason.
    pub fn enter_safe_state(&mut self, reason: SafeReason) {
        self.safe.get_or_insert(reason);
    }

    /// The safe state's motor torques: both motors at r_m·fT_hold.
    pub fn safe_torques_nm(&self) -> [F; 2] {
        let torque = self.plant.motor_moment_arm_m * self.hold_tension_n;
        [torque, torque]
    }

    /// Forgets every filter and leaves the safe state, starting again at `initial`.
    pub fn rearm(&mut self, initial: JointState<F>) {
        match &mut self.filter {
            FilterState::Predictor(p, _) => p.reset(),
            FilterState::Observer(o) => o.reset(),
        }
        self.rates.reset();
        self.joint = initial;
        self.hold_tension_n = self.settings.safety.default_hold_tension_n;
        self.extrapolating_steps = 0;
        self.slack_steps = [0; 2];
        self.safe = None;
    }

    /// One control step.
    pub fn step(&mut self, input: &ControlInput<F>) -> ControlOutput<F> {
        if self.safe.is_none() {
            match self.track(input) {
                Ok(torque_nm) => {
                    return ControlOutput {
                        torque_nm,
                        joint: self.joint,
                        safe: None,
                    }
                }
                Err(reason) => self.safe = Some(reason),
            }
        }
        ControlOutput {
            torque_nm: self.safe_torques_nm(),
            joint: self.joint,
            safe: self.safe,
        }
    }

    fn track(&mut self, input: &ControlInput<F>) -> Result<[F; 2], SafeReason> {
        let finite = |values: &[F]| values.iter().all(|v| v.is_finite());
        let r = &input.reference;
        let inputs_finite = finite(&input.motors.angle_rad)
            && finite(&input.motors.velocity_rad_per_s)
            && input.tension_n.is_none_or(|t| finite(&t))
            && finite(&r.angle_rad)
            && finite(&r.stiffness_nm_per_rad)
            && match input.joint {
                JointInput::Estimate(Some(e)) => e.joint_angle_rad.is_finite(),
                JointInput::Estimate(None) => true,
                JointInput::TrueState(j) => j.angle_rad.is_finite() && j.velocity_rad_per_s.is_finite(),
            };
        if !inputs_finite {
            return Err(SafeReason::NonFiniteInput);
        }

        // The joint state at this step.
        match input.joint {
            JointInput::TrueState(joint) => self.joint = joint,
            JointInput::Estimate(None) => {}
            JointInput::Estimate(Some(estimate)) => {
                self.extrapolating_steps = if estimate.extrapolating {
                    self.extrapolating_steps.saturating_add(1)
                } else {
                    0
                };
                if self.extrapolating_steps >= self.settings.safety.max_extrapolating_steps.max(1) {
                    return Err(SafeReason::Extrapolating);
                }
                let (angle, velocity) = match &mut self.filter {
                    FilterState::Predictor(predictor, ahead) => {
                        predictor.update(estimate.joint_angle_rad, *ahead)
                    }
                    FilterState::Observer(observer) => {
                        if observer.started() {
                            observer.correct(estimate.joint_angle_rad);
                        } else {
                            // The movement starts at rest: the observer starts at the first estimate.
                            observer.start(estimate.joint_angle_rad, 0.0);
                        }
                        observer.state()
                    }
                };
                self.joint = JointState {
                    angle_rad: F::of(f64::from(angle)),
                    velocity_rad_per_s: F::of(f64::from(velocity)),
                };
            }
        }
        let joint = self.joint;

        // The tensions: the load cells, or the tension law at the fed-back angle.
        let tension_n = input.tension_n.unwrap_or_else(|| {
            self.plant
                .model_tensions_n(joint.angle_rad, input.motors.angle_rad)
        });
        for (i, steps) in self.slack_steps.iter_mut().enumerate() {
            *steps = if tension_n[i] <= self.settings.safety.slack_tension_n {
                steps.saturating_add(1)
            } else {
                0
            };
            if *steps >= self.settings.safety.max_slack_steps.max(1) {
                return Err(SafeReason::SlackTendon { tendon: i as u8 + 1 });
            }
        }

        let torque_nm = match self.settings.law {
            ControlLaw::Fbl { .. } => {
                let readings = input.tension_n.map(|read| {
                    let (tension_n, rate_n_per_s) = self.rates.update(read);
                    TensionReadings {
                        tension_n,
                        rate_n_per_s,
                    }
                });
                self.fbl
                    .torques(joint, &input.motors, readings.as_ref(), r)
                    .map_err(
                        |crate::ControlFault::SlackTendon { tendon }| SafeReason::SlackTendon { tendon },
                    )?
            }
            ControlLaw::CoContraction { law, tendons } => {
                let joint_torque_nm = law.joint_torque_nm(&self.plant, joint, r);
                let desired_n = split_tensions(
                    &self.plant,
                    joint_torque_nm,
                    r.stiffness_nm_per_rad[0],
                    tendons.min_tension_n,
                );
                tendons.motor_torques_nm(
                    &self.plant,
                    desired_n,
                    tension_n,
                    &input.motors,
                    joint.velocity_rad_per_s,
                )
            }
        };
        for (m, torque) in torque_nm.iter().enumerate() {
            let within = torque.abs() <= self.settings.safety.torque_limit_nm;
            if !within {
                return Err(SafeReason::TorqueLimit { motor: m as u8 + 1 });
            }
        }
        if let FilterState::Observer(observer) = &mut self.filter {
            if observer.started() {
                observer.advance(tension_n.map(|t| t.to_f64() as f32));
            }
        }
        self.hold_tension_n = F::of(0.5) * (tension_n[0] + tension_n[1]);
        Ok(torque_nm)
    }
}

//! A test movement under one of the portable controllers of `insideout-control` (the code the firmware's control
//! task runs), in f32 as on the MCU or in f64 as its reference: [`simulate_with_controller`].
//!
//! Each 1 ms step k: the sensors sample the true state; the controller's joint input is the true state, the true
//! joint angle and velocity, or the estimate arriving at k (made from the sample `delay` steps earlier); the
//! [`ControlLoop`] turns it, the encoders, the load cells (where the set has them) and the reference into τ_k; the
//! plant integrates one Euler step. The supervisor's safe state ends the run early ([`LoopEnd::SafeState`]).

use std::collections::VecDeque;

use estimator::Signal;
use insideout_control::{
    ControlInput, ControlLoop, ControlOutput, ControlSettings, JointFilter, JointInput, JointState,
    MotorReadings, PlantConstants, Real, Reference,
};

use super::{
    ClosedLoopConfig, ClosedLoopRun, ControllerTensions, EarlyEnd, Feedback, JointStateFilter, LoopEnd,
};
use crate::controller::ReferenceSample;
use crate::error::SimError;
use crate::integrate::check_finite;
use crate::plant::{Plant, PlantParams, State};
use crate::sensors::SensorStream;

/// The float type a portable controller runs in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Precision {
    /// f32, as on the MCU (the default).
    #[default]
    F32,
    /// f64, the same code's reference run.
    F64,
}

impl Precision {
    /// `f32` or `f64`.
    pub const fn name(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::F64 => "f64",
        }
    }
}

/// A portable controller: its settings (in f64; rounded once to f32 for an f32 run) and its float type.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PortableController {
    /// The law, its gains and the supervisor's limits.
    pub settings: ControlSettings<f64>,
    /// The float type.
    pub precision: Precision,
}

/// The controller's view of `plant`.
pub fn plant_constants(plant: &PlantParams) -> PlantConstants<f64> {
    PlantConstants {
        joint_inertia_kg_m2: plant.joint_inertia_kg_m2,
        joint_damping_nms_per_rad: plant.joint_damping_nms_per_rad,
        gravity_torque_nm: plant.joint_mass_kg * plant.gravity_m_per_s2 * plant.link_center_of_mass_m,
        joint_moment_arm_m: plant.joint_moment_arm_m,
        motor_inertia_kg_m2: plant.motor_inertia_kg_m2,
        motor_damping_nms_per_rad: plant.motor_damping_nms_per_rad,
        motor_moment_arm_m: plant.motor_moment_arm_m,
        tendon_stiffness_coeff_n: plant.tendon_stiffness_coeff_n,
        tendon_shape_coeff_per_m: plant.tendon_shape_coeff_per_m,
        dt_s: plant.dt_s,
    }
}

/// The reference sample in the controller's float type.
pub fn reference_in<F: Real>(r: &ReferenceSample) -> Reference<F> {
    Reference {
        angle_rad: r.angle_rad.map(F::of),
        stiffness_nm_per_rad: r.stiffness_nm_per_rad.map(F::of),
    }
}

/// The joint filter of `filter` for estimates `delay_samples` late.
pub fn joint_filter(filter: JointStateFilter, delay_samples: u16) -> JointFilter {
    match filter {
        JointStateFilter::Predictor => JointFilter::Predictor {
            ahead_samples: delay_samples,
        },
        JointStateFilter::Observer { bandwidth_hz } => JointFilter::Observer {
            bandwidth_hz: bandwidth_hz as f32,
            delay_samples,
        },
    }
}

/// Runs `config`'s movement in closed loop under `controller` fed by `feedback`.
///
/// Under [`Feedback::TrueState`] the controller reads the true state and tensions (ideal sensors whatever the
/// config's); under the other two it reads the config's sensors, and the load cells unless `tensions` is
/// [`ControllerTensions::Model`] (then the tension law at the fed-back angle). Errors are for settings that cannot
/// run; everything that goes wrong during the run is an [`EarlyEnd`].
pub fn simulate_with_controller(
    config: &ClosedLoopConfig,
    controller: &PortableController,
    feedback: Feedback<'_>,
) -> Result<ClosedLoopRun, SimError> {
    match controller.precision {
        Precision::F32 => run::<f32>(config, &controller.settings, feedback),
        Precision::F64 => run::<f64>(config, &controller.settings, feedback),
    }
}

/// One step's outcome for the plant loop: the controller's output and the estimate made at the step (NaN if none).
struct Stepped<F> {
    output: ControlOutput<F>,
    estimated_rad: f64,
}

/// The plant side of a closed-loop run: each step the sensors' sample goes to `step`, whose torques drive one Euler
/// step of the plant; a safe state, a failed step or a non-finite state ends the run early.
fn plant_loop<F: Real>(
    config: &ClosedLoopConfig,
    mut step: impl FnMut(
        &[f64; 12],
        &State,
        &crate::plant::Tendons,
        &ReferenceSample,
    ) -> Result<Stepped<F>, LoopEnd>,
) -> Result<ClosedLoopRun, SimError> {
    let movement = &config.movement;
    let reference = movement.reference()?;
    let mut plant = Plant::new(movement.plant)?;
    let dt = movement.plant.dt_s;
    let steps = super::step_count(config, reference.samples, dt)?;
    let start = reference.at(0);
    let mut x = Plant::new(movement.plant.nominal())?
        .static_tracking_state(start.angle_rad[0], start.stiffness_nm_per_rad[0])?;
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
    let mut sensors =
        SensorStream::new(config.sensors, config.sensor_seed, dt).ok_or(SimError::InvalidParameter {
            name: "dt_s",
            value: dt,
            reason: "must be positive and finite",
        })?;
    for k in 0..steps {
        let end = |reason| EarlyEnd {
            step: k,
            time_s: k as f64 * dt,
            reason,
        };
        let r = reference.at(k);
        let tendons = plant.tendons(&x);
        let signals = sensors.measure(&x, &tendons);
        let stepped = match step(&signals, &x, &tendons, &r) {
            Ok(stepped) => stepped,
            Err(reason) => {
                run.ended_early = Some(end(reason));
                break;
            }
        };
        if let Some(reason) = stepped.output.safe {
            run.ended_early = Some(end(LoopEnd::SafeState(reason)));
            break;
        }
        let u = stepped.output.torque_nm.map(|t| t.to_f64());
        run.time_s.push(k as f64 * dt);
        run.reference_rad.push(r.angle_rad[0]);
        run.joint_angle_rad.push(x[0]);
        run.fed_back_angle_rad
            .push(stepped.output.joint.angle_rad.to_f64());
        run.estimated_angle_rad.push(stepped.estimated_rad);
        for (m, &torque) in u.iter().enumerate() {
            run.torque_nm[m].push(torque);
            run.tension_n[m].push(tendons.tension_n[m]);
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

fn run<F: Real>(
    config: &ClosedLoopConfig,
    settings: &ControlSettings<f64>,
    mut feedback: Feedback<'_>,
) -> Result<ClosedLoopRun, SimError> {
    let movement = &config.movement;
    let (filter, delay, tensions) = match &feedback {
        Feedback::Estimated {
            filter,
            delay_samples,
            tensions,
            ..
        } => (joint_filter(*filter, *delay_samples), *delay_samples, *tensions),
        Feedback::TrueJointState { tensions } => (joint_filter(JointStateFilter::Predictor, 0), 0, *tensions),
        Feedback::TrueState => (
            joint_filter(JointStateFilter::Predictor, 0),
            0,
            ControllerTensions::MeasuredWithRates,
        ),
    };
    let plant = Plant::new(movement.plant.nominal())?;
    let start = movement.reference()?.at(0);
    let x0 = plant.static_tracking_state(start.angle_rad[0], start.stiffness_nm_per_rad[0])?;
    let initial = JointState {
        angle_rad: F::of(x0[0]),
        velocity_rad_per_s: F::of(x0[1]),
    };
    let mut control = ControlLoop::new(
        plant_constants(&movement.plant).to::<F>(),
        settings.to::<F>(),
        filter,
        initial,
    )
    .map_err(settings_error)?;
    let mut in_flight: VecDeque<(f64, bool)> = VecDeque::new();
    plant_loop::<F>(config, |signals, x, tendons, r| {
        let at = |signal: Signal| F::of(signals[signal.index()]);
        let mut estimated_rad = f64::NAN;
        let (joint, motors, read) = match &mut feedback {
            Feedback::TrueState => (
                JointInput::TrueState(JointState {
                    angle_rad: F::of(x[0]),
                    velocity_rad_per_s: F::of(x[1]),
                }),
                MotorReadings {
                    angle_rad: [F::of(x[2]), F::of(x[4])],
                    velocity_rad_per_s: [F::of(x[3]), F::of(x[5])],
                },
                Some(tendons.tension_n.map(F::of)),
            ),
            feedback => {
                let joint = match feedback {
                    Feedback::Estimated { estimator, .. } => {
                        let estimate = estimator.estimate(signals).ok_or(LoopEnd::EstimatorRefused)?;
                        estimated_rad = estimate.0;
                        in_flight.push_back(estimate);
                        let arrived = if in_flight.len() > usize::from(delay) {
                            in_flight.pop_front()
                        } else {
                            None
                        };
                        JointInput::Estimate(arrived.map(|(angle, extrapolating)| estimator::Estimate {
                            joint_angle_rad: angle as f32,
                            extrapolating,
                        }))
                    }
                    _ => JointInput::TrueState(JointState {
                        angle_rad: F::of(x[0]),
                        velocity_rad_per_s: F::of(x[1]),
                    }),
                };
                let read = (tensions != ControllerTensions::Model)
                    .then(|| [at(Signal::Tendon1Tension), at(Signal::Tendon2Tension)]);
                (
                    joint,
                    MotorReadings {
                        angle_rad: [at(Signal::Motor1Angle), at(Signal::Motor2Angle)],
                        velocity_rad_per_s: [at(Signal::Motor1Velocity), at(Signal::Motor2Velocity)],
                    },
                    read,
                )
            }
        };
        let output = control.step(&ControlInput {
            joint,
            motors,
            tension_n: read,
            reference: reference_in(r),
        });
        Ok(Stepped {
            output,
            estimated_rad,
        })
    })
}

fn settings_error(e: insideout_control::SettingsError) -> SimError {
    SimError::InvalidParameter {
        name: "controller settings",
        value: f64::NAN,
        reason: match e {
            insideout_control::SettingsError::Plant => "a plant constant is not positive and finite",
            insideout_control::SettingsError::JointFilter => {
                "the observer's bandwidth must be positive, below 1/(4π·dt), with a delay of at most 15 samples"
            }
            insideout_control::SettingsError::RateFilter => {
                "the tension-rate filter's bandwidth must be positive, below 1/(4π·dt)"
            }
        },
    }
}

/// A controller outside the simulator, e.g. a firmware over its serial link, stepped once a control step with the
/// sensors' sample and the reference (its estimate made from that very sample: no delay).
pub trait RemoteController {
    /// The step's output and the estimate it was made on (rad; NaN if none), or why there is none (the run ends).
    fn step(
        &mut self,
        signals: &[f64; 12],
        reference: &Reference<f32>,
    ) -> Result<(ControlOutput<f32>, f64), String>;

    /// The estimates flagged as extrapolating so far, of all made (both 0 for a controller that does not say).
    fn extrapolation_counts(&self) -> (usize, usize) {
        (0, 0)
    }
}

/// Runs `config`'s movement under `remote`, the plant and the sensors simulated here: hardware in the loop with
/// the controller in the firmware. A step `remote` cannot make ends the run ([`LoopEnd::RemoteFailed`]).
pub fn simulate_with_remote_controller(
    config: &ClosedLoopConfig,
    remote: &mut dyn RemoteController,
) -> Result<ClosedLoopRun, SimError> {
    let mut failure = None;
    let mut run = plant_loop::<f32>(config, |signals, _, _, r| {
        match remote.step(signals, &reference_in(r)) {
            Ok((output, estimated_rad)) => Ok(Stepped {
                output,
                estimated_rad,
            }),
            Err(why) => {
                failure = Some(why);
                Err(LoopEnd::RemoteFailed)
            }
        }
    })?;
    run.remote_failure = failure;
    Ok(run)
}

//! The host's half of a closed loop with the controller in the firmware ([`run_in_firmware`]): the host simulates
//! the plant and its sensors step by step, as `host_sim::simulate_with_controller` does, sends one
//! `Request::Control` a 1 ms step, and applies the torques the firmware answers; beside it the host runs its own
//! `ControlLoop<f32>` of the same settings on the same f32 inputs, with its f32 estimator through the blob's input
//! low-pass ([`HostEstimator`]), and notes every step where the two differ in a bit.

use estimator::{InputFilterState, Signal};
use firmware_example::protocol::{ControlFilter, REFERENCE_LEN};
use firmware_example::{ControllerKind, Reply, Request, SafeReason};
use host_sim::closed_loop::{joint_filter, plant_constants, reference_in};
use host_sim::control::{ControlInput, ControlLoop, ControlSettings, JointInput, JointState, MotorReadings};
use host_sim::{
    ClosedLoopConfig, ClosedLoopRun, EarlyEnd, JointAngleEstimator, JointStateFilter, LoopEnd, Plant,
    SensorStream, State,
};

use crate::fixtures::HostModel;
use crate::{HarnessError, QemuSession};

/// The f32 estimator of a blob on a sample of the twelve signals, through the blob's input low-pass (one stream
/// from its first sample): what the firmware computes for the same `Control` frames, flag included.
pub struct HostEstimator<'a> {
    model: &'a HostModel,
    filter: InputFilterState,
    /// Estimates made, and those flagged extrapolating.
    pub counts: (usize, usize),
}

impl<'a> HostEstimator<'a> {
    /// The estimator of `model`, its filter at the start of a stream.
    pub fn new(model: &'a HostModel) -> Self {
        HostEstimator {
            model,
            filter: model.input_filter_state(),
            counts: (0, 0),
        }
    }

    /// The estimate of one sample (`None` if the estimator refuses it).
    pub fn estimate_f32(&mut self, signals: &[f64; 12]) -> Option<estimator::Estimate> {
        let mut inputs = sensor_values(self.model.sensory_set, signals);
        self.filter.apply(&mut inputs);
        let estimate = self.model.estimate(&inputs).ok()?;
        self.counts.0 += 1;
        self.counts.1 += usize::from(estimate.extrapolating);
        Some(estimate)
    }
}

impl JointAngleEstimator for HostEstimator<'_> {
    fn estimate_rad(&mut self, signals: &[f64; 12]) -> Option<f64> {
        self.estimate(signals).map(|(angle, _)| angle)
    }

    fn estimate(&mut self, signals: &[f64; 12]) -> Option<(f64, bool)> {
        self.estimate_f32(signals)
            .map(|e| (f64::from(e.joint_angle_rad), e.extrapolating))
    }

    fn extrapolation_counts(&self) -> (usize, usize) {
        (self.counts.1, self.counts.0)
    }
}

/// The set's signals of a sample, as f32 (what a frame carries).
pub fn sensor_values(set: estimator::SensorySet, signals: &[f64; 12]) -> Vec<f32> {
    set.signals().iter().map(|s| signals[s.index()] as f32).collect()
}

/// A reference sample as a `Control` frame carries it.
pub fn reference_values(r: &host_sim::controller::ReferenceSample) -> [f32; REFERENCE_LEN] {
    let [a0, a1, a2, a3, a4] = r.angle_rad.map(|v| v as f32);
    let [s0, s1, s2] = r.stiffness_nm_per_rad.map(|v| v as f32);
    [a0, a1, a2, a3, a4, s0, s1, s2]
}

/// The host's filter of a firmware filter choice.
pub fn host_filter(filter: ControlFilter) -> JointStateFilter {
    match filter {
        ControlFilter::Predictor => JointStateFilter::Predictor,
        ControlFilter::Observer { bandwidth_hz } => JointStateFilter::Observer {
            bandwidth_hz: f64::from(bandwidth_hz),
        },
    }
}

/// One movement run with the controller in the firmware.
#[derive(Debug, Clone)]
pub struct FirmwareRun {
    /// The trajectory, as `host_sim::simulate_with_controller` records it (time, reference, true angle, the
    /// estimate, the torques and tensions; the fed-back angle is the host loop's, which the firmware does not
    /// report).
    pub run: ClosedLoopRun,
    /// Steps where the firmware's reply differed from the host's own loop in a bit (torque, estimate, flag or safe
    /// state), or was no control reply at all.
    pub mismatches: Vec<String>,
    /// Control frames answered.
    pub frames: usize,
}

/// Runs `config`'s movement with `kind` in the firmware behind `qemu` (armed with `filter` and a link watchdog of
/// `link_timeout_ms`), estimating with `model`, which the firmware must hold. The run ends where
/// `simulate_with_controller` would end it: at the first step the firmware reports its safe state, or when the
/// plant diverges.
pub fn run_in_firmware(
    qemu: &mut QemuSession,
    model: &HostModel,
    config: &ClosedLoopConfig,
    kind: ControllerKind,
    filter: ControlFilter,
    link_timeout_ms: u16,
) -> Result<FirmwareRun, HarnessError> {
    let unexpected = |expected, got: Reply| HarnessError::Unexpected {
        expected,
        got: Box::new(got),
    };
    let movement = &config.movement;
    let reference = movement.reference().map_err(sim_error)?;
    let mut plant = Plant::new(movement.plant).map_err(sim_error)?;
    let dt = movement.plant.dt_s;
    let steps = match config.seconds {
        Some(s) => reference.samples.min((s / dt).round() as usize + 1),
        None => reference.samples,
    };
    let start = reference.at(0);
    let mut x: State = Plant::new(movement.plant.nominal())
        .and_then(|nominal| nominal.static_tracking_state(start.angle_rad[0], start.stiffness_nm_per_rad[0]))
        .map_err(sim_error)?;
    plant.start_effects(&x, plant.test_clock_s());
    let mut sensors = SensorStream::new(config.sensors, config.sensor_seed, dt).ok_or_else(|| {
        sim_error(host_sim::SimError::InvalidParameter {
            name: "dt_s",
            value: dt,
            reason: "must be positive and finite",
        })
    })?;
    let set = model.sensory_set;
    let reads_tensions = host_sim::reads_tensions(set);
    let mut host_estimator = HostEstimator::new(model);
    let mut host_loop = ControlLoop::new(
        plant_constants(&movement.plant).to::<f32>(),
        ControlSettings::recommended(kind).to::<f32>(),
        joint_filter(host_filter(filter), 0),
        JointState {
            angle_rad: x[0] as f32,
            velocity_rad_per_s: x[1] as f32,
        },
    )
    .map_err(|e| HarnessError::Simulator(format!("the host's control loop refuses the settings: {e}")))?;
    let start_request = Request::ControlStart {
        seq: 0,
        controller: kind,
        filter,
        link_timeout_ms,
    };
    match qemu.request(&start_request)? {
        Reply::ControlStarted { seq: 0, .. } => {}
        other => return Err(unexpected("the ControlStart's confirmation", other)),
    }
    let mut run = ClosedLoopRun {
        trimmed_samples: if reference.trim < steps {
            reference.trim
        } else {
            steps / 2
        },
        ..ClosedLoopRun::default()
    };
    let mut mismatches = Vec::new();
    let mut frames = 0;
    for k in 0..steps {
        let r = reference.at(k);
        let tendons = plant.tendons(&x);
        let signals = sensors.measure(&x, &tendons);
        let seq = k as u32 + 1;
        let request = Request::Control {
            seq,
            sensors: heapless::Vec::from_slice(&sensor_values(set, &signals))
                .map_err(|_| HarnessError::Encode(firmware_example::protocol::EncodeError::TooLong))?,
            reference: reference_values(&r),
        };
        let (torque_nm, joint_angle_rad, extrapolating, safe) = match qemu.request(&request)? {
            Reply::Control {
                seq: s,
                torque_nm,
                joint_angle_rad,
                extrapolating,
                safe,
            } if s == seq => (torque_nm, joint_angle_rad, extrapolating, safe),
            other => {
                mismatches.push(format!("step {k}: {other:?}"));
                break;
            }
        };
        frames += 1;
        // The host's own loop on the same f32 inputs.
        let at = |signal: Signal| signals[signal.index()] as f32;
        let estimate = host_estimator.estimate_f32(&signals);
        let host = host_loop.step(&ControlInput {
            joint: JointInput::Estimate(estimate),
            motors: MotorReadings {
                angle_rad: [at(Signal::Motor1Angle), at(Signal::Motor2Angle)],
                velocity_rad_per_s: [at(Signal::Motor1Velocity), at(Signal::Motor2Velocity)],
            },
            tension_n: reads_tensions.then(|| [at(Signal::Tendon1Tension), at(Signal::Tendon2Tension)]),
            reference: reference_in(&r),
        });
        let bits = |t: [f32; 2]| t.map(f32::to_bits);
        let host_angle = estimate.map_or(f32::NAN, |e| e.joint_angle_rad);
        if bits(torque_nm) != bits(host.torque_nm)
            || joint_angle_rad.to_bits() != host_angle.to_bits()
            || extrapolating != estimate.is_some_and(|e| e.extrapolating)
            || safe != host.safe
        {
            mismatches.push(format!(
                "step {k}: firmware τ {torque_nm:?}, x̂1 {joint_angle_rad}, extrapolating {extrapolating}, safe \
                 {safe:?}; host τ {:?}, x̂1 {host_angle}, safe {:?}",
                host.torque_nm, host.safe
            ));
        }
        if let Some(reason) = safe {
            run.ended_early = Some(EarlyEnd {
                step: k,
                time_s: k as f64 * dt,
                reason: LoopEnd::SafeState(reason),
            });
            break;
        }
        let u = torque_nm.map(f64::from);
        run.time_s.push(k as f64 * dt);
        run.reference_rad.push(r.angle_rad[0]);
        run.joint_angle_rad.push(x[0]);
        run.fed_back_angle_rad.push(f64::from(host.joint.angle_rad));
        run.estimated_angle_rad.push(f64::from(joint_angle_rad));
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
    Ok(FirmwareRun {
        run,
        mismatches,
        frames,
    })
}

/// The reason a reply gives for the safe state, if it is a control reply.
pub fn safe_reason(reply: &Reply) -> Option<SafeReason> {
    match reply {
        Reply::Control { safe, .. } => *safe,
        _ => None,
    }
}

fn sim_error(e: host_sim::SimError) -> HarnessError {
    HarnessError::Simulator(format!("the simulator refused the movement: {e}"))
}

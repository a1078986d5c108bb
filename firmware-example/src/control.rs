//! The firmware's controller ([`Controller`]): `insideout_control::ControlLoop<f32>` on the paper's plant, armed by
//! [`Request::ControlStart`](crate::Request::ControlStart), stepped by each [`Request::Control`](crate::Request::Control)
//! on the frame's estimate and its raw (unfiltered) readings, and the link watchdog a control task runs between
//! frames ([`Controller::idle`]). The host's simulator runs the same loop on the same f32 inputs
//! (`host_sim::simulate_with_controller`), so the firmware's torques are the host's, bit for bit.
//!
//! The readings come from the sensory set the firmware is built for ([`SENSORY_SET`]): every set has the motor
//! angles and velocities, and a set with both tendon tensions (bio-inspired, all available) gives the controller
//! its load cells; without them the controller takes the tension law at the fed-back angle.

use estimator::{Estimate, Signal};
use insideout_control::{
    ControlInput, ControlLoop, ControlOutput, ControlSettings, JointFilter, JointInput, JointState,
    MotorReadings, Reference, SafeReason, PAPER_PLANT,
};

use crate::identity::SENSORY_SET;
use crate::protocol::{ControlFilter, ControllerKind, FrameError, REFERENCE_LEN};

/// The documented link watchdog timeout (ms) to send in `ControlStart`: 20 periods of a 1 kHz control task
/// without a control frame put the loop in its safe state. In 20 ms gravity alone turns the joint by at most
/// G·t²/(2·I_j) ≈ 0.45° (at x1 = π/2, where its torque is largest; SPEC §1.1), and the safe state holds the
/// co-contraction.
pub const LINK_TIMEOUT_MS: u16 = 20;

/// Where `signal` sits in the firmware's sensory set, if it reads it.
const fn position(signal: Signal) -> Option<usize> {
    let signals = SENSORY_SET.signals();
    let mut i = 0;
    while i < signals.len() {
        if signals[i].index() == signal.index() {
            return Some(i);
        }
        i += 1;
    }
    None
}

/// Positions of x3, x5 (the motor angles) and x4, x6 (their velocities) in a frame's sensors.
const MOTORS: [usize; 4] = match (
    position(Signal::Motor1Angle),
    position(Signal::Motor2Angle),
    position(Signal::Motor1Velocity),
    position(Signal::Motor2Velocity),
) {
    (Some(a1), Some(a2), Some(v1), Some(v2)) => [a1, a2, v1, v2],
    _ => panic!("every sensory set reads both motors' angles and velocities"),
};

/// Positions of fT1, fT2 in a frame's sensors, where the set reads both.
const TENSIONS: Option<[usize; 2]> =
    match (position(Signal::Tendon1Tension), position(Signal::Tendon2Tension)) {
        (Some(t1), Some(t2)) => Some([t1, t2]),
        _ => None,
    };

/// The readings a control step takes from a frame's raw sensors: the encoders and, where the set reads both, the
/// load cells. `None` if `raw` is shorter than the set (a frame refused before it gets here).
pub fn readings(raw: &[f32]) -> Option<(MotorReadings<f32>, Option<[f32; 2]>)> {
    let at = |i: usize| raw.get(i).copied();
    let [a1, a2, v1, v2] = MOTORS;
    let motors = MotorReadings {
        angle_rad: [at(a1)?, at(a2)?],
        velocity_rad_per_s: [at(v1)?, at(v2)?],
    };
    let tension_n = match TENSIONS {
        Some([t1, t2]) => Some([at(t1)?, at(t2)?]),
        None => None,
    };
    Some((motors, tension_n))
}

/// A frame's reference as the controller reads it.
pub fn reference(values: &[f32; REFERENCE_LEN]) -> Reference<f32> {
    let [a0, a1, a2, a3, a4, s0, s1, s2] = *values;
    Reference {
        angle_rad: [a0, a1, a2, a3, a4],
        stiffness_nm_per_rad: [s0, s1, s2],
    }
}

/// The armed controller: its loop, what `ControlStart` asked for, and the link watchdog's count.
#[derive(Debug, Clone, PartialEq)]
pub struct Controller {
    control: ControlLoop<f32>,
    kind: ControllerKind,
    filter: ControlFilter,
    link_timeout_us: u32,
    /// µs of control periods since the last step; `None` until the first step (the watchdog is armed by it).
    since_step_us: Option<u32>,
}

impl Controller {
    /// Builds in `slot` the controller of `kind`'s recommended settings on the paper's plant, in f32, the joint
    /// state from `filter` (at the estimate's own sample), starting at rest at x1 = 0 until the first estimate
    /// replaces it; the watchdog of a control task at `link_timeout_ms`. [`FrameError::BadControlSettings`] for an
    /// observer bandwidth the observer refuses or a 0 ms timeout, `slot` left as it was. (Into a slot, not by
    /// value, so that no caller holds a second copy of the loop on its stack.)
    #[inline(never)]
    pub fn build_into(
        slot: &mut Option<Controller>,
        kind: ControllerKind,
        filter: ControlFilter,
        link_timeout_ms: u16,
    ) -> Result<&Controller, FrameError> {
        if link_timeout_ms == 0 {
            return Err(FrameError::BadControlSettings);
        }
        let joint_filter = match filter {
            ControlFilter::Predictor => JointFilter::Predictor { ahead_samples: 0 },
            ControlFilter::Observer { bandwidth_hz } => JointFilter::Observer {
                bandwidth_hz,
                delay_samples: 0,
            },
        };
        let control = ControlLoop::new(
            PAPER_PLANT.to::<f32>(),
            ControlSettings::recommended(kind).to::<f32>(),
            joint_filter,
            JointState::default(),
        )
        .map_err(|_| FrameError::BadControlSettings)?;
        Ok(slot.insert(Controller {
            control,
            kind,
            filter,
            link_timeout_us: u32::from(link_timeout_ms) * 1000,
            since_step_us: None,
        }))
    }

    /// The control law.
    pub fn kind(&self) -> ControllerKind {
        self.kind
    }

    /// The joint filter.
    pub fn filter(&self) -> ControlFilter {
        self.filter
    }

    /// The link watchdog's timeout, ms.
    pub fn link_timeout_ms(&self) -> u16 {
        (self.link_timeout_us / 1000) as u16
    }

    /// One step on this frame's `estimate` (`None` when its inputs gave none: the loop then finds the input not
    /// finite and enters its safe state), its raw readings and `reference`. Restarts the watchdog.
    pub fn step(
        &mut self,
        estimate: Option<Estimate>,
        motors: MotorReadings<f32>,
        tension_n: Option<[f32; 2]>,
        reference: Reference<f32>,
    ) -> ControlOutput<f32> {
        self.since_step_us = Some(0);
        let estimate = estimate.unwrap_or(Estimate {
            joint_angle_rad: f32::NAN,
            extrapolating: false,
        });
        self.control.step(&ControlInput {
            joint: JointInput::Estimate(Some(estimate)),
            motors,
            tension_n,
            reference,
        })
    }

    /// A control task's period of `period_us` passed without a step: once the watchdog is armed (by the first
    /// step) and the time since the last step reaches the timeout, the loop enters its safe state
    /// ([`SafeReason::LinkTimeout`]).
    pub fn idle(&mut self, period_us: u32) {
        if let Some(since) = &mut self.since_step_us {
            *since = since.saturating_add(period_us);
            if *since >= self.link_timeout_us {
                self.control.enter_safe_state(SafeReason::LinkTimeout);
            }
        }
    }

    /// Why the loop is in its safe state, if it is.
    pub fn safe_reason(&self) -> Option<SafeReason> {
        self.control.safe_reason()
    }

    /// The safe state's torques (both motors at r_m·fT_hold), N·m.
    pub fn safe_torques_nm(&self) -> [f32; 2] {
        self.control.safe_torques_nm()
    }
}

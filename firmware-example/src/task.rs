//! One run of a control-task firmware's fixed-rate task, with no board in it ([`ControlTask::run`]): the oldest
//! queued sensor frame through the estimator (an `Estimate`) or the controller (a `Control`), and between control
//! frames the controller's link watchdog; the torques the task commands, where a board writes its PWM. The RTIC
//! applications (`rt::control`) call it at every timer tick; the unit tests call it on the host.

use insideout_control::SafeReason;

use crate::protocol::{Reply, TaskStats};
use crate::service::{Frame, LiveAccess};

/// The control task's state between runs: its period, what it commands and what it has done.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlTask {
    period_us: u32,
    torque_nm: [f32; 2],
    safe: Option<SafeReason>,
    control_frames: u32,
}

impl ControlTask {
    /// A task run every `period_us`, commanding no torque until its first control step.
    pub const fn new(period_us: u32) -> ControlTask {
        ControlTask {
            period_us,
            torque_nm: [0.0; 2],
            safe: None,
            control_frames: 0,
        }
    }

    /// The motor torques the task commands now (N·m): the last control step's, the safe state's once the
    /// controller is safe (a board writes them to its PWM at the end of the run), 0 before the first step.
    pub fn torque_nm(&self) -> [f32; 2] {
        self.torque_nm
    }

    /// Why the controller is in its safe state, if it is (as of the last run).
    pub fn safe_reason(&self) -> Option<SafeReason> {
        self.safe
    }

    /// Control frames stepped so far.
    pub fn control_frames(&self) -> u32 {
        self.control_frames
    }

    /// Counts a run that took `ticks` (with a frame or without) in `stats`, with what the task commands after it.
    pub fn record(&self, stats: &mut TaskStats, took_frame: bool, ticks: u32) {
        stats.record(took_frame, ticks);
        stats.control_frames = self.control_frames;
        stats.torque_nm = self.torque_nm;
        stats.safe = self.safe;
    }

    /// One run: `frame` (the oldest waiting, if any) through the estimator or the controller, its reply returned
    /// for the link; a run that steps no controller is one period more for the link watchdog
    /// ([`crate::control::Controller::idle`]). Holds the live state for the whole run.
    pub fn run<'m>(&mut self, live: &mut impl LiveAccess<'m>, frame: Option<Frame>) -> Option<Reply> {
        live.lock(|live| {
            let reply = frame.map(|mut frame| match frame.reference {
                None => live.estimate_reply(frame.seq, &mut frame.sensors),
                Some(reference) => live.control(frame.seq, &mut frame.sensors, &reference),
            });
            match &reply {
                Some(Reply::Control { torque_nm, .. }) => {
                    self.torque_nm = *torque_nm;
                    self.control_frames = self.control_frames.wrapping_add(1);
                }
                _ => {
                    if let Some(controller) = live.controller_mut() {
                        controller.idle(self.period_us);
                    }
                }
            }
            self.safe = live.controller().and_then(|c| c.safe_reason());
            if let (Some(_), Some(controller)) = (self.safe, live.controller()) {
                self.torque_nm = controller.safe_torques_nm();
            }
            reply
        })
    }
}

#[cfg(test)]
mod tests;

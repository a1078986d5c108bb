//! The firmware's request handling, with no board in it: the models in their two flash slots, the A/B update, the
//! input filter, the profile, and the link loop over `embedded-io`. A board supplies the link
//! ([`embedded_io::Read`] + [`embedded_io::Write`]), the flash ([`SlotFlash`]), a [`Profiler`] and two model
//! buffers; the unit tests supply RAM for all of them.
//!
//! The state is split in two, so that a control task can own what an estimate and a control step need while the
//! link is served at a lower priority: [`Live`] (the live model, its boot slot, the input filter's stream and the
//! armed [`Controller`]) and [`Service`] (the flash, the update in progress, the spare model an update decodes
//! into and the spare controller a `ControlStart` builds). The link side reaches the live state only through
//! [`LiveAccess::lock`], for as long as one step takes: a status, a filter restart, the swap of the spare model in
//! at a commit or of the spare controller at a `ControlStart` (two pointers each), or a profile. In a single loop
//! the [`Live`] is its own lock.

use core::hint::black_box;

use embedded_io::{Read, Write};
use estimator::InputFilterState;

use crate::control::{self, Controller};
use crate::fault::BlobFault;
use crate::identity::{FirmwareBuild, SENSORY_SET};
use crate::protocol::{
    self, ControlFilter, ControllerKind, FaultKind, FrameError, LinkAccumulator, LowPassStatus, ModelStatus,
    ProfileReport, Pushed, Reply, Request, UpdateProgress, MAX_FRAME_LEN, MAX_INPUTS, REFERENCE_LEN,
};
use crate::signing::UpdatePolicy;
pub use crate::slots::SlotFlash;
use crate::slots::{self, BootChoice, SlotHeader, SLOT_COUNT, SLOT_HEADER_LEN};
use crate::update::{UpdateError, Updater};
use crate::MAX_HIDDEN;

/// The firmware's model: as many inputs as its sensory set has ([`SENSORY_SET`]: 6 for the bio-inspired set, so
/// two models take 2 × 1.2 KiB of RAM, not 2 × 2 KiB), up to [`MAX_HIDDEN`] hidden units.
pub type Model = estimator::Model<{ SENSORY_SET.input_count() }, MAX_HIDDEN>;

const _: () = assert!(
    MAX_HIDDEN == 32,
    "the estimator compiles the estimate for 32 hidden units"
);

/// How a firmware measures itself ([`Request::Profile`]): a tick counter and the stack.
pub trait Profiler {
    /// Instructions in the loop [`Profiler::calibration_ticks`] times.
    const CALIBRATION_INSTRUCTIONS: u32;

    /// Ticks spent in `work`, or `None` if the counter wrapped during it (the measurement would be wrong).
    fn ticks<F: FnOnce()>(&mut self, work: F) -> Option<u32>;

    /// Ticks over a loop of exactly [`Profiler::CALIBRATION_INSTRUCTIONS`] instructions.
    fn calibration_ticks(&mut self) -> u32;

    /// The deepest the stack has been since boot, in bytes.
    fn stack_peak_bytes(&self) -> u32;

    /// The stack `work` uses below the caller, in bytes.
    fn stack_bytes_used<F: FnOnce()>(&mut self, work: F) -> u32;
}

/// What one request asks of the firmware.
#[derive(Debug, Clone, PartialEq)]
pub enum Handled {
    /// Send this reply.
    Reply(Reply),
    /// Fail on purpose ([`Request::Fault`]); nothing is sent.
    Fault(FaultKind),
}

/// One sensor sample on its way to a control task ([`Service::handle_link_frame`]): an `Estimate`'s, or a
/// `Control`'s with its reference.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// The request's sequence number, for the reply.
    pub seq: u32,
    /// One value per signal of the model's sensory set.
    pub sensors: heapless::Vec<f32, MAX_INPUTS>,
    /// The reference of a control step; `None` for an estimate.
    pub reference: Option<[f32; REFERENCE_LEN]>,
}

/// The live model, the slot it came from, its input filter's stream and the armed controller: everything an
/// estimate and a control step need. The model and the controller are the board's (static buffers), so that moving
/// the `Live` around moves two pointers.
pub struct Live<'m> {
    model: &'m mut Model,
    state: Result<BootChoice, BlobFault>,
    filter: InputFilterState,
    controller: &'m mut Option<Controller>,
}

impl<'m> Live<'m> {
    /// The live model, or why there is none.
    pub fn model(&self) -> Result<&Model, BlobFault> {
        match self.state {
            Ok(_) => Ok(&*self.model),
            Err(fault) => Err(fault),
        }
    }

    /// The slot and sequence number the live model came from.
    pub fn boot_choice(&self) -> Result<BootChoice, BlobFault> {
        self.state
    }

    /// The live model's state, as [`Reply::Status`] reports it.
    pub fn model_status(&self) -> ModelStatus {
        match self.model() {
            Ok(model) => ModelStatus::Ready {
                rollback_version: self.state.ok().and_then(|choice| choice.rollback_version),
                sensory_set: model.sensory_set.code(),
                inputs: model.network.inputs() as u8,
                hidden: model.network.hidden() as u8,
                input_lowpass: model.input_filter.map(|lowpass| LowPassStatus {
                    time_constant_s: lowpass.time_constant_s,
                    sample_period_s: lowpass.sample_period_s,
                }),
            },
            Err(error) => ModelStatus::Invalid { error },
        }
    }

    /// Starts a new stream for the model's input filter (pass-through without a model or a filter).
    pub fn restart_filter(&mut self) {
        self.filter = match self.model() {
            Ok(model) => model.input_filter_state(),
            Err(_) => InputFilterState::new(None),
        };
    }

    /// Validates one sample of the model's sensory set, passes it (in place) through the input filter, the next
    /// sample of its stream, and estimates: the control task's work.
    pub fn estimate(&mut self, sensors: &mut [f32]) -> Result<estimator::Estimate, FrameError> {
        let model = match self.state {
            Ok(_) => &*self.model,
            Err(_) => return Err(FrameError::NoModel),
        };
        protocol::validate_sensors(sensors, model.network.inputs())?;
        self.filter.apply(sensors);
        estimate_once(model, sensors).map_err(|_| FrameError::EstimateOverflow)
    }

    /// The reply to an estimate request for `sensors`.
    pub fn estimate_reply(&mut self, seq: u32, sensors: &mut [f32]) -> Reply {
        match self.estimate(sensors) {
            Ok(estimate) => Reply::Estimate {
                seq,
                joint_angle_rad: estimate.joint_angle_rad,
                extrapolating: estimate.extrapolating,
            },
            Err(error) => error_reply(seq, error),
        }
    }

    /// Arms the controller the link side built in `spare`, by swapping the two buffers (the one armed before, if
    /// any, becomes the spare), and starts a new stream for the input filter; the reply confirms it. Without a model
    /// it is refused ([`FrameError::NoModel`]) and nothing changes.
    pub fn start_control(&mut self, seq: u32, spare: &mut &'m mut Option<Controller>) -> Reply {
        if self.model().is_err() {
            return error_reply(seq, FrameError::NoModel);
        }
        let Some(armed) = spare.as_ref() else {
            return error_reply(seq, FrameError::BadControlSettings);
        };
        let reply = Reply::ControlStarted {
            seq,
            controller: armed.kind(),
            filter: armed.filter(),
            link_timeout_ms: armed.link_timeout_ms(),
        };
        core::mem::swap(&mut self.controller, spare);
        self.restart_filter();
        reply
    }

    /// One control step (the control task's work): the estimate of `sensors` (through the input filter, as
    /// [`Live::estimate`]), then the controller on it, the frame's raw motor readings and tensions and
    /// `reference`. A frame of the wrong length is refused without a step; a non-finite value or an overflowing
    /// estimate is a step that puts the controller in its safe state. (Not inlined: the link loop and a control
    /// task share one copy of the controller's code.)
    #[inline(never)]
    pub fn control(&mut self, seq: u32, sensors: &mut [f32], reference: &[f32; REFERENCE_LEN]) -> Reply {
        if self.controller.is_none() {
            return error_reply(seq, FrameError::ControlNotStarted);
        }
        let inputs = match self.model() {
            Ok(model) => model.network.inputs(),
            Err(_) => return error_reply(seq, FrameError::NoModel),
        };
        if let Err(error @ FrameError::WrongInputCount { .. }) = protocol::validate_sensors(sensors, inputs) {
            return error_reply(seq, error);
        }
        // The raw readings, before the input filter works on `sensors` in place.
        let Some((motors, tension_n)) = control::readings(sensors) else {
            let count = |n: usize| n.min(usize::from(u8::MAX)) as u8;
            let error = FrameError::WrongInputCount {
                expected: count(inputs),
                got: count(sensors.len()),
            };
            return error_reply(seq, error);
        };
        let estimate = self.estimate(sensors).ok();
        let Some(controller) = self.controller.as_mut() else {
            return error_reply(seq, FrameError::ControlNotStarted);
        };
        let output = controller.step(estimate, motors, tension_n, control::reference(reference));
        Reply::Control {
            seq,
            torque_nm: output.torque_nm,
            joint_angle_rad: estimate.map_or(f32::NAN, |e| e.joint_angle_rad),
            extrapolating: estimate.is_some_and(|e| e.extrapolating),
            safe: output.safe,
        }
    }

    /// The armed controller, if any.
    pub fn controller(&self) -> Option<&Controller> {
        self.controller.as_ref()
    }

    /// The armed controller, if any, to run its watchdog ([`Controller::idle`]).
    pub fn controller_mut(&mut self) -> Option<&mut Controller> {
        self.controller.as_mut()
    }
}

/// How the link side reaches the [`Live`] state: directly in a single loop, through a lock where a control task at
/// a higher priority holds it (an RTIC shared resource, say).
pub trait LiveAccess<'m> {
    /// Runs `f` on the live state (with the control task held off for as long as `f` takes).
    fn lock<R>(&mut self, f: impl FnOnce(&mut Live<'m>) -> R) -> R;
}

impl<'m> LiveAccess<'m> for Live<'m> {
    fn lock<R>(&mut self, f: impl FnOnce(&mut Live<'m>) -> R) -> R {
        f(self)
    }
}

/// The link side: the slot flash, the update in progress, the spare model an update decodes into and the spare
/// controller a `ControlStart` builds.
pub struct Service<'m, F: SlotFlash> {
    spare: &'m mut Model,
    spare_controller: &'m mut Option<Controller>,
    flash: F,
    updater: Updater,
    build: FirmwareBuild,
    policy: UpdatePolicy,
    boot_stack_bytes: u32,
}

impl<'m, F: SlotFlash> Service<'m, F> {
    /// Boots: decodes the newest valid slot of `flash` that holds a network of this build's sensory set
    /// ([`SENSORY_SET`]) into the first of `models`, in place; the second becomes the spare. Of `controllers`, the
    /// first holds the armed controller, the second the one a `ControlStart` builds (both are disarmed here).
    /// Slots and updates are checked by this build's [`UpdatePolicy::BUILT`].
    pub fn boot(
        flash: F,
        models: [&'m mut Model; 2],
        controllers: [&'m mut Option<Controller>; 2],
        build: FirmwareBuild,
    ) -> (Self, Live<'m>) {
        Self::boot_with_policy(flash, models, controllers, build, UpdatePolicy::BUILT)
    }

    /// [`Service::boot`] checking slots and updates by `policy` (which the build's `Status` then reports).
    pub fn boot_with_policy(
        flash: F,
        models: [&'m mut Model; 2],
        controllers: [&'m mut Option<Controller>; 2],
        build: FirmwareBuild,
        policy: UpdatePolicy,
    ) -> (Self, Live<'m>) {
        let [first, second] = models;
        let [controller, spare_controller] = controllers;
        *controller = None;
        *spare_controller = None;
        let state = slots::boot_into([flash.slot(0), flash.slot(1)], Some(SENSORY_SET), &policy, first);
        let mut live = Live {
            model: first,
            state,
            filter: InputFilterState::new(None),
            controller,
        };
        live.restart_filter();
        let service = Service {
            spare: second,
            spare_controller,
            flash,
            updater: Updater::with_slot_stride(F::SLOT_STRIDE),
            build: build.with_policy(&policy),
            policy,
            boot_stack_bytes: 0,
        };
        (service, live)
    }

    /// Records the deepest stack of the boot (a profile reports the larger of it and the stack since).
    pub fn set_boot_stack_bytes(&mut self, bytes: u32) {
        self.boot_stack_bytes = bytes;
    }

    /// What the firmware was built as.
    pub fn build(&self) -> FirmwareBuild {
        self.build
    }

    /// The status report (`seq: None` for the one sent at boot).
    pub fn status<'l>(&self, live: &mut impl LiveAccess<'l>, seq: Option<u32>) -> Reply {
        Reply::Status {
            seq,
            model: live.lock(|live| live.model_status()),
            build: self.build,
        }
    }

    /// Answers one decoded request. An `Estimate` is served here too (through the lock); a firmware whose control
    /// task estimates hands those to it instead and calls this for the rest.
    pub fn handle<P: Profiler>(
        &mut self,
        request: &mut Request,
        live: &mut impl LiveAccess<'m>,
        profiler: &mut P,
    ) -> Handled {
        let reply = match request {
            Request::Estimate { seq, sensors } => live.lock(|live| live.estimate_reply(*seq, sensors)),
            Request::Status { seq } => self.status(live, Some(*seq)),
            Request::Profile {
                seq,
                sensors,
                repetitions,
            } => {
                let boot_stack_bytes = self.boot_stack_bytes;
                let result = live
                    .lock(|live| profile(live.model(), sensors, *repetitions, boot_stack_bytes, profiler));
                match result {
                    Ok(report) => Reply::Profile(ProfileReport { seq: *seq, ..report }),
                    Err(error) => error_reply(*seq, error),
                }
            }
            Request::Fault { kind, .. } => return Handled::Fault(*kind),
            Request::UpdateBegin { seq, length, crc32 } => {
                let result = self.update_begin(live, *length, *crc32);
                update_reply(*seq, result)
            }
            Request::UpdateChunk { seq, offset, data } => {
                let result = self.update_chunk(*offset, data);
                update_reply(*seq, result)
            }
            // Only a model that changed starts a new stream: a refused commit leaves the filter as it was.
            Request::UpdateCommit { seq } => {
                let result = self.update_commit(live);
                update_reply(*seq, result)
            }
            Request::ResetInputFilter { seq } => {
                live.lock(Live::restart_filter);
                self.status(live, Some(*seq))
            }
            Request::TaskStats { seq } => error_reply(*seq, FrameError::NoControlTask),
            Request::ControlStart {
                seq,
                controller,
                filter,
                link_timeout_ms,
            } => self.start_control(live, *seq, *controller, *filter, *link_timeout_ms),
            Request::Control {
                seq,
                sensors,
                reference,
            } => live.lock(|live| live.control(*seq, sensors, reference)),
        };
        Handled::Reply(reply)
    }

    /// Answers what the link's frame accumulator found (`None` while a frame is incomplete).
    pub fn handle_pushed<P: Profiler>(
        &mut self,
        pushed: Pushed<'_>,
        live: &mut impl LiveAccess<'m>,
        profiler: &mut P,
    ) -> Option<Handled> {
        match pushed {
            Pushed::Pending => None,
            Pushed::Overflow => Some(Handled::Reply(Reply::Error {
                seq: None,
                error: FrameError::TooLong,
            })),
            Pushed::Frame(frame) => Some(match protocol::decode_frame::<Request>(frame) {
                Ok(mut request) => self.handle(&mut request, live, profiler),
                Err(error) => Handled::Reply(Reply::Error { seq: None, error }),
            }),
        }
    }

    /// What a firmware with a control task does with one frame from the link: a sensor sample (`Estimate`, or
    /// `Control` with its reference) goes to `to_control` (which answers whether its queue took it; if not the host
    /// is told [`FrameError::ControlQueueFull`]) and is answered by the control task; `TaskStats` is answered from
    /// `stats`; every other request is handled here ([`Service::handle`]). `None` when the reply is the control
    /// task's.
    pub fn handle_link_frame<P: Profiler>(
        &mut self,
        frame: &mut [u8],
        live: &mut impl LiveAccess<'m>,
        profiler: &mut P,
        to_control: impl FnOnce(Frame) -> bool,
        stats: impl FnOnce(u32) -> crate::protocol::TaskStats,
    ) -> Option<Handled> {
        let reply = match protocol::decode_frame::<Request>(frame) {
            Ok(Request::Estimate { seq, sensors }) => {
                if to_control(Frame {
                    seq,
                    sensors,
                    reference: None,
                }) {
                    return None;
                }
                error_reply(seq, FrameError::ControlQueueFull)
            }
            Ok(Request::Control {
                seq,
                sensors,
                reference,
            }) => {
                if to_control(Frame {
                    seq,
                    sensors,
                    reference: Some(reference),
                }) {
                    return None;
                }
                error_reply(seq, FrameError::ControlQueueFull)
            }
            Ok(Request::TaskStats { seq }) => Reply::TaskStats(stats(seq)),
            Ok(mut request) => return Some(self.handle(&mut request, live, profiler)),
            Err(error) => Reply::Error { seq: None, error },
        };
        Some(Handled::Reply(reply))
    }

    /// Serves the link: answers every frame with one reply, until a request asks for a fault (returned, for the
    /// caller to commit) or the link fails. (The boot status, [`Service::status`] with `seq: None`, is the caller's
    /// to send first.)
    pub fn serve<L: Read + Write, P: Profiler>(
        &mut self,
        link: &mut L,
        live: &mut impl LiveAccess<'m>,
        profiler: &mut P,
    ) -> Result<FaultKind, L::Error> {
        let mut frames = LinkAccumulator::new();
        let mut byte = [0u8; 1];
        loop {
            if link.read(&mut byte)? == 0 {
                continue;
            }
            match self.handle_pushed(frames.push(byte[0]), live, profiler) {
                None => {}
                Some(Handled::Reply(reply)) => send(link, &reply)?,
                Some(Handled::Fault(kind)) => return Ok(kind),
            }
        }
    }

    /// `UpdateBegin`: erase the slot the live model did not come from.
    fn update_begin(
        &mut self,
        live: &mut impl LiveAccess<'m>,
        length: u32,
        crc32: u32,
    ) -> Result<UpdateProgress, UpdateError> {
        let target = match live.lock(|live| live.state) {
            Ok(choice) => SLOT_COUNT - 1 - choice.slot,
            Err(_) => 1,
        };
        self.updater.begin(&mut self.flash, target, length, crc32)?;
        Ok(UpdateProgress::Receiving { next_offset: 0 })
    }

    /// `UpdateChunk`.
    fn update_chunk(&mut self, offset: u32, data: &[u8]) -> Result<UpdateProgress, UpdateError> {
        let next_offset = self.updater.chunk(&mut self.flash, offset, data)?;
        Ok(UpdateProgress::Receiving { next_offset })
    }

    /// `ControlStart`: build the controller in the spare buffer, outside the lock (the control task may run
    /// meanwhile), then arm it by a swap under the lock ([`Live::start_control`]). (Not inlined, so that the link
    /// loop's frame does not hold the construction's temporaries.)
    #[inline(never)]
    fn start_control(
        &mut self,
        live: &mut impl LiveAccess<'m>,
        seq: u32,
        kind: ControllerKind,
        filter: ControlFilter,
        link_timeout_ms: u16,
    ) -> Reply {
        if let Err(error) = Controller::build_into(self.spare_controller, kind, filter, link_timeout_ms) {
            return error_reply(seq, error);
        }
        let spare = &mut self.spare_controller;
        live.lock(|live| live.start_control(seq, spare))
    }

    /// `UpdateCommit`: check the transfer, check the image by the policy (its signature, its rollback version
    /// against the live model's), decode it into the spare model (refusing a network for another sensory set than
    /// this build reads), write the slot header, then swap the spare in and restart the filter (the only step
    /// under the lock: two pointers and the filter's state).
    fn update_commit(&mut self, live: &mut impl LiveAccess<'m>) -> Result<UpdateProgress, UpdateError> {
        let arrived = self.updater.finish()?;
        let slot_bytes = self.flash.slot(arrived.slot);
        let image = slot_bytes
            .get(SLOT_HEADER_LEN..SLOT_HEADER_LEN + arrived.length as usize)
            .ok_or(UpdateError::Flash)?;
        let accepted = self.policy.check(image).map_err(UpdateError::Invalid)?;
        let previous = live.lock(|live| live.state);
        let running_version = previous.ok().and_then(|choice| choice.rollback_version);
        self.policy
            .check_rollback(running_version, accepted.rollback_version)
            .map_err(UpdateError::Invalid)?;
        estimator::blob::decode_into(accepted.blob, Some(SENSORY_SET), self.spare)
            .map_err(|e| UpdateError::Invalid(BlobFault::from(e)))?;
        let sequence = previous.map_or(1, |choice| choice.sequence.wrapping_add(1));
        let offered_version = accepted.rollback_version;
        let header = SlotHeader::for_blob(sequence, image);
        self.updater
            .write_header(&mut self.flash, arrived.slot, &header)?;
        let choice = BootChoice {
            slot: arrived.slot,
            sequence,
            rollback_version: offered_version,
        };
        let spare = &mut self.spare;
        live.lock(|live| {
            core::mem::swap(&mut live.model, spare);
            live.state = Ok(choice);
            live.restart_filter();
        });
        Ok(UpdateProgress::Committed {
            slot: arrived.slot as u8,
            sequence,
        })
    }
}

/// Measures `repetitions` estimates on `sensors` as they are (no input filter: a profile measures the network
/// alone).
fn profile<P: Profiler>(
    model: Result<&Model, BlobFault>,
    sensors: &[f32],
    repetitions: u16,
    boot_stack_bytes: u32,
    profiler: &mut P,
) -> Result<ProfileReport, FrameError> {
    if repetitions == 0 {
        return Err(FrameError::BadRepetitions);
    }
    let model = model.map_err(|_| FrameError::NoModel)?;
    protocol::validate_sensors(sensors, model.network.inputs())?;
    let first = estimate_once(model, sensors).map_err(|_| FrameError::EstimateOverflow)?;
    // One estimate first, to refuse a count the counter cannot hold before spending it. The count offered back
    // leaves a quarter for the spread of one estimate between inputs and runs, so that asking for it succeeds.
    let too_long = |one: u32| FrameError::ProfileTooLong {
        max_repetitions: (PROFILE_TICK_BUDGET / one.max(1) * 3 / 4).clamp(1, u32::from(u16::MAX)) as u16,
    };
    let one = profiler
        .ticks(|| {
            let _ = black_box(estimate_once(model, black_box(sensors)));
        })
        .ok_or(too_long(PROFILE_TICK_BUDGET))?;
    if u64::from(one) * u64::from(repetitions) > u64::from(PROFILE_TICK_BUDGET) {
        return Err(too_long(one));
    }
    let estimate_ticks = profiler
        .ticks(|| {
            for _ in 0..repetitions {
                let _ = black_box(estimate_once(model, black_box(sensors)));
            }
        })
        .ok_or(too_long(one))?;
    let empty_loop_ticks = profiler
        .ticks(|| {
            for _ in 0..repetitions {
                let _ = black_box(black_box(sensors).len());
            }
        })
        .ok_or(too_long(one))?;
    let calibration_ticks = profiler.calibration_ticks();
    let peak_stack_bytes = profiler.stack_peak_bytes().max(boot_stack_bytes);
    let estimate_stack_bytes = profiler.stack_bytes_used(|| {
        let _ = black_box(estimate_once(model, black_box(sensors)));
    });
    Ok(ProfileReport {
        seq: 0,
        joint_angle_rad: first.joint_angle_rad,
        repetitions,
        estimate_ticks,
        empty_loop_ticks,
        calibration_ticks,
        calibration_instructions: P::CALIBRATION_INSTRUCTIONS,
        estimate_stack_bytes,
        peak_stack_bytes,
    })
}

/// The most ticks a profile may span: half of SysTick's 24-bit range, so one estimate's spread cannot wrap it.
pub const PROFILE_TICK_BUDGET: u32 = 1 << 23;

pub(crate) fn error_reply(seq: u32, error: FrameError) -> Reply {
    Reply::Error {
        seq: Some(seq),
        error,
    }
}

fn update_reply(seq: u32, result: Result<UpdateProgress, UpdateError>) -> Reply {
    match result {
        Ok(progress) => Reply::Update { seq, progress },
        Err(e) => error_reply(seq, FrameError::Update(e)),
    }
}

/// One estimate behind a call boundary, so its frame is measured as a real call would be; compiled in the
/// estimator's crate, at its optimisation level (`Model::estimate_compiled_here`).
#[inline(never)]
fn estimate_once(model: &Model, sensors: &[f32]) -> Result<estimator::Estimate, estimator::EstimateError> {
    model.estimate_compiled_here(sensors)
}

/// Sends one reply frame. Every reply fits a frame (a unit test of the protocol checks the largest).
pub fn send<L: Write>(link: &mut L, reply: &Reply) -> Result<(), L::Error> {
    let mut out = [0u8; MAX_FRAME_LEN];
    match protocol::encode_frame(reply, &mut out) {
        Ok(frame) => link.write_all(frame),
        Err(_) => Ok(()),
    }
}

#[cfg(test)]
pub(crate) mod tests;

#[cfg(all(test, feature = "signed-updates"))]
mod signed_tests;

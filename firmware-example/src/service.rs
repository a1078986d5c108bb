//! The firmware's request handling, with no board in it: the models in their two flash slots, the A/B update, the
//! input filter, the profile, and the link loop over `embedded-io`. A board supplies the link
//! ([`embedded_io::Read`] + [`embedded_io::Write`]), the flash ([`SlotFlash`]), a [`Profiler`] and two model
//! buffers; the unit tests supply RAM for all of them.

use core::hint::black_box;

use embedded_io::{Read, Write};
use embedded_storage::nor_flash::NorFlash;
use estimator::InputFilterState;

use crate::fault::BlobFault;
use crate::identity::{FirmwareBuild, SENSORY_SET};
use crate::protocol::{
    self, FaultKind, FrameError, LinkAccumulator, LowPassStatus, ModelStatus, ProfileReport, Pushed, Reply,
    Request, UpdateProgress, MAX_FRAME_LEN, MAX_INPUTS,
};
use crate::slots::{self, BootChoice, SlotHeader, SLOT_COUNT, SLOT_HEADER_LEN};
use crate::update::{UpdateError, Updater};
use crate::MAX_HIDDEN;

/// The firmware's model: up to [`MAX_INPUTS`] inputs, up to [`MAX_HIDDEN`] hidden units.
pub type Model = estimator::Model<MAX_INPUTS, MAX_HIDDEN>;

/// NOR flash holding the [`SLOT_COUNT`] weight-blob slots (`crate::slots`), which the CPU can also read in place
/// (memory-mapped, as on every Cortex-M): offsets of the [`NorFlash`] methods count from slot A's first byte.
pub trait SlotFlash: NorFlash {
    /// The bytes of slot `index` (0 = A, 1 = B) as the CPU reads them.
    fn slot(&self, index: usize) -> &[u8];
}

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

/// The live model, the spare one an update decodes into, the slot flash, the update in progress and the input
/// filter's state.
pub struct Service<'m, F: SlotFlash> {
    models: [&'m mut Model; 2],
    live: usize,
    state: Result<BootChoice, BlobFault>,
    flash: F,
    updater: Updater,
    filter: InputFilterState,
    build: FirmwareBuild,
    boot_stack_bytes: u32,
}

impl<'m, F: SlotFlash> Service<'m, F> {
    /// Boots: decodes the newest valid slot of `flash` that holds a network of this build's sensory set
    /// ([`SENSORY_SET`]) into the first of `models`, in place.
    pub fn boot(flash: F, models: [&'m mut Model; 2], build: FirmwareBuild) -> Self {
        let [first, second] = models;
        let state = slots::boot_into([flash.slot(0), flash.slot(1)], Some(SENSORY_SET), first);
        let mut service = Service {
            models: [first, second],
            live: 0,
            state,
            flash,
            updater: Updater::new(),
            filter: InputFilterState::new(None),
            build,
            boot_stack_bytes: 0,
        };
        service.restart_filter();
        service
    }

    /// Records the deepest stack of the boot (a profile reports the larger of it and the stack since).
    pub fn set_boot_stack_bytes(&mut self, bytes: u32) {
        self.boot_stack_bytes = bytes;
    }

    /// The live model, or why there is none.
    pub fn model(&self) -> Result<&Model, BlobFault> {
        match self.state {
            Ok(_) => Ok(&*self.models[self.live]),
            Err(fault) => Err(fault),
        }
    }

    /// The slot and sequence number the live model came from.
    pub fn boot_choice(&self) -> Result<BootChoice, BlobFault> {
        self.state
    }

    /// What the firmware was built as.
    pub fn build(&self) -> FirmwareBuild {
        self.build
    }

    /// The live model's state, as [`Reply::Status`] reports it.
    pub fn model_status(&self) -> ModelStatus {
        match self.model() {
            Ok(model) => ModelStatus::Ready {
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

    /// The status report (`seq: None` for the one sent at boot).
    pub fn status(&self, seq: Option<u32>) -> Reply {
        Reply::Status {
            seq,
            model: self.model_status(),
            build: self.build,
        }
    }

    fn restart_filter(&mut self) {
        self.filter = match self.model() {
            Ok(model) => model.input_filter_state(),
            Err(_) => InputFilterState::new(None),
        };
    }

    /// Answers one decoded request.
    pub fn handle<P: Profiler>(&mut self, request: &mut Request, profiler: &mut P) -> Handled {
        let reply = match request {
            Request::Estimate { seq, sensors } => match self.filtered_estimate(sensors) {
                Ok(estimate) => Reply::Estimate {
                    seq: *seq,
                    joint_angle_rad: estimate.joint_angle_rad,
                    extrapolating: estimate.extrapolating,
                },
                Err(error) => error_reply(*seq, error),
            },
            Request::Status { seq } => self.status(Some(*seq)),
            Request::Profile {
                seq,
                sensors,
                repetitions,
            } => match self.profile(sensors, *repetitions, profiler) {
                Ok(report) => Reply::Profile(ProfileReport { seq: *seq, ..report }),
                Err(error) => error_reply(*seq, error),
            },
            Request::Fault { kind, .. } => return Handled::Fault(*kind),
            Request::UpdateBegin { seq, length, crc32 } => {
                let result = self.update_begin(*length, *crc32);
                update_reply(*seq, result)
            }
            Request::UpdateChunk { seq, offset, data } => {
                let result = self.update_chunk(*offset, data);
                update_reply(*seq, result)
            }
            Request::UpdateCommit { seq } => {
                let result = self.update_commit();
                // Only a model that changed starts a new stream: a refused commit leaves the filter as it was.
                if result.is_ok() {
                    self.restart_filter();
                }
                update_reply(*seq, result)
            }
            Request::ResetInputFilter { seq } => {
                self.restart_filter();
                self.status(Some(*seq))
            }
        };
        Handled::Reply(reply)
    }

    /// Answers what the link's frame accumulator found (`None` while a frame is incomplete).
    pub fn handle_pushed<P: Profiler>(&mut self, pushed: Pushed<'_>, profiler: &mut P) -> Option<Handled> {
        match pushed {
            Pushed::Pending => None,
            Pushed::Overflow => Some(Handled::Reply(Reply::Error {
                seq: None,
                error: FrameError::TooLong,
            })),
            Pushed::Frame(frame) => Some(match protocol::decode_frame::<Request>(frame) {
                Ok(mut request) => self.handle(&mut request, profiler),
                Err(error) => Handled::Reply(Reply::Error { seq: None, error }),
            }),
        }
    }

    /// Serves the link: answers every frame with one reply, until a request asks for a fault (returned, for the
    /// caller to commit) or the link fails. (The boot status, [`Service::status`] with `seq: None`, is the caller's
    /// to send first.)
    pub fn serve<L: Read + Write, P: Profiler>(
        &mut self,
        link: &mut L,
        profiler: &mut P,
    ) -> Result<FaultKind, L::Error> {
        let mut frames = LinkAccumulator::new();
        let mut byte = [0u8; 1];
        loop {
            if link.read(&mut byte)? == 0 {
                continue;
            }
            match self.handle_pushed(frames.push(byte[0]), profiler) {
                None => {}
                Some(Handled::Reply(reply)) => send(link, &reply)?,
                Some(Handled::Fault(kind)) => return Ok(kind),
            }
        }
    }

    /// Validates the inputs, passes them (in place) through the model's input filter, the next sample of its
    /// stream, and runs the estimator.
    fn filtered_estimate(&mut self, sensors: &mut [f32]) -> Result<estimator::Estimate, FrameError> {
        let model = self.model().map_err(|_| FrameError::NoModel)?;
        protocol::validate_sensors(sensors, model.network.inputs())?;
        self.filter.apply(sensors);
        let model = self.model().map_err(|_| FrameError::NoModel)?;
        model.estimate(sensors).map_err(|_| FrameError::EstimateOverflow)
    }

    /// Measures `repetitions` estimates on `sensors` as they are (no input filter: a profile measures the network
    /// alone).
    fn profile<P: Profiler>(
        &self,
        sensors: &[f32],
        repetitions: u16,
        profiler: &mut P,
    ) -> Result<ProfileReport, FrameError> {
        if repetitions == 0 {
            return Err(FrameError::BadRepetitions);
        }
        let model = self.model().map_err(|_| FrameError::NoModel)?;
        protocol::validate_sensors(sensors, model.network.inputs())?;
        let first = model
            .estimate(sensors)
            .map_err(|_| FrameError::EstimateOverflow)?;
        // One estimate first, to refuse a count the counter cannot hold before spending it.
        let too_long = |one: u32| FrameError::ProfileTooLong {
            max_repetitions: (PROFILE_TICK_BUDGET / one.max(1)).clamp(1, u32::from(u16::MAX)) as u16,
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
        let peak_stack_bytes = profiler.stack_peak_bytes().max(self.boot_stack_bytes);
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

    /// `UpdateBegin`: erase the slot the live model did not come from.
    fn update_begin(&mut self, length: u32, crc32: u32) -> Result<UpdateProgress, UpdateError> {
        let target = match self.state {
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

    /// `UpdateCommit`: check the transfer, decode it into the spare model (refusing a network for another sensory
    /// set than this build reads), write the slot header, switch.
    fn update_commit(&mut self) -> Result<UpdateProgress, UpdateError> {
        let arrived = self.updater.finish()?;
        let slot_bytes = self.flash.slot(arrived.slot);
        let blob = slot_bytes
            .get(SLOT_HEADER_LEN..SLOT_HEADER_LEN + arrived.length as usize)
            .ok_or(UpdateError::Flash)?;
        let spare = 1 - self.live;
        estimator::blob::decode_into(blob, Some(SENSORY_SET), self.models[spare])
            .map_err(|e| UpdateError::Invalid(BlobFault::from(e)))?;
        let sequence = self.state.map_or(1, |choice| choice.sequence.wrapping_add(1));
        let header = SlotHeader::for_blob(sequence, blob);
        Updater::write_header(&mut self.flash, arrived.slot, &header)?;
        self.live = spare;
        self.state = Ok(BootChoice {
            slot: arrived.slot,
            sequence,
        });
        Ok(UpdateProgress::Committed {
            slot: arrived.slot as u8,
            sequence,
        })
    }
}

/// The most ticks a profile may span: half of SysTick's 24-bit range, so one estimate's spread cannot wrap it.
pub const PROFILE_TICK_BUDGET: u32 = 1 << 23;

fn error_reply(seq: u32, error: FrameError) -> Reply {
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

/// One estimate behind a call boundary, so its frame is measured as a real call would be.
#[inline(never)]
fn estimate_once(model: &Model, sensors: &[f32]) -> Result<estimator::Estimate, estimator::EstimateError> {
    model.estimate(sensors)
}

/// Sends one reply frame. Every reply fits a frame (a unit test of the protocol checks the largest).
pub fn send<L: Write>(link: &mut L, reply: &Reply) -> Result<(), L::Error> {
    let mut out = [0u8; MAX_FRAME_LEN];
    match protocol::encode_frame(reply, &mut out) {
        Ok(frame) => link.write_all(frame),
        Err(_) => Ok(()),
    }
}

//! The serial protocol between a host and the firmware: frame types and their codec (no_std, no heap).
//!
//! Every frame on the wire is `COBS(postcard(message))` followed by one `0x00` delimiter. The host sends
//! [`Request`]s; the firmware answers every frame with exactly one [`Reply`] and, once at boot, sends an unsolicited
//! [`Reply::Status`] with `seq: None`. The README of this crate documents the byte layout.

use heapless::Vec;
use serde::{Deserialize, Serialize};

pub use crate::fault::BlobFault;
pub use crate::identity::FirmwareBuild;
pub use insideout_control::{ControllerKind, SafeReason};

/// The most sensor values one request carries (the All Available Data set, 12 signals; SPEC §5.3).
pub const MAX_INPUTS: usize = estimator::SensorySet::MAX_INPUTS;

/// The longest postcard payload of any message (before COBS), CRC-32 included, in bytes: a [`Request::Control`]
/// of 12 sensor values takes 91.
pub const MAX_PAYLOAD_LEN: usize = 128;

/// The values of a [`Request::Control`]'s reference: `[x1d, x1d', x1d'', x1d''', x1d'''', Sd, Sd', Sd'']` (rad and
/// its first four derivatives, N·m/rad and its first two; SPEC §2.5).
pub const REFERENCE_LEN: usize = 8;

/// The longest COBS encoding of a payload, delimiter excluded, in bytes: what a receiver buffers
/// ([`LinkAccumulator`]). A longer frame is answered with [`FrameError::TooLong`].
pub const MAX_ENCODED_LEN: usize = cobs::max_encoding_length(MAX_PAYLOAD_LEN);

/// The longest frame on the wire, delimiter included, in bytes.
pub const MAX_FRAME_LEN: usize = MAX_ENCODED_LEN + 1;

/// The receiver's frame buffer: frames up to [`MAX_ENCODED_LEN`] bytes, so payloads up to [`MAX_PAYLOAD_LEN`].
pub type LinkAccumulator = FrameAccumulator<MAX_ENCODED_LEN>;

/// The frame delimiter.
pub const DELIMITER: u8 = 0x00;

/// A message from the host to the firmware.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Request {
    /// Estimate the joint angle from one sample of the model's sensory set (in the set's input order).
    Estimate {
        /// Echoed in the reply.
        seq: u32,
        /// One value per signal of the model's sensory set, in SI units (rad, rad/s, N, …).
        sensors: Vec<f32, MAX_INPUTS>,
    },
    /// Ask for the state of the model in flash.
    Status {
        /// Echoed in the reply.
        seq: u32,
    },
    /// Run the estimate `repetitions` times and measure it (SysTick ticks, stack depth).
    Profile {
        /// Echoed in the reply.
        seq: u32,
        /// As in [`Request::Estimate`].
        sensors: Vec<f32, MAX_INPUTS>,
        /// How many back-to-back estimates the measurement covers (at least 1).
        repetitions: u16,
    },
    /// Test hook: make the firmware fail on purpose (it must end a QEMU run with a failure code, never hang).
    Fault {
        /// Not answered: the firmware stops.
        seq: u32,
        /// Which failure.
        kind: FaultKind,
    },
    /// Start a weight update: erase the inactive slot and expect `length` bytes with CRC-32 `crc32`
    /// ([`crate::update`]). The current model keeps serving.
    UpdateBegin {
        /// Echoed in the reply.
        seq: u32,
        /// Bytes of the new blob.
        length: u32,
        /// CRC-32 (zlib's) of the new blob's bytes.
        crc32: u32,
    },
    /// The next bytes of the new blob, at `offset` (chunks go in order; the last may be shorter).
    UpdateChunk {
        /// Echoed in the reply.
        seq: u32,
        /// Offset of `data` in the blob.
        offset: u32,
        /// At most [`crate::update::CHUNK_LEN`] bytes.
        data: Vec<u8, { crate::update::CHUNK_LEN }>,
    },
    /// Verify the new blob (length, CRC, a full decode), make its slot the newest and switch to it.
    UpdateCommit {
        /// Echoed in the reply.
        seq: u32,
    },
    /// Restart the model's input filter (a version-2 blob's low-pass): the next [`Request::Estimate`] starts a new
    /// stream of samples. Answered by [`Reply::Status`]. The filter also restarts at boot and after a commit.
    ResetInputFilter {
        /// Echoed in the reply.
        seq: u32,
    },
    /// Ask for the fixed-rate control task's statistics (its worst-case duration): [`Reply::TaskStats`], or
    /// [`FrameError::NoControlTask`] from a firmware that estimates in its link loop.
    TaskStats {
        /// Echoed in the reply.
        seq: u32,
    },
    /// Arm (or re-arm) the firmware's controller: `controller`'s recommended settings
    /// (`insideout_control::ControlSettings::recommended`) on the paper's plant, in f32, the joint state from
    /// `filter`, and a fresh stream for the model's input filter; a loop in its safe state leaves it. Answered by
    /// [`Reply::ControlStarted`].
    ControlStart {
        /// Echoed in the reply.
        seq: u32,
        /// The control law.
        controller: ControllerKind,
        /// How the joint angle and velocity are made from the estimates.
        filter: ControlFilter,
        /// The control task's link watchdog: this many milliseconds without a [`Request::Control`] after the
        /// first one put the loop in its safe state ([`SafeReason::LinkTimeout`]); 1 or more
        /// ([`crate::control::LINK_TIMEOUT_MS`] is the documented choice). A one-loop firmware has no watchdog.
        link_timeout_ms: u16,
    },
    /// One control step: the sensors through the input filter and the estimator (as [`Request::Estimate`]), then
    /// the controller on the estimate, the raw (unfiltered) motor readings and, where the set has both, tendon
    /// tensions, and `reference`. Answered by [`Reply::Control`].
    Control {
        /// Echoed in the reply.
        seq: u32,
        /// As in [`Request::Estimate`].
        sensors: Vec<f32, MAX_INPUTS>,
        /// The reference at this step ([`REFERENCE_LEN`] values, in the order documented there).
        reference: [f32; REFERENCE_LEN],
    },
}

/// How the firmware's controller makes the joint angle and velocity at a step from the estimates
/// ([`Request::ControlStart`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum ControlFilter {
    /// `estimator::JointStatePredictor` at the estimate's own sample (the estimate is of this frame's sensors).
    Predictor,
    /// `estimator::JointObserver` on the measured (or, without load cells, modelled) tensions, corrected by the
    /// estimates at `bandwidth_hz`.
    Observer {
        /// The correction bandwidth, Hz (positive, below 1/(4π·1 ms) ≈ 80 Hz).
        bandwidth_hz: f32,
    },
}

/// A failure the host can trigger with [`Request::Fault`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum FaultKind {
    /// A Rust panic.
    Panic,
    /// A HardFault (an undefined instruction, escalated).
    HardFault,
}

/// A message from the firmware to the host.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Reply {
    /// The answer to [`Request::Estimate`].
    Estimate {
        /// The request's sequence number.
        seq: u32,
        /// Estimated joint angle x1 (rad, π = upright; SPEC §1.2).
        joint_angle_rad: f32,
        /// Whether some input lay outside the babbling range the network was trained on.
        extrapolating: bool,
    },
    /// The request could not be served.
    Error {
        /// The request's sequence number, `None` when the frame could not be decoded far enough to read it.
        seq: Option<u32>,
        /// What was wrong.
        error: FrameError,
    },
    /// The state of the model; sent once at boot with `seq: None`, and in answer to [`Request::Status`] and
    /// [`Request::ResetInputFilter`].
    Status {
        /// The request's sequence number, `None` for the boot report.
        seq: Option<u32>,
        /// The model in flash.
        model: ModelStatus,
        /// What the firmware was built as (board, tanh kernel, sensory set, protocol version).
        build: FirmwareBuild,
    },
    /// The answer to [`Request::Profile`].
    Profile(ProfileReport),
    /// The answer to an update request.
    Update {
        /// The request's sequence number.
        seq: u32,
        /// Where the update stands.
        progress: UpdateProgress,
    },
    /// The answer to [`Request::TaskStats`].
    TaskStats(TaskStats),
    /// The answer to [`Request::ControlStart`]: the controller is armed as the request asked.
    ControlStarted {
        /// The request's sequence number.
        seq: u32,
        /// The control law.
        controller: ControllerKind,
        /// The joint filter.
        filter: ControlFilter,
        /// The link watchdog's timeout, ms.
        link_timeout_ms: u16,
    },
    /// The answer to [`Request::Control`].
    Control {
        /// The request's sequence number.
        seq: u32,
        /// The motor torques commanded, N·m: the safe state's (both motors at r_m·fT_hold) once `safe` is set.
        torque_nm: [f32; 2],
        /// The estimate of this frame's sensors (the f32 estimate [`Reply::Estimate`] would give); NaN when the
        /// inputs gave none (a non-finite value, an overflow).
        joint_angle_rad: f32,
        /// Whether the estimate extrapolates.
        extrapolating: bool,
        /// Why the controller is in its safe state, if it is (latched until the next [`Request::ControlStart`]).
        safe: Option<SafeReason>,
    },
}

/// What the fixed-rate control task has done since boot ([`Reply::TaskStats`]). Its durations are SysTick ticks
/// from the task's first instruction to its last (the interrupt's entry and exit, 12 + 10 cycles on a Cortex-M4,
/// come on top), converted to instructions with the calibration under QEMU `-icount`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TaskStats {
    /// The request's sequence number.
    pub seq: u32,
    /// The task's period (µs).
    pub period_us: u32,
    /// How many times it ran.
    pub runs: u32,
    /// How many of those runs took a sensor frame (filter, estimate, reply).
    pub frames: u32,
    /// Sensor frames refused because the task's queue was full.
    pub dropped_frames: u32,
    /// The longest run, in SysTick ticks.
    pub worst_ticks: u32,
    /// The longest run that took no frame (the task's floor), in SysTick ticks.
    pub idle_worst_ticks: u32,
    /// SysTick ticks over the calibration loop.
    pub calibration_ticks: u32,
    /// Instructions in the calibration loop.
    pub calibration_instructions: u32,
    /// How many runs stepped the controller ([`Request::Control`] frames).
    pub control_frames: u32,
    /// The motor torques the task commands now (N·m; where a board writes its PWM): the last step's, the safe
    /// state's once the controller is safe, 0 before the first step.
    pub torque_nm: [f32; 2],
    /// Why the controller is in its safe state, if it is.
    pub safe: Option<SafeReason>,
}

impl TaskStats {
    /// No run yet, for a task of period `period_us` and the profiler's calibration.
    pub const fn new(period_us: u32, calibration_ticks: u32, calibration_instructions: u32) -> TaskStats {
        TaskStats {
            seq: 0,
            period_us,
            runs: 0,
            frames: 0,
            dropped_frames: 0,
            worst_ticks: 0,
            idle_worst_ticks: 0,
            calibration_ticks,
            calibration_instructions,
            control_frames: 0,
            torque_nm: [0.0; 2],
            safe: None,
        }
    }

    /// Counts one run of `ticks`, with a sensor frame or without.
    pub fn record(&mut self, took_frame: bool, ticks: u32) {
        self.runs = self.runs.wrapping_add(1);
        if took_frame {
            self.frames = self.frames.wrapping_add(1);
            self.worst_ticks = self.worst_ticks.max(ticks);
        } else {
            self.idle_worst_ticks = self.idle_worst_ticks.max(ticks);
        }
    }

    /// The longest run in instructions (QEMU `-icount`: ticks are proportional to instructions).
    pub fn worst_instructions(&self) -> f64 {
        f64::from(self.worst_ticks) * f64::from(self.calibration_instructions)
            / f64::from(self.calibration_ticks.max(1))
    }
}

/// Where an update stands ([`Reply::Update`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum UpdateProgress {
    /// Receiving: the next chunk's offset (0 after `UpdateBegin`).
    Receiving {
        /// The offset expected next.
        next_offset: u32,
    },
    /// Committed: the firmware now serves the new model, booted from `slot` from now on.
    Committed {
        /// The slot written (0 = A, 1 = B).
        slot: u8,
        /// Its sequence number.
        sequence: u32,
    },
}

/// Measurements of the estimate path taken by the firmware ([`Request::Profile`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ProfileReport {
    /// The request's sequence number.
    pub seq: u32,
    /// The estimate (the same as [`Reply::Estimate`] would give).
    pub joint_angle_rad: f32,
    /// How many estimates ran.
    pub repetitions: u16,
    /// SysTick ticks (core clock) over all the repetitions.
    pub estimate_ticks: u32,
    /// SysTick ticks over the same measurement loop with the estimate left out (its overhead).
    pub empty_loop_ticks: u32,
    /// SysTick ticks over a calibration loop of exactly [`ProfileReport::calibration_instructions`] instructions.
    pub calibration_ticks: u32,
    /// Instructions in the calibration loop.
    pub calibration_instructions: u32,
    /// The deepest stack one estimate used below its caller, in bytes (stack painting).
    pub estimate_stack_bytes: u32,
    /// The deepest the whole firmware's stack has been since boot (blob decoding included), in bytes.
    pub peak_stack_bytes: u32,
}

impl ProfileReport {
    /// Instructions per estimate, assuming SysTick ticks are proportional to executed instructions (QEMU with
    /// `-icount shift=N`): `(estimate_ticks − empty_loop_ticks) / repetitions` converted with the calibration.
    pub fn instructions_per_estimate(&self) -> f64 {
        let net_ticks = f64::from(self.estimate_ticks) - f64::from(self.empty_loop_ticks);
        let per_tick = f64::from(self.calibration_instructions) / f64::from(self.calibration_ticks.max(1));
        net_ticks * per_tick / f64::from(self.repetitions.max(1))
    }
}

/// The state of the weight blob in flash, as the firmware found it at boot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum ModelStatus {
    /// The blob decoded and validated; the estimator is on.
    Ready {
        /// The blob's sensory-set code (`SensorySet::code`).
        sensory_set: u8,
        /// Network inputs R.
        inputs: u8,
        /// Hidden units H.
        hidden: u8,
        /// The input low-pass the network was trained behind (a version-2 blob's), or `None`.
        input_lowpass: Option<LowPassStatus>,
        /// The rollback version of a signed image, `None` for an unsigned blob.
        rollback_version: Option<u32>,
    },
    /// The blob did not decode; the estimator is off and estimate requests get [`FrameError::NoModel`].
    Invalid {
        /// Why the blob was rejected.
        error: BlobFault,
    },
}

/// The input low-pass of a model ([`ModelStatus::Ready`]; `estimator::InputLowPass`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LowPassStatus {
    /// τ (s).
    pub time_constant_s: f32,
    /// The sample period T (s) it is right for.
    pub sample_period_s: f32,
}

/// Why a request frame was refused (the firmware goes on with the next frame).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[non_exhaustive]
pub enum FrameError {
    /// The bytes between two delimiters are not valid COBS.
    BadCobs,
    /// The COBS payload is not a postcard-encoded [`Request`].
    BadEncoding,
    /// The frame is longer than [`MAX_FRAME_LEN`].
    TooLong,
    /// The request carries a different number of sensor values than the model's sensory set has.
    WrongInputCount {
        /// The model's input count R.
        expected: u8,
        /// The number of values received.
        got: u8,
    },
    /// A sensor value is NaN or infinite.
    NonFinite {
        /// Its index in the request.
        index: u8,
    },
    /// No valid model is in flash (see [`ModelStatus::Invalid`]); the estimator is off.
    NoModel,
    /// A [`Request::Profile`] with zero repetitions.
    BadRepetitions,
    /// The inputs are finite but so far outside the babbled range that the estimate overflowed.
    EstimateOverflow,
    /// An update step was refused (the current model keeps serving).
    Update(crate::update::UpdateError),
    /// The frame's CRC-32 does not match its payload: it was damaged on the link.
    BadFrameCrc,
    /// A [`Request::Profile`] whose repetitions take longer than the firmware's tick counter can measure without
    /// wrapping (SysTick's 24 bits).
    ProfileTooLong {
        /// The most repetitions of this estimate that fit (about half the counter's range).
        max_repetitions: u16,
    },
    /// A [`Request::TaskStats`] to a firmware without a control task (it estimates in its link loop).
    NoControlTask,
    /// The control task's queue of sensor frames is full (frames arrive faster than its rate): this one is dropped.
    ControlQueueFull,
    /// A [`Request::Control`] before any [`Request::ControlStart`]: the controller is not armed.
    ControlNotStarted,
    /// A [`Request::ControlStart`] the controller cannot run: an observer bandwidth out of its range or a link
    /// timeout of 0 ms.
    BadControlSettings,
}

impl core::fmt::Display for FrameError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            FrameError::BadCobs => f.write_str("frame is not valid COBS"),
            FrameError::BadEncoding => f.write_str("frame payload is not a postcard request"),
            FrameError::TooLong => write!(f, "frame longer than {MAX_FRAME_LEN} bytes"),
            FrameError::WrongInputCount { expected, got } => {
                write!(f, "expected {expected} sensor values, got {got}")
            }
            FrameError::NonFinite { index } => write!(f, "sensor value {index} is not finite"),
            FrameError::NoModel => f.write_str("no valid model in flash; the estimator is off"),
            FrameError::BadRepetitions => f.write_str("a profile needs at least one repetition"),
            FrameError::NoControlTask => {
                f.write_str("this firmware has no control task (it estimates in its link loop)")
            }
            FrameError::ControlQueueFull => f.write_str(
                "the control task's frame queue is full: sensor frames arrive faster than its rate",
            ),
            FrameError::ControlNotStarted => {
                f.write_str("a control frame before any ControlStart: the controller is not armed")
            }
            FrameError::BadControlSettings => f.write_str(
                "the controller cannot run these settings (observer bandwidth out of range, or a 0 ms link timeout)",
            ),
            FrameError::ProfileTooLong { max_repetitions } => write!(
                f,
                "the repetitions overflow the firmware's tick counter: ask for at most {max_repetitions}"
            ),
            FrameError::Update(e) => write!(f, "update refused: {e}"),
            FrameError::BadFrameCrc => f.write_str("the frame's CRC-32 does not match: damaged on the link"),
            FrameError::EstimateOverflow => {
                f.write_str("the estimate overflowed (inputs far outside the babbled range)")
            }
        }
    }
}

impl core::error::Error for FrameError {}

/// Why a message could not be encoded into a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum EncodeError {
    /// The message is longer than [`MAX_PAYLOAD_LEN`], or the output buffer is too small.
    TooLong,
}

impl core::fmt::Display for EncodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            EncodeError::TooLong => f.write_str("message does not fit in a frame"),
        }
    }
}

impl core::error::Error for EncodeError {}

/// Bytes of the CRC-32 that ends every frame's payload.
pub const FRAME_CRC_LEN: usize = 4;

/// Encodes `message` as one wire frame (COBS of the postcard bytes and their CRC-32, then the delimiter) into
/// `out`; returns the frame.
pub fn encode_frame<'a, T: Serialize>(message: &T, out: &'a mut [u8]) -> Result<&'a [u8], EncodeError> {
    let mut payload = [0u8; MAX_PAYLOAD_LEN];
    let used = postcard::to_slice(message, &mut payload[..MAX_PAYLOAD_LEN - FRAME_CRC_LEN])
        .map_err(|_| EncodeError::TooLong)?
        .len();
    let crc = estimator::crc32(&payload[..used]);
    payload[used..used + FRAME_CRC_LEN].copy_from_slice(&crc.to_le_bytes());
    let n = cobs::try_encode(&payload[..used + FRAME_CRC_LEN], out).map_err(|_| EncodeError::TooLong)?;
    *out.get_mut(n).ok_or(EncodeError::TooLong)? = DELIMITER;
    Ok(&out[..=n])
}

/// Decodes one frame (the bytes between two delimiters, the delimiter excluded) in place: COBS, then the CRC-32
/// of the payload (a frame damaged on the link is [`FrameError::BadFrameCrc`], never a different message), then
/// postcard.
pub fn decode_frame<T: serde::de::DeserializeOwned>(frame: &mut [u8]) -> Result<T, FrameError> {
    if frame.len() > MAX_ENCODED_LEN {
        return Err(FrameError::TooLong);
    }
    let len = cobs::decode_in_place(frame).map_err(|_| FrameError::BadCobs)?;
    let body_len = len.checked_sub(FRAME_CRC_LEN).ok_or(FrameError::BadFrameCrc)?;
    let (body, crc) = frame[..len].split_at(body_len);
    if estimator::crc32(body).to_le_bytes() != crc {
        return Err(FrameError::BadFrameCrc);
    }
    let (message, rest) = postcard::take_from_bytes(body).map_err(|_| FrameError::BadEncoding)?;
    if rest.is_empty() {
        Ok(message)
    } else {
        Err(FrameError::BadEncoding)
    }
}

/// Checks a request's sensor values against the model's input count: the count first, then finiteness.
pub fn validate_sensors(sensors: &[f32], expected_inputs: usize) -> Result<(), FrameError> {
    if sensors.len() != expected_inputs {
        return Err(FrameError::WrongInputCount {
            expected: expected_inputs.min(u8::MAX as usize) as u8,
            got: sensors.len().min(u8::MAX as usize) as u8,
        });
    }
    match sensors.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(FrameError::NonFinite { index: index as u8 }),
        None => Ok(()),
    }
}

/// What [`FrameAccumulator::push`] found.
#[derive(Debug, PartialEq, Eq)]
pub enum Pushed<'a> {
    /// The byte was stored; the frame is not complete.
    Pending,
    /// A delimiter ended a frame; here are its bytes (delimiter excluded, still COBS-encoded).
    Frame(&'a mut [u8]),
    /// A delimiter ended a frame that overflowed the buffer (its bytes are lost).
    Overflow,
}

/// Collects bytes from the link into frames of at most `N` bytes (delimiter excluded).
#[derive(Debug)]
pub struct FrameAccumulator<const N: usize> {
    buffer: [u8; N],
    len: usize,
    overflowed: bool,
}

impl<const N: usize> Default for FrameAccumulator<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> FrameAccumulator<N> {
    /// An empty accumulator.
    pub const fn new() -> Self {
        Self {
            buffer: [0; N],
            len: 0,
            overflowed: false,
        }
    }

    /// Feeds one byte. Empty frames (two delimiters in a row) are skipped.
    pub fn push(&mut self, byte: u8) -> Pushed<'_> {
        if byte == DELIMITER {
            let len = core::mem::take(&mut self.len);
            if core::mem::take(&mut self.overflowed) {
                return Pushed::Overflow;
            }
            if len == 0 {
                return Pushed::Pending;
            }
            return Pushed::Frame(&mut self.buffer[..len]);
        }
        if self.len < N {
            self.buffer[self.len] = byte;
            self.len += 1;
        } else {
            self.overflowed = true;
        }
        Pushed::Pending
    }
}

#[cfg(test)]
mod tests;

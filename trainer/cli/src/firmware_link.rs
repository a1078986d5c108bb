//! A running firmware as the closed loop's estimator (`insideout closed-loop --port`): one `Estimate` request per
//! control step over its serial link, every reply checked against the host's f32 estimator on the same sample, and
//! every lost, late or refused reply counted (a lost or refused one ends the run: the controller has no estimate).
//! With a portable controller the firmware is the controller ([`FirmwareController`]): one `Control` request a
//! step, its torques checked against the host's copy of the same control loop.
//!
//! The link is the one `insideout flash-update` opens: a TCP address (`HOST:PORT`, e.g. QEMU's
//! `-serial tcp::PORT,server=on,wait=off,nodelay=on`) or a serial device path.

use std::fmt;
use std::io::{Read, Write};
use std::path::Path;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use firmware_example::protocol::{self, FrameAccumulator, ModelStatus, Pushed, MAX_FRAME_LEN};
use firmware_example::{FrameError, Reply, Request};
use host_sim::JointAngleEstimator;
use trainer::closed_loop::ModelEstimator;
use trainer::HostModel;

/// The replies arriving on a link, decoded on a thread of their own.
pub type Replies = mpsc::Receiver<Result<Reply, FrameError>>;

/// Decodes the frames read from `reader` into replies, on a thread of its own, until the link closes.
pub fn spawn_replies(reader: impl Read + Send + 'static) -> Replies {
    let (sender, replies) = mpsc::channel();
    std::thread::spawn(move || {
        let mut reader = reader;
        let mut accumulator = FrameAccumulator::<MAX_FRAME_LEN>::new();
        let mut buffer = [0u8; 256];
        while let Ok(n) = reader.read(&mut buffer) {
            if n == 0 {
                break;
            }
            for &byte in &buffer[..n] {
                let reply = match accumulator.push(byte) {
                    Pushed::Pending => continue,
                    Pushed::Frame(frame) => protocol::decode_frame::<Reply>(frame),
                    Pushed::Overflow => Err(FrameError::TooLong),
                };
                if sender.send(reply).is_err() {
                    return;
                }
            }
        }
    });
    replies
}

/// Encodes `request` into one frame and writes it to the link.
fn send(writer: &mut impl Write, request: &Request) -> std::io::Result<()> {
    let mut frame = [0u8; MAX_FRAME_LEN];
    let bytes = protocol::encode_frame(request, &mut frame).expect("every request fits a frame");
    writer.write_all(bytes)?;
    writer.flush()
}

/// The next well-formed reply before `deadline` (a corrupt frame is skipped), or why there is none.
fn next_reply(replies: &Replies, deadline: Instant) -> Result<Reply, &'static str> {
    loop {
        match replies.recv_timeout(deadline.saturating_duration_since(Instant::now())) {
            Ok(Ok(reply)) => return Ok(reply),
            Ok(Err(_)) => continue,
            Err(mpsc::RecvTimeoutError::Timeout) => return Err("no reply in time"),
            Err(mpsc::RecvTimeoutError::Disconnected) => return Err("the link closed"),
        }
    }
}

/// The two ends of a link: `port` is `HOST:PORT` (TCP, unless a file of that name exists) or a device path.
pub fn open_link(port: &str) -> std::io::Result<(Box<dyn Read + Send>, Box<dyn Write + Send>)> {
    if port.contains(':') && !Path::new(port).exists() {
        let stream = std::net::TcpStream::connect(port)?;
        stream.set_nodelay(true)?;
        Ok((Box::new(stream.try_clone()?), Box::new(stream)))
    } else {
        let device = std::fs::OpenOptions::new().read(true).write(true).open(port)?;
        Ok((Box::new(device.try_clone()?), Box::new(device)))
    }
}

/// Why a firmware cannot serve as the estimator.
#[derive(Debug)]
#[non_exhaustive]
pub enum FirmwareLinkError {
    /// Writing to the link failed.
    Link(std::io::Error),
    /// No status reply within the timeout.
    NoStatus,
    /// The firmware has no valid model.
    NoModel(String),
    /// The firmware's model is not the one given.
    OtherModel {
        /// What the firmware reports: (sensory-set code, inputs, hidden units).
        firmware: (u8, u8, u8),
        /// What the blob has.
        blob: (u8, u8, u8),
    },
    /// The firmware did not arm its controller (`ControlStart` refused or unanswered).
    NotArmed(String),
    /// The firmware evaluates tanh with another kernel than this host's estimator, so their bits would differ.
    OtherTanh {
        /// The firmware's kernel.
        firmware: firmware_example::TanhKernel,
        /// This host's.
        host: firmware_example::TanhKernel,
    },
}

impl fmt::Display for FirmwareLinkError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FirmwareLinkError::Link(e) => write!(f, "the firmware link failed: {e}"),
            FirmwareLinkError::NoStatus => f.write_str("the firmware did not answer a status request"),
            FirmwareLinkError::NotArmed(why) => write!(f, "the firmware did not arm its controller: {why}"),
            FirmwareLinkError::NoModel(why) => write!(f, "the firmware has no valid model: {why}"),
            FirmwareLinkError::OtherModel { firmware, blob } => write!(
                f,
                "the firmware runs another model (set code {}, {}-{}-1) than --model (set code {}, {}-{}-1): \
                 flash it with `insideout flash-update`",
                firmware.0, firmware.1, firmware.2, blob.0, blob.1, blob.2
            ),
            FirmwareLinkError::OtherTanh { firmware, host } => write!(
                f,
                "the firmware evaluates tanh with `{}` and this insideout with `{}`, so their estimates would \
                 differ in the last bits: the firmware predates the one activation of every build (issue #29); \
                 flash a firmware built from this version",
                firmware.name(),
                host.name(),
            ),
        }
    }
}

impl std::error::Error for FirmwareLinkError {}

/// What happened to the requests of a run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LinkStats {
    /// Requests sent.
    pub requests: usize,
    /// Answered with their estimate.
    pub answered: usize,
    /// Not answered within the timeout (the run ends there).
    pub lost: usize,
    /// Replies to earlier requests that arrived after their timeout (skipped, counted).
    pub late: usize,
    /// Refused by the firmware (the run ends there).
    pub refused: usize,
    /// Answers whose estimate differs from the host's f32 estimator's.
    pub differing: usize,
    /// The first of them: (request number from 0, firmware's estimate, host's estimate), rad.
    pub first_difference: Option<(usize, f32, f32)>,
    /// Answers flagged as extrapolating.
    pub extrapolating: usize,
    /// Why the last request got no estimate, if one did not.
    pub failure: Option<String>,
}

/// The firmware behind a link as a [`JointAngleEstimator`].
pub struct FirmwareEstimator<'a, W: Write> {
    writer: W,
    replies: Replies,
    timeout: Duration,
    seq: u32,
    columns: Vec<usize>,
    host: ModelEstimator<'a>,
    model: &'a HostModel,
    /// The requests so far.
    pub stats: LinkStats,
}

impl<'a, W: Write> FirmwareEstimator<'a, W> {
    /// The firmware behind `writer` and `replies`, to estimate as `model` does (nothing is sent yet: see
    /// [`FirmwareEstimator::check`]).
    pub fn new(writer: W, replies: Replies, model: &'a HostModel, timeout: Duration) -> Self {
        FirmwareEstimator {
            writer,
            replies,
            timeout,
            // A first sequence number unlike an earlier session's, so that their late replies are not ours.
            seq: std::process::id().rotate_left(16) ^ 0x0c10_5ed0,
            columns: model.sensory_set.signals().iter().map(|s| s.index()).collect(),
            host: ModelEstimator::new(model),
            stats: LinkStats::default(),
            model,
        }
    }

    /// Checks that the firmware serves the model (its status: set, inputs, hidden units) and restarts its input
    /// filter, so that its stream starts with the run as the host estimator's does.
    pub fn check(&mut self) -> Result<(), FirmwareLinkError> {
        self.seq = self.seq.wrapping_add(1);
        let seq = self.seq;
        send(&mut self.writer, &Request::ResetInputFilter { seq }).map_err(FirmwareLinkError::Link)?;
        let deadline = Instant::now() + self.timeout;
        let (status, build) = loop {
            match next_reply(&self.replies, deadline) {
                Ok(Reply::Status {
                    seq: Some(s),
                    model,
                    build,
                }) if s == seq => break (model, build),
                Ok(_) => continue,
                Err(_) => return Err(FirmwareLinkError::NoStatus),
            }
        };
        let blob = (
            self.model.sensory_set.code(),
            self.model.network.inputs() as u8,
            self.model.network.hidden() as u8,
        );
        let host_tanh = firmware_example::TanhKernel::BUILT;
        if build.tanh != host_tanh {
            return Err(FirmwareLinkError::OtherTanh {
                firmware: build.tanh,
                host: host_tanh,
            });
        }
        match status {
            ModelStatus::Ready {
                sensory_set,
                inputs,
                hidden,
                ..
            } if (sensory_set, inputs, hidden) == blob => Ok(()),
            ModelStatus::Ready {
                sensory_set,
                inputs,
                hidden,
                ..
            } => Err(FirmwareLinkError::OtherModel {
                firmware: (sensory_set, inputs, hidden),
                blob,
            }),
            ModelStatus::Invalid { error } => Err(FirmwareLinkError::NoModel(format!("{error:?}"))),
        }
    }

    /// The link's replies, for another estimator on the same link (one reader only may read a link).
    pub fn into_replies(self) -> Replies {
        self.replies
    }

    /// The link's two ends, for a [`FirmwareController`] on the same link.
    pub fn into_link(self) -> (W, Replies) {
        (self.writer, self.replies)
    }
}

/// The firmware behind a link as the closed loop's controller (`insideout closed-loop --port --controller NAME`):
/// armed by `ControlStart`, one `Control` request a step with the set's raw sensors and the reference, its torques
/// driving the simulated plant; beside it the host runs the same `insideout_control::ControlLoop<f32>` on the host's
/// f32 estimate of the same sample, and every reply's torques are compared with it bit for bit.
pub struct FirmwareController<'a, W: Write> {
    writer: W,
    replies: Replies,
    timeout: Duration,
    seq: u32,
    set: estimator::SensorySet,
    columns: Vec<usize>,
    host_estimator: ModelEstimator<'a>,
    host: host_sim::control::ControlLoop<f32>,
    /// The requests so far (`differing`, `first_difference`: the torques, motor 1 in the latter).
    pub stats: LinkStats,
}

/// The firmware's joint filter for a host feedback's.
pub fn control_filter(filter: host_sim::JointStateFilter) -> firmware_example::protocol::ControlFilter {
    use firmware_example::protocol::ControlFilter;
    match filter {
        host_sim::JointStateFilter::Predictor => ControlFilter::Predictor,
        host_sim::JointStateFilter::Observer { bandwidth_hz } => ControlFilter::Observer {
            bandwidth_hz: bandwidth_hz as f32,
        },
    }
}

impl<'a, W: Write> FirmwareController<'a, W> {
    /// Arms the firmware behind a checked link ([`FirmwareEstimator::check`], then [`FirmwareEstimator::into_link`])
    /// with `kind` on `filter` (the firmware's controller runs on the paper's plant, and so does the host's copy)
    /// and its link watchdog at `link_timeout_ms` (`firmware_example::control::LINK_TIMEOUT_MS` on a real link),
    /// and waits for its confirmation.
    pub fn start(
        (writer, replies): (W, Replies),
        model: &'a HostModel,
        kind: host_sim::control::ControllerKind,
        filter: host_sim::JointStateFilter,
        link_timeout_ms: u16,
        timeout: Duration,
    ) -> Result<Self, FirmwareLinkError> {
        let joint_filter = host_sim::closed_loop::joint_filter(filter, 0);
        let host = host_sim::control::ControlLoop::new(
            host_sim::control::PAPER_PLANT.to::<f32>(),
            host_sim::control::ControlSettings::recommended(kind).to::<f32>(),
            joint_filter,
            host_sim::control::JointState::default(),
        )
        .map_err(|e| FirmwareLinkError::NotArmed(e.to_string()))?;
        let mut controller = FirmwareController {
            writer,
            replies,
            timeout,
            seq: std::process::id().rotate_left(8) ^ 0x5e1f_c0de,
            set: model.sensory_set,
            columns: model.sensory_set.signals().iter().map(|s| s.index()).collect(),
            host_estimator: ModelEstimator::new(model),
            host,
            stats: LinkStats::default(),
        };
        controller.seq = controller.seq.wrapping_add(1);
        let seq = controller.seq;
        let request = Request::ControlStart {
            seq,
            controller: kind,
            filter: control_filter(filter),
            link_timeout_ms,
        };
        send(&mut controller.writer, &request).map_err(FirmwareLinkError::Link)?;
        let deadline = Instant::now() + timeout;
        loop {
            match next_reply(&controller.replies, deadline) {
                Ok(Reply::ControlStarted { seq: s, .. }) if s == seq => return Ok(controller),
                Ok(Reply::Error { seq: Some(s), error }) if s == seq => {
                    return Err(FirmwareLinkError::NotArmed(error.to_string()))
                }
                Ok(_) => continue,
                Err(_) => {
                    return Err(FirmwareLinkError::NotArmed(format!(
                        "no answer to ControlStart within {timeout:?} (a firmware of protocol 3 or later?)"
                    )))
                }
            }
        }
    }

    /// The host's step on the same sample, as the firmware makes it.
    fn host_step(
        &mut self,
        signals: &[f64; 12],
        reference: &host_sim::control::Reference<f32>,
    ) -> host_sim::control::ControlOutput<f32> {
        let estimate = self.host_estimator.estimate(signals);
        let raw: Vec<f32> = self.columns.iter().map(|&c| signals[c] as f32).collect();
        let at = |signal: estimator::Signal| {
            let i = self.set.signals().iter().position(|&s| s == signal);
            i.map(|i| raw[i])
        };
        let motors = host_sim::control::MotorReadings {
            angle_rad: [
                at(estimator::Signal::Motor1Angle).unwrap_or(f32::NAN),
                at(estimator::Signal::Motor2Angle).unwrap_or(f32::NAN),
            ],
            velocity_rad_per_s: [
                at(estimator::Signal::Motor1Velocity).unwrap_or(f32::NAN),
                at(estimator::Signal::Motor2Velocity).unwrap_or(f32::NAN),
            ],
        };
        let tension_n = match (
            at(estimator::Signal::Tendon1Tension),
            at(estimator::Signal::Tendon2Tension),
        ) {
            (Some(t1), Some(t2)) => Some([t1, t2]),
            _ => None,
        };
        let estimate = estimator::Estimate {
            joint_angle_rad: estimate.map_or(f32::NAN, |(angle, _)| angle as f32),
            extrapolating: estimate.is_some_and(|(_, flag)| flag),
        };
        self.host.step(&host_sim::control::ControlInput {
            joint: host_sim::control::JointInput::Estimate(Some(estimate)),
            motors,
            tension_n,
            reference: *reference,
        })
    }
}

impl<W: Write> host_sim::RemoteController for FirmwareController<'_, W> {
    fn step(
        &mut self,
        signals: &[f64; 12],
        reference: &host_sim::control::Reference<f32>,
    ) -> Result<(host_sim::control::ControlOutput<f32>, f64), String> {
        let host = self.host_step(signals, reference);
        let n = self.stats.requests;
        self.stats.requests += 1;
        self.seq = self.seq.wrapping_add(1);
        let seq = self.seq;
        let sensors: heapless::Vec<f32, { estimator::SensorySet::MAX_INPUTS }> =
            self.columns.iter().map(|&c| signals[c] as f32).collect();
        let [a0, a1, a2, a3, a4] = reference.angle_rad;
        let [s0, s1, s2] = reference.stiffness_nm_per_rad;
        let request = Request::Control {
            seq,
            sensors,
            reference: [a0, a1, a2, a3, a4, s0, s1, s2],
        };
        if let Err(e) = send(&mut self.writer, &request) {
            return Err(format!("request {n}: the link failed: {e}"));
        }
        let deadline = Instant::now() + self.timeout;
        loop {
            match next_reply(&self.replies, deadline) {
                Ok(Reply::Control {
                    seq: s,
                    torque_nm,
                    joint_angle_rad,
                    extrapolating,
                    safe,
                }) if s == seq => {
                    self.stats.answered += 1;
                    self.stats.extrapolating += usize::from(extrapolating);
                    if torque_nm.map(f32::to_bits) != host.torque_nm.map(f32::to_bits) {
                        self.stats.differing += 1;
                        if self.stats.first_difference.is_none() {
                            self.stats.first_difference = Some((n, torque_nm[0], host.torque_nm[0]));
                        }
                    }
                    // The reply carries the estimate, not the joint filter's state: the fed-back state recorded is
                    // the host copy's (the firmware's own while the torques agree).
                    let output = host_sim::control::ControlOutput {
                        torque_nm,
                        joint: host.joint,
                        safe,
                    };
                    return Ok((output, f64::from(joint_angle_rad)));
                }
                Ok(Reply::Error { seq: Some(s), error }) if s == seq => {
                    self.stats.refused += 1;
                    return Err(format!("request {n}: the firmware refused it: {error}"));
                }
                Ok(Reply::Control { .. } | Reply::Error { .. }) => self.stats.late += 1,
                Ok(_) => {}
                Err(why) => {
                    self.stats.lost += 1;
                    return Err(format!("request {n}: {why} (within {:?})", self.timeout));
                }
            }
        }
    }

    fn extrapolation_counts(&self) -> (usize, usize) {
        (self.stats.extrapolating, self.stats.answered)
    }
}

impl<W: Write> JointAngleEstimator for FirmwareEstimator<'_, W> {
    fn estimate_rad(&mut self, signals: &[f64; 12]) -> Option<f64> {
        let host = self.host.estimate_rad(signals);
        let n = self.stats.requests;
        self.stats.requests += 1;
        self.seq = self.seq.wrapping_add(1);
        let seq = self.seq;
        let sensors: heapless::Vec<f32, { estimator::SensorySet::MAX_INPUTS }> =
            self.columns.iter().map(|&c| signals[c] as f32).collect();
        if let Err(e) = send(&mut self.writer, &Request::Estimate { seq, sensors }) {
            self.stats.failure = Some(format!("request {n}: the link failed: {e}"));
            return None;
        }
        let deadline = Instant::now() + self.timeout;
        loop {
            match next_reply(&self.replies, deadline) {
                Ok(Reply::Estimate {
                    seq: s,
                    joint_angle_rad,
                    extrapolating,
                }) if s == seq => {
                    self.stats.answered += 1;
                    self.stats.extrapolating += usize::from(extrapolating);
                    let host = host.map(|h| h as f32);
                    if host.map(f32::to_bits) != Some(joint_angle_rad.to_bits()) {
                        self.stats.differing += 1;
                        if self.stats.first_difference.is_none() {
                            self.stats.first_difference =
                                Some((n, joint_angle_rad, host.unwrap_or(f32::NAN)));
                        }
                    }
                    return Some(f64::from(joint_angle_rad));
                }
                Ok(Reply::Error { seq: Some(s), error }) if s == seq => {
                    self.stats.refused += 1;
                    self.stats.failure = Some(format!("request {n}: the firmware refused it: {error}"));
                    return None;
                }
                Ok(Reply::Estimate { .. } | Reply::Error { .. }) => self.stats.late += 1,
                // A status: not an answer to this request.
                Ok(_) => {}
                Err(why) => {
                    self.stats.lost += 1;
                    self.stats.failure = Some(format!("request {n}: {why} (within {:?})", self.timeout));
                    return None;
                }
            }
        }
    }

    fn extrapolation_counts(&self) -> (usize, usize) {
        (self.stats.extrapolating, self.stats.answered)
    }
}

//! `insideout flash-update`: new weights into a running firmware over its serial link (the update requests of
//! `firmware_example::update`: begin, chunks, commit; one request in flight, every reply checked).
//!
//! The link is a TCP address (`HOST:PORT`: QEMU's `-serial tcp::PORT,server=on,wait=off,nodelay=on`, or a
//! serial-to-TCP bridge) or a serial device path opened as a file (set its baud rate and raw mode first, e.g.
//! `stty -F /dev/ttyACM0 115200 raw -echo`). Without `nodelay=on` QEMU holds each short reply back (Nagle's
//! algorithm against delayed acknowledgements), about 40 ms a request.

use std::fmt;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use firmware_example::client::{check_reply, requests, Step};
use firmware_example::protocol::{self, MAX_FRAME_LEN};
use firmware_example::update::MAX_BLOB_LEN;
use firmware_example::{FirmwareBuild, FrameError, ModelStatus, Reply, Request};

/// Lost replies tolerated per request before giving up (a chunk or a begin is safe to send again).
const RETRIES: usize = 3;

/// Why an update did not go through. In every case the firmware keeps serving its old model, except where
/// [`FlashUpdateError::CommitUnconfirmed`] says it may have switched.
#[derive(Debug)]
#[non_exhaustive]
pub enum FlashUpdateError {
    /// The file cannot be read.
    ReadBlob {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The file is no weight blob this firmware can take (checked before anything is sent).
    BadBlob {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// The link cannot be opened.
    Open {
        /// The port given.
        port: String,
        /// Why.
        source: std::io::Error,
    },
    /// Writing to the link failed.
    Link(std::io::Error),
    /// No reply to a request, even after retries.
    NoReply {
        /// The request.
        request: String,
        /// Attempts made.
        attempts: usize,
    },
    /// The firmware refused a request.
    Refused {
        /// The request.
        request: String,
        /// The firmware's reason.
        error: FrameError,
    },
    /// The commit's reply was lost: the firmware may run the new model or the old one (ask it with a status).
    CommitUnconfirmed,
    /// The firmware is built for another network than the blob's (checked before anything is written).
    WrongFirmware {
        /// The file.
        path: PathBuf,
        /// What does not fit.
        reason: String,
    },
}

impl fmt::Display for FlashUpdateError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FlashUpdateError::ReadBlob { path, source } => write!(f, "cannot read {}: {source}", path.display()),
            FlashUpdateError::BadBlob { path, reason } => {
                write!(f, "{} is not a weight blob the firmware can take: {reason}", path.display())
            }
            FlashUpdateError::Open { port, source } => write!(f, "cannot open the link {port}: {source}"),
            FlashUpdateError::Link(e) => write!(f, "the link failed: {e}"),
            FlashUpdateError::NoReply { request, attempts } => write!(
                f,
                "no reply to {request} after {attempts} attempts; the firmware keeps its old model"
            ),
            FlashUpdateError::Refused { request, error } => write!(
                f,
                "the firmware refused {request}: {error}; it keeps its old model"
            ),
            FlashUpdateError::WrongFirmware { path, reason } => write!(
                f,
                "{} does not fit this firmware: {reason}; nothing was written, the firmware keeps its model",
                path.display()
            ),
            FlashUpdateError::CommitUnconfirmed => f.write_str(
                "the commit's reply was lost: the firmware runs either the new or the old model (both are whole); \
                 ask it with a status request",
            ),
        }
    }
}

impl std::error::Error for FlashUpdateError {}

/// A finished update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateOutcome {
    /// The slot written (0 = A, 1 = B).
    pub slot: u8,
    /// Its sequence number.
    pub sequence: u32,
    /// Requests sent, retries included.
    pub requests_sent: usize,
    /// Replies that did not come in time (each request then sent again).
    pub lost_replies: usize,
    /// Wall time (s).
    pub seconds: f64,
    /// What the firmware is built as (its status before the update).
    pub build: FirmwareBuild,
    /// The model it ran before.
    pub before: ModelStatus,
    /// The model it runs now (its status after the commit), `None` if that status request went unanswered.
    pub after: Option<ModelStatus>,
}

/// A model status in words: `bio-inspired set, 6-15-1, input low-pass τ 2 ms at 1 ms`.
pub fn describe_model(status: &ModelStatus) -> String {
    match status {
        ModelStatus::Ready {
            sensory_set,
            inputs,
            hidden,
            input_lowpass,
            rollback_version,
        } => {
            let set = estimator::SensorySet::from_code(*sensory_set).map_or_else(
                || format!("set code {sensory_set}"),
                |s| format!("{} set", s.cli_name()),
            );
            let filter = match input_lowpass {
                Some(lp) => format!(
                    "input low-pass τ {} ms at {} ms",
                    lp.time_constant_s * 1e3,
                    lp.sample_period_s * 1e3
                ),
                None => "no input filter".to_string(),
            };
            let signed = match rollback_version {
                Some(version) => format!(", signed, rollback version {version}"),
                None => String::new(),
            };
            format!("{set}, {inputs}-{hidden}-1, {filter}{signed}")
        }
        ModelStatus::Invalid { error } => format!("no valid model ({error})"),
    }
}

/// Whether the firmware built as `build` can take the network of `blob` (its sensory set and size).
fn fits(build: &FirmwareBuild, blob: &[u8]) -> Result<(), String> {
    let header = estimator::inspect(blob).map_err(|e| e.to_string())?;
    if build.trusted_keys > 0 && header.signature.is_none() {
        return Err(format!(
            "the firmware accepts images signed by its {} trusted key(s) only, and this one is unsigned: sign it \
             with `insideout sign --key KEY.pem FILE`",
            build.trusted_keys
        ));
    }
    let set = header.sensory_set;
    if set.code() != build.sensory_set {
        let reads = estimator::SensorySet::from_code(build.sensory_set).map_or_else(
            || format!("set code {}", build.sensory_set),
            |s| s.cli_name().to_string(),
        );
        return Err(format!(
            "the firmware ({} board) reads the {reads} set, the network was trained on the {} set; train for \
             the firmware's set or build the firmware with its `set-…` feature",
            build.board.name(),
            set.cli_name()
        ));
    }
    if header.hidden > usize::from(build.max_hidden) {
        return Err(format!(
            "{} hidden units, the firmware holds at most {}",
            header.hidden, build.max_hidden
        ));
    }
    Ok(())
}

/// Reads and checks a blob file for an update.
pub fn read_blob(path: &Path) -> Result<Vec<u8>, FlashUpdateError> {
    let blob = std::fs::read(path).map_err(|source| FlashUpdateError::ReadBlob {
        path: path.to_path_buf(),
        source,
    })?;
    let bad = |reason: String| FlashUpdateError::BadBlob {
        path: path.to_path_buf(),
        reason,
    };
    if blob.len() > MAX_BLOB_LEN as usize {
        return Err(bad(format!("{} bytes, a slot takes {MAX_BLOB_LEN}", blob.len())));
    }
    estimator::decode::<{ firmware_example::protocol::MAX_INPUTS }, { firmware_example::MAX_HIDDEN }>(&blob)
        .map_err(|e| bad(e.to_string()))?;
    Ok(blob)
}

fn describe(request: &Request) -> String {
    match request {
        Request::UpdateBegin { length, .. } => format!("the update's begin ({length} bytes)"),
        Request::UpdateChunk { offset, data, .. } => format!("the chunk at {offset} ({} bytes)", data.len()),
        Request::UpdateCommit { .. } => "the commit".to_string(),
        other => format!("{other:?}"),
    }
}

/// Asks for the firmware's status (up to [`RETRIES`] more times if a reply is lost).
fn status(
    replies: &mpsc::Receiver<Result<Reply, FrameError>>,
    writer: &mut impl Write,
    seq: u32,
    timeout: Duration,
) -> Result<(ModelStatus, FirmwareBuild), FlashUpdateError> {
    let mut frame = [0u8; MAX_FRAME_LEN];
    let bytes =
        protocol::encode_frame(&Request::Status { seq }, &mut frame).expect("a status request fits a frame");
    for _ in 0..=RETRIES {
        writer.write_all(bytes).map_err(FlashUpdateError::Link)?;
        writer.flush().map_err(FlashUpdateError::Link)?;
        let deadline = Instant::now() + timeout;
        loop {
            match replies.recv_timeout(deadline.saturating_duration_since(Instant::now())) {
                Ok(Ok(Reply::Status {
                    seq: Some(s),
                    model,
                    build,
                })) if s == seq => return Ok((model, build)),
                Ok(_) => continue,
                Err(mpsc::RecvTimeoutError::Timeout) => break,
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    return Err(FlashUpdateError::Link(std::io::Error::new(
                        std::io::ErrorKind::UnexpectedEof,
                        "the link closed",
                    )))
                }
            }
        }
    }
    Err(FlashUpdateError::NoReply {
        request: "a status request".to_string(),
        attempts: RETRIES + 1,
    })
}

/// Runs an update of `blob` over a link: replies are read from `reader` (on a thread of its own), requests written
/// to `writer`; `timeout` per reply; `on_step(done, total)` after each accepted request. The firmware's status is
/// asked first (a blob for another sensory set than it reads, or larger than it holds, is refused before anything is
/// written) and again after the commit. `path` names the blob in errors.
pub fn update_over(
    reader: impl Read + Send + 'static,
    writer: &mut impl Write,
    blob: &[u8],
    path: &Path,
    timeout: Duration,
    on_step: &mut dyn FnMut(usize, usize),
) -> Result<UpdateOutcome, FlashUpdateError> {
    let started = Instant::now();
    let replies = crate::firmware_link::spawn_replies(reader);
    // A random first sequence number, so that replies to an earlier session's requests are never mistaken for ours.
    let first_seq = (started.elapsed().as_nanos() as u32) ^ std::process::id().rotate_left(16) ^ 0x5eed_0000;
    let (before, build) = status(&replies, writer, first_seq.wrapping_sub(1), timeout)?;
    fits(&build, blob).map_err(|reason| FlashUpdateError::WrongFirmware {
        path: path.to_path_buf(),
        reason,
    })?;
    let total = requests(blob, first_seq).count();
    let (mut sent, mut lost) = (0, 0);
    for (k, request) in requests(blob, first_seq).enumerate() {
        let is_commit = matches!(request, Request::UpdateCommit { .. });
        let mut frame = [0u8; MAX_FRAME_LEN];
        let bytes = protocol::encode_frame(&request, &mut frame).expect("update requests fit a frame");
        let mut attempts = 0;
        let step = 'request: loop {
            attempts += 1;
            writer.write_all(bytes).map_err(FlashUpdateError::Link)?;
            writer.flush().map_err(FlashUpdateError::Link)?;
            sent += 1;
            let deadline = Instant::now() + timeout;
            loop {
                let left = deadline.saturating_duration_since(Instant::now());
                match replies.recv_timeout(left) {
                    Ok(Ok(reply)) => match check_reply(&request, &reply) {
                        Step::Other => continue,
                        step => break 'request step,
                    },
                    // A corrupt frame: not ours to judge; wait for the real reply or the timeout.
                    Ok(Err(_)) => continue,
                    Err(mpsc::RecvTimeoutError::Timeout) => break,
                    Err(mpsc::RecvTimeoutError::Disconnected) => {
                        return Err(FlashUpdateError::Link(std::io::Error::new(
                            std::io::ErrorKind::UnexpectedEof,
                            "the link closed",
                        )))
                    }
                }
            }
            lost += 1;
            if is_commit {
                return Err(FlashUpdateError::CommitUnconfirmed);
            }
            if attempts > RETRIES {
                return Err(FlashUpdateError::NoReply {
                    request: describe(&request),
                    attempts,
                });
            }
        };
        match step {
            Step::Accepted => on_step(k + 1, total),
            Step::Committed { slot, sequence } => {
                on_step(k + 1, total);
                let after_seq = first_seq.wrapping_add(total as u32);
                let after = status(&replies, writer, after_seq, timeout)
                    .ok()
                    .map(|(model, _)| model);
                return Ok(UpdateOutcome {
                    slot,
                    sequence,
                    requests_sent: sent,
                    lost_replies: lost,
                    seconds: started.elapsed().as_secs_f64(),
                    build,
                    before,
                    after,
                });
            }
            Step::Refused(error) => {
                return Err(FlashUpdateError::Refused {
                    request: describe(&request),
                    error,
                })
            }
            Step::Other => unreachable!("waited past other frames"),
        }
    }
    Err(FlashUpdateError::CommitUnconfirmed)
}

/// Opens `port` (`HOST:PORT` over TCP, else a device path) and updates with the blob at `file`.
pub fn flash_update(
    port: &str,
    file: &Path,
    timeout: Duration,
    on_step: &mut dyn FnMut(usize, usize),
) -> Result<UpdateOutcome, FlashUpdateError> {
    let blob = read_blob(file)?;
    let open_error = |source| FlashUpdateError::Open {
        port: port.to_string(),
        source,
    };
    let (reader, mut writer) = crate::firmware_link::open_link(port).map_err(open_error)?;
    update_over(reader, &mut writer, &blob, file, timeout, on_step)
}

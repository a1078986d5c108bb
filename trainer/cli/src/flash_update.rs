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
use firmware_example::{FrameError, Request};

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

/// Runs an update of `blob` over a link: replies are read from `reader` (on a thread of its own), requests written
/// to `writer`; `timeout` per reply; `on_step(done, total)` after each accepted request.
pub fn update_over(
    reader: impl Read + Send + 'static,
    writer: &mut impl Write,
    blob: &[u8],
    timeout: Duration,
    on_step: &mut dyn FnMut(usize, usize),
) -> Result<UpdateOutcome, FlashUpdateError> {
    let started = Instant::now();
    let replies = crate::firmware_link::spawn_replies(reader);
    // A random first sequence number, so that replies to an earlier session's requests are never mistaken for ours.
    let first_seq = (started.elapsed().as_nanos() as u32) ^ std::process::id().rotate_left(16) ^ 0x5eed_0000;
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
                return Ok(UpdateOutcome {
                    slot,
                    sequence,
                    requests_sent: sent,
                    lost_replies: lost,
                    seconds: started.elapsed().as_secs_f64(),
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
    update_over(reader, &mut writer, &blob, timeout, on_step)
}

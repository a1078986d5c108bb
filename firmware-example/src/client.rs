//! The host's half of a weight update: the requests of a whole update and what each reply says (used by
//! `insideout flash-update` and the HIL harness).

use crate::protocol::{FrameError, Reply, Request, UpdateProgress};
use crate::update::CHUNK_LEN;

/// The requests of a whole update of `blob` (`UpdateBegin`, the chunks in order, `UpdateCommit`), numbered from
/// `first_seq`: what a host sends, one at a time, checking each reply with [`check_reply`].
pub fn requests(blob: &[u8], first_seq: u32) -> impl Iterator<Item = Request> + '_ {
    let begin = Request::UpdateBegin {
        seq: first_seq,
        length: blob.len() as u32,
        crc32: estimator::crc32(blob),
    };
    let chunk_count = blob.len().div_ceil(CHUNK_LEN);
    let chunks = blob
        .chunks(CHUNK_LEN)
        .enumerate()
        .map(move |(k, data)| Request::UpdateChunk {
            seq: first_seq.wrapping_add(1 + k as u32),
            offset: (k * CHUNK_LEN) as u32,
            data: heapless::Vec::from_slice(data).unwrap_or_default(),
        });
    let commit = Request::UpdateCommit {
        seq: first_seq.wrapping_add(1 + chunk_count as u32),
    };
    core::iter::once(begin)
        .chain(chunks)
        .chain(core::iter::once(commit))
}

/// What the reply to one update request says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Step {
    /// Accepted; send the next request.
    Accepted,
    /// The commit went through: the firmware serves the new model, from `slot` with `sequence`.
    Committed {
        /// The slot written.
        slot: u8,
        /// Its sequence number.
        sequence: u32,
    },
    /// The firmware refused the request (the old model keeps serving).
    Refused(FrameError),
    /// Not the reply to this request (another sequence number or kind): a stale or unsolicited frame; wait on.
    Other,
}

/// Classifies `reply` as the answer to the update request `request`.
pub fn check_reply(request: &Request, reply: &Reply) -> Step {
    let (seq, expected_next) = match request {
        Request::UpdateBegin { seq, .. } => (*seq, Some(0)),
        Request::UpdateChunk { seq, offset, data } => (*seq, Some(offset + data.len() as u32)),
        Request::UpdateCommit { seq } => (*seq, None),
        _ => return Step::Other,
    };
    match reply {
        Reply::Update {
            seq: s,
            progress: UpdateProgress::Receiving { next_offset },
        } if *s == seq && Some(*next_offset) == expected_next => Step::Accepted,
        Reply::Update {
            seq: s,
            progress: UpdateProgress::Committed { slot, sequence },
        } if *s == seq && expected_next.is_none() => Step::Committed {
            slot: *slot,
            sequence: *sequence,
        },
        Reply::Error { seq: Some(s), error } if *s == seq => Step::Refused(*error),
        _ => Step::Other,
    }
}

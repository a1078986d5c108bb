//! Link fault injection between the host and the firmware under QEMU: estimate requests whose frames are dropped,
//! have a bit flipped, are sent twice, get a byte inserted, are cut short or follow a burst of garbage, and replies
//! with a bit flipped on the way back. The firmware must never fault or hang and must resynchronise at the next
//! delimiter; the host must notice every lost or damaged reply (sequence numbers, the frames' CRC-32) and retry,
//! and every answer it accepts must be the right one, bit for bit.
//!
//! `INSIDEOUT_FAULT_FRAMES=N` sets the number of requests (default 3 000; the README's figure is from 100 000).

use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

use estimator::SensorySet;
use firmware_example::protocol::{self, FrameAccumulator, Pushed, MAX_FRAME_LEN};
use firmware_example::{Reply, Request};
use insideout_tests::fixtures;
use insideout_tests::{Firmware, HarnessError, QemuOptions, QemuSession};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Per-attempt probability of each fault kind (at most one per attempt).
const FAULT_RATE: f64 = 0.01;
/// How long the host waits for a reply before it sends the request again.
const REPLY_TIMEOUT: Duration = Duration::from_millis(40);
const MAX_ATTEMPTS: usize = 20;

#[derive(Debug, Default)]
struct Tally {
    requests: usize,
    attempts: usize,
    dropped: usize,
    bit_flips: usize,
    duplicated: usize,
    inserted: usize,
    truncated: usize,
    garbage_bursts: usize,
    reply_bit_flips: usize,
    lost_replies: usize,
    damaged_replies: usize,
    error_replies: usize,
    stale_replies: usize,
    answered: usize,
}

/// The host end: a link with its own accumulator, and reply-side fault injection.
struct Link {
    stream: TcpStream,
    accumulator: FrameAccumulator<MAX_FRAME_LEN>,
}

impl Link {
    /// The next reply frame within `deadline`, the bytes passed through `damage` first; `Err(())` on a frame that
    /// does not decode (counted by the caller), `Ok(None)` at the deadline.
    fn next_reply(
        &mut self,
        deadline: Instant,
        damage: &mut dyn FnMut(&mut [u8]),
    ) -> Result<Option<Result<Reply, ()>>, HarnessError> {
        let mut buffer = [0u8; 64];
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(None);
            }
            self.stream.set_read_timeout(Some(left))?;
            let n = match self.stream.read(&mut buffer) {
                Ok(0) => return Err(HarnessError::Io(std::io::ErrorKind::UnexpectedEof.into())),
                Ok(n) => n,
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    return Ok(None)
                }
                Err(e) => return Err(e.into()),
            };
            damage(&mut buffer[..n]);
            for &byte in &buffer[..n] {
                match self.accumulator.push(byte) {
                    Pushed::Pending => {}
                    Pushed::Frame(frame) => {
                        return Ok(Some(protocol::decode_frame::<Reply>(frame).map_err(|_| ())));
                    }
                    Pushed::Overflow => return Ok(Some(Err(()))),
                }
            }
        }
    }
}

fn run(frames: usize) -> Tally {
    assert!(insideout_tests::qemu_available(), "{}", HarnessError::QemuMissing);
    let firmware = Firmware::locate().unwrap_or_else(|e| panic!("{e}"));
    let babbling = fixtures::babbling(1.0, 23);
    let blob = fixtures::seeded_blob(SensorySet::BioInspired, 15, &babbling, 4);
    let blob_path = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("hil-faults.blob");
    std::fs::write(&blob_path, &blob).unwrap();
    let model: estimator::Model<12, 32> = estimator::decode(&blob).unwrap();
    let rows: Vec<Vec<f32>> = (0..babbling.len())
        .step_by(7)
        .map(|k| {
            SensorySet::BioInspired
                .signals()
                .iter()
                .map(|&s| babbling.signal(s)[k] as f32)
                .collect()
        })
        .collect();
    let mut options = QemuOptions::new(&firmware);
    options.blob = Some(blob_path);
    options.timeout = Duration::from_secs(900);
    let qemu = QemuSession::start_with(&options).unwrap();
    let mut link = Link {
        stream: qemu.link().unwrap(),
        accumulator: FrameAccumulator::new(),
    };
    let mut writer = qemu.link().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(0xFA17);
    let mut reply_rng = ChaCha8Rng::seed_from_u64(0xFA18);
    let mut tally = Tally::default();
    let mut reply_bit_flips = 0;
    let mut damage = |bytes: &mut [u8]| {
        // A bit flipped in about 1 % of the replies (a reply is about 12 bytes on the wire).
        for byte in bytes.iter_mut() {
            if reply_rng.random_bool(FAULT_RATE / 12.0) {
                *byte ^= 1 << reply_rng.random_range(0..8);
                reply_bit_flips += 1;
            }
        }
    };
    for k in 0..frames {
        let seq = k as u32 + 1;
        let row = &rows[k % rows.len()];
        let expected = model.estimate(row).unwrap();
        let request = Request::Estimate {
            seq,
            sensors: heapless::Vec::from_slice(row).unwrap(),
        };
        let mut out = [0u8; MAX_FRAME_LEN];
        let frame = protocol::encode_frame(&request, &mut out).unwrap().to_vec();
        tally.requests += 1;
        let mut answered = false;
        for attempt in 0..MAX_ATTEMPTS {
            tally.attempts += 1;
            let mut wire: Vec<u8> = Vec::with_capacity(2 * frame.len());
            if attempt > 0 {
                // Resynchronise the firmware's accumulator after whatever the last attempt left in it.
                wire.push(0);
            }
            let kind = rng.random_range(0..100_000) as f64 / 100_000.0 / FAULT_RATE;
            match kind as usize {
                0 => tally.dropped += 1,
                1 => {
                    let mut damaged = frame.clone();
                    let bit = rng.random_range(0..(damaged.len() - 1) * 8);
                    damaged[bit / 8] ^= 1 << (bit % 8);
                    wire.extend_from_slice(&damaged);
                    tally.bit_flips += 1;
                }
                2 => {
                    wire.extend_from_slice(&frame);
                    wire.extend_from_slice(&frame);
                    tally.duplicated += 1;
                }
                3 => {
                    let mut longer = frame.clone();
                    let at = rng.random_range(0..longer.len() - 1);
                    longer.insert(at, rng.random_range(1..=255));
                    wire.extend_from_slice(&longer);
                    tally.inserted += 1;
                }
                4 => {
                    let cut = rng.random_range(1..frame.len() - 1);
                    wire.extend_from_slice(&frame[..cut]);
                    tally.truncated += 1;
                }
                5 => {
                    let burst: Vec<u8> = (0..rng.random_range(1..200)).map(|_| rng.random()).collect();
                    wire.extend_from_slice(&burst);
                    wire.extend_from_slice(&frame);
                    tally.garbage_bursts += 1;
                }
                _ => wire.extend_from_slice(&frame),
            }
            writer.write_all(&wire).unwrap();
            let deadline = Instant::now() + REPLY_TIMEOUT;
            loop {
                match link.next_reply(deadline, &mut damage).unwrap() {
                    None => {
                        tally.lost_replies += 1;
                        break;
                    }
                    Some(Err(())) => tally.damaged_replies += 1,
                    Some(Ok(Reply::Estimate {
                        seq: s,
                        joint_angle_rad,
                        extrapolating,
                    })) if s == seq => {
                        assert_eq!(
                            (joint_angle_rad.to_bits(), extrapolating),
                            (expected.joint_angle_rad.to_bits(), expected.extrapolating),
                            "request {seq}: an accepted answer must be the right one"
                        );
                        answered = true;
                        break;
                    }
                    Some(Ok(Reply::Estimate { seq: s, .. })) if s < seq => tally.stale_replies += 1,
                    Some(Ok(Reply::Error { seq: None, .. })) => tally.error_replies += 1,
                    Some(Ok(other)) => panic!("request {seq}: unexpected reply {other:?}"),
                }
            }
            if answered {
                break;
            }
        }
        assert!(
            answered,
            "request {seq} unanswered after {MAX_ATTEMPTS} attempts: {tally:?}"
        );
        tally.answered += 1;
    }
    tally.reply_bit_flips = reply_bit_flips;
    // Still alive and in step: a status request answers.
    writer.write_all(&[0]).unwrap();
    let mut out = [0u8; MAX_FRAME_LEN];
    writer
        .write_all(protocol::encode_frame(&Request::Status { seq: u32::MAX }, &mut out).unwrap())
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(5);
    let status = loop {
        match link.next_reply(deadline, &mut |_| {}).unwrap() {
            Some(Ok(Reply::Status {
                seq: Some(u32::MAX),
                model,
                ..
            })) => break Some(model),
            Some(_) => continue,
            None => break None,
        }
    };
    assert!(status.is_some(), "the firmware answers after the faults");
    qemu.stop();
    tally
}

#[test]
fn the_firmware_and_the_host_survive_a_faulty_link() {
    let frames: usize = std::env::var("INSIDEOUT_FAULT_FRAMES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3000);
    let started = Instant::now();
    let t = run(frames);
    println!(
        "fault injection: {} requests in {:.1} s, {} attempts; injected: {} dropped, {} bit flips, {} duplicated, \
         {} inserted bytes, {} truncated, {} garbage bursts, {} reply bit flips; host saw {} lost replies \
         (retried), {} damaged replies (CRC), {} error replies, {} stale replies; {} answered, all bit-exact",
        t.requests,
        started.elapsed().as_secs_f64(),
        t.attempts,
        t.dropped,
        t.bit_flips,
        t.duplicated,
        t.inserted,
        t.truncated,
        t.garbage_bursts,
        t.reply_bit_flips,
        t.lost_replies,
        t.damaged_replies,
        t.error_replies,
        t.stale_replies,
        t.answered
    );
    assert_eq!(t.answered, frames);
    let injected = t.dropped + t.bit_flips + t.duplicated + t.inserted + t.truncated + t.garbage_bursts;
    assert!(injected > 0 && t.lost_replies > 0, "{t:?}");
}

use super::*;
use crate::client::{check_reply, requests, Step};
use crate::slots::SLOT_LEN;
use crate::update::RamNorFlash;
use estimator::{InputLowPass, SensorySet};

pub(crate) type Flash = RamNorFlash<{ SLOT_COUNT * SLOT_LEN }>;

/// A 6-input, 2-hidden network of `set` (6 inputs: the bio-inspired set's count) with output bias `b2`, behind
/// `lowpass` if given.
pub(crate) fn blob(set: SensorySet, b2: f32, lowpass: Option<InputLowPass>) -> std::vec::Vec<u8> {
    let inputs = set.signals().len();
    let w1: std::vec::Vec<f32> = (0..2 * inputs).map(|k| 0.3 - 0.1 * k as f32).collect();
    let (lo, hi): (std::vec::Vec<f32>, std::vec::Vec<f32>) =
        (0..inputs).map(|k| (-1.0 - k as f32, 2.0 + k as f32)).unzip();
    let weights = estimator::NetworkWeights {
        inputs,
        hidden: 2,
        input_min: &lo,
        input_max: &hi,
        target_min_rad: 1.5,
        target_max_rad: 4.7,
        w1: &w1,
        b1: &[0.1, -0.2],
        w2: &[0.9, -0.4],
        b2,
    };
    let mut out = std::vec![0u8; estimator::max_encoded_len(inputs, 2) + 16];
    let n = estimator::encode(set, &weights, &Default::default(), lowpass.as_ref(), &mut out).unwrap();
    out.truncate(n);
    out
}

/// Flash with `blob` in slot A as a flasher writes it (bare, sequence 0).
pub(crate) fn flash_with(blob: &[u8]) -> Flash {
    let mut flash = Flash::erased();
    flash.bytes[..blob.len()].copy_from_slice(blob);
    flash
}

fn models() -> [&'static mut Model; 2] {
    [
        Box::leak(Box::new(Model::empty())),
        Box::leak(Box::new(Model::empty())),
    ]
}

/// A booted firmware's two halves.
pub(crate) struct Fw {
    pub(crate) service: Service<'static, Flash>,
    pub(crate) live: Live<'static>,
}

pub(crate) fn boot(flash: Flash) -> Fw {
    let controllers = [Box::leak(Box::new(None)), Box::leak(Box::new(None))];
    let (service, live) = Service::boot(
        flash,
        models(),
        controllers,
        FirmwareBuild::for_board(crate::Board::Host),
    );
    Fw { service, live }
}

/// Ticks as a stub counter gives them: `per_call` for every measurement, or a wrap.
pub(crate) struct StubProfiler {
    per_call: Option<u32>,
}

impl Profiler for StubProfiler {
    const CALIBRATION_INSTRUCTIONS: u32 = 200;

    fn ticks<W: FnOnce()>(&mut self, work: W) -> Option<u32> {
        work();
        self.per_call
    }

    fn calibration_ticks(&mut self) -> u32 {
        40
    }

    fn stack_peak_bytes(&self) -> u32 {
        0
    }

    fn stack_bytes_used<W: FnOnce()>(&mut self, work: W) -> u32 {
        work();
        0
    }
}

/// 100 ticks a measurement.
pub(crate) fn profiler() -> StubProfiler {
    StubProfiler { per_call: Some(100) }
}

pub(crate) fn reply(fw: &mut Fw, mut request: Request) -> Reply {
    match fw.service.handle(&mut request, &mut fw.live, &mut profiler()) {
        Handled::Reply(reply) => reply,
        Handled::Fault(kind) => panic!("fault {kind:?}"),
    }
}

fn estimate(fw: &mut Fw, seq: u32, values: &[f32]) -> u32 {
    let request = Request::Estimate {
        seq,
        sensors: heapless::Vec::from_slice(values).unwrap(),
    };
    match reply(fw, request) {
        Reply::Estimate { joint_angle_rad, .. } => joint_angle_rad.to_bits(),
        other => panic!("{other:?}"),
    }
}

/// Sends every request of an update of `blob`; the last step's verdict.
fn update(fw: &mut Fw, blob: &[u8]) -> Step {
    let mut last = Step::Other;
    for request in requests(blob, 1000) {
        let answer = reply(fw, request.clone());
        last = check_reply(&request, &answer);
        if !matches!(last, Step::Accepted) {
            break;
        }
    }
    last
}

#[test]
fn a_refused_commit_leaves_the_input_filter_running() {
    let lowpass = InputLowPass::new(0.002, 0.001);
    let image = blob(SensorySet::BioInspired, 0.2, lowpass);
    let samples: std::vec::Vec<[f32; 6]> = (0..6)
        .map(|k| [0.5 * k as f32, 0.1, -0.3, 1.0, 2.0, -0.5])
        .collect();
    let mut steady = boot(flash_with(&image));
    let mut refused = boot(flash_with(&image));
    let mut expected = std::vec::Vec::new();
    let mut got = std::vec::Vec::new();
    for (k, sample) in samples.iter().enumerate() {
        expected.push(estimate(&mut steady, k as u32, sample));
        if k == 3 {
            // A commit without a transfer: refused, so nothing changes, the filter's stream included.
            let answer = reply(&mut refused, Request::UpdateCommit { seq: 99 });
            assert!(
                matches!(
                    answer,
                    Reply::Error {
                        error: FrameError::Update(UpdateError::NotStarted),
                        ..
                    }
                ),
                "{answer:?}"
            );
        }
        got.push(estimate(&mut refused, k as u32, sample));
    }
    assert_eq!(got, expected);
    // A reset, by contrast, restarts the stream: the next estimate is the first sample's again.
    let _ = reply(&mut refused, Request::ResetInputFilter { seq: 7 });
    assert_eq!(estimate(&mut refused, 8, &samples[0]), expected[0]);
    assert_ne!(expected[0], expected[5]);
}

#[test]
fn a_committed_update_restarts_the_filter_for_the_new_model() {
    let lowpass = InputLowPass::new(0.002, 0.001);
    let (old, new) = (
        blob(SensorySet::BioInspired, 0.2, lowpass),
        blob(SensorySet::BioInspired, -0.1, lowpass),
    );
    let sample = [1.0, 0.1, -0.3, 1.0, 2.0, -0.5];
    let mut fresh = boot(flash_with(&new));
    let first_of_new = estimate(&mut fresh, 0, &sample);
    let mut service = boot(flash_with(&old));
    let _ = estimate(&mut service, 0, &[0.0; 6]);
    assert!(matches!(
        update(&mut service, &new),
        Step::Committed { slot: 1, sequence: 1 }
    ));
    assert_eq!(estimate(&mut service, 1, &sample), first_of_new);
}

#[test]
fn a_network_of_another_set_is_refused_at_boot_and_at_commit() {
    let motor = blob(SensorySet::MotorPosVel, 0.2, None);
    let refusal = BlobFault::WrongSensorySet {
        expected: SENSORY_SET.code(),
        found: SensorySet::MotorPosVel.code(),
    };
    let at_boot = boot(flash_with(&motor));
    assert_eq!(
        at_boot.live.model_status(),
        ModelStatus::Invalid { error: refusal }
    );

    let bio = blob(SensorySet::BioInspired, 0.2, None);
    let mut service = boot(flash_with(&bio));
    let before = estimate(&mut service, 0, &[0.5; 6]);
    assert_eq!(
        update(&mut service, &motor),
        Step::Refused(FrameError::Update(UpdateError::Invalid(refusal)))
    );
    assert_eq!(
        estimate(&mut service, 1, &[0.5; 6]),
        before,
        "the old model keeps serving"
    );
    let Reply::Status { model, build, .. } = reply(&mut service, Request::Status { seq: 2 }) else {
        panic!("a status")
    };
    assert!(matches!(
        model,
        ModelStatus::Ready {
            inputs: 6,
            hidden: 2,
            input_lowpass: None,
            ..
        }
    ));
    assert_eq!(build.sensory_set, SENSORY_SET.code());
    assert_eq!(build.board, crate::Board::Host);
}

#[test]
fn a_profile_longer_than_the_counter_is_refused_with_the_count_that_fits() {
    let mut service = boot(flash_with(&blob(SensorySet::BioInspired, 0.2, None)));
    let profile = |repetitions| Request::Profile {
        seq: 3,
        sensors: heapless::Vec::from_slice(&[0.5; 6]).unwrap(),
        repetitions,
    };
    // 100 ticks an estimate: 2^23 / 100 = 83 886 would fit, more than a u16 holds, so every count fits.
    assert!(matches!(
        reply(&mut service, profile(u16::MAX)),
        Reply::Profile(_)
    ));
    let mut slow = StubProfiler { per_call: Some(1000) };
    let Handled::Reply(answer) = service
        .service
        .handle(&mut profile(u16::MAX), &mut service.live, &mut slow)
    else {
        panic!("a reply")
    };
    assert_eq!(
        answer,
        Reply::Error {
            seq: Some(3),
            error: FrameError::ProfileTooLong {
                max_repetitions: 6291
            }
        }
    );
    let Handled::Reply(answer) = service
        .service
        .handle(&mut profile(6291), &mut service.live, &mut slow)
    else {
        panic!("a reply")
    };
    assert!(
        matches!(
            answer,
            Reply::Profile(ProfileReport {
                repetitions: 6291,
                ..
            })
        ),
        "{answer:?}"
    );
    // A counter that wrapped during the measurement: never reported as a count.
    let mut wrapped = StubProfiler { per_call: None };
    let Handled::Reply(answer) = service
        .service
        .handle(&mut profile(10), &mut service.live, &mut wrapped)
    else {
        panic!("a reply")
    };
    assert!(
        matches!(
            answer,
            Reply::Error {
                error: FrameError::ProfileTooLong { .. },
                ..
            }
        ),
        "{answer:?}"
    );
}

/// A link that holds the bytes it is to deliver and collects what is written.
struct ScriptedLink {
    input: std::vec::Vec<u8>,
    output: std::vec::Vec<u8>,
}

impl embedded_io::ErrorType for ScriptedLink {
    type Error = embedded_io::ErrorKind;
}

impl Read for ScriptedLink {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Self::Error> {
        if self.input.is_empty() {
            return Err(embedded_io::ErrorKind::BrokenPipe);
        }
        let n = buf.len().min(self.input.len());
        buf[..n].copy_from_slice(&self.input[..n]);
        self.input.drain(..n);
        Ok(n)
    }
}

impl Write for ScriptedLink {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Self::Error> {
        self.output.extend_from_slice(buf);
        Ok(buf.len())
    }

    fn flush(&mut self) -> Result<(), Self::Error> {
        Ok(())
    }
}

fn replies(bytes: &[u8]) -> std::vec::Vec<Reply> {
    bytes
        .split(|&b| b == 0)
        .filter(|f| !f.is_empty())
        .map(|f| protocol::decode_frame(&mut f.to_vec()).unwrap())
        .collect()
}

/// COBS of `payload` and its CRC-32, then the delimiter.
fn frame_of(payload: &[u8]) -> std::vec::Vec<u8> {
    let mut body = payload.to_vec();
    body.extend_from_slice(&estimator::crc32(payload).to_le_bytes());
    let mut out = std::vec![0u8; cobs::max_encoding_length(body.len())];
    let n = cobs::encode(&body, &mut out);
    out.truncate(n);
    out.push(0);
    out
}

#[test]
fn the_link_loop_answers_every_frame_and_refuses_payloads_over_128_bytes() {
    let mut service = boot(flash_with(&blob(SensorySet::BioInspired, 0.2, None)));
    let mut input = std::vec::Vec::new();
    let mut out = [0u8; MAX_FRAME_LEN];
    input.extend_from_slice(protocol::encode_frame(&Request::Status { seq: 1 }, &mut out).unwrap());
    // 124 bytes and the CRC: a 128-byte payload, the most a frame carries (not a request: BadEncoding).
    input.extend(frame_of(&[0x01; 124]));
    // 125 bytes and the CRC: 129, one too many (TooLong, though its CRC and COBS are intact).
    input.extend(frame_of(&[0x01; 125]));
    input.extend_from_slice(protocol::encode_frame(&Request::Status { seq: 2 }, &mut out).unwrap());
    let mut link = ScriptedLink {
        input,
        output: std::vec::Vec::new(),
    };
    assert_eq!(
        service
            .service
            .serve(&mut link, &mut service.live, &mut profiler()),
        Err(embedded_io::ErrorKind::BrokenPipe)
    );
    let answers = replies(&link.output);
    assert_eq!(answers.len(), 4, "{answers:?}");
    assert!(matches!(answers[0], Reply::Status { seq: Some(1), .. }));
    assert_eq!(
        answers[1],
        Reply::Error {
            seq: None,
            error: FrameError::BadEncoding
        }
    );
    assert_eq!(
        answers[2],
        Reply::Error {
            seq: None,
            error: FrameError::TooLong
        }
    );
    assert!(matches!(answers[3], Reply::Status { seq: Some(2), .. }));
    assert_eq!(protocol::MAX_PAYLOAD_LEN, 128);
    assert_eq!(MAX_FRAME_LEN, 130);
}

#[test]
fn a_fault_request_is_handed_to_the_board() {
    let mut fw = boot(Flash::erased());
    let mut request = Request::Fault {
        seq: 1,
        kind: FaultKind::HardFault,
    };
    assert_eq!(
        fw.service.handle(&mut request, &mut fw.live, &mut profiler()),
        Handled::Fault(FaultKind::HardFault)
    );
}

//! Hardware-in-the-loop tests: the firmware under QEMU (mps2-an386, Cortex-M4F), driven over its UART.
//!
//! Needs `qemu-system-arm` (`./ci.sh` installs it) and the firmware ELF (found as [`Firmware::locate`] says:
//! `$INSIDEOUT_FIRMWARE_ELF`, the `cargo fw-build` output, or a nested build). Every QEMU run has a time limit.

use std::path::PathBuf;
use std::sync::OnceLock;
use std::time::Duration;

use estimator::SensorySet;
use firmware_example::protocol::MAX_INPUTS;
use firmware_example::{BlobFault, FaultKind, FrameError, ModelStatus, Reply, Request, MAX_HIDDEN};
use insideout_tests::fixtures::{self, BlobFixture, MovementWindow};
use insideout_tests::{Firmware, HarnessError, QemuOptions, QemuSession};

/// Generous: a session normally lasts well under a second.
const SESSION_TIMEOUT: Duration = Duration::from_secs(60);

/// Samples per movement window.
const WINDOW_LEN: usize = 250;

const SEED: u64 = 2021;

struct Setup {
    firmware: Firmware,
    blob: BlobFixture,
    babbling: host_sim::Recording,
    blob_path: PathBuf,
    windows: Vec<MovementWindow>,
}

fn setup() -> &'static Setup {
    static SETUP: OnceLock<Setup> = OnceLock::new();
    SETUP.get_or_init(|| {
        if !insideout_tests::qemu_available() {
            panic!("{}", insideout_tests::HarnessError::QemuMissing);
        }
        let firmware = Firmware::locate().unwrap_or_else(|e| panic!("{e}"));
        // A real (if briefly) trained network: 3 s of babbling, at most 100 LM epochs.
        let (blob, babbling) = fixtures::trained_blob(SensorySet::BioInspired, 15, 3.0, 100, SEED)
            .unwrap_or_else(|e| panic!("training the HIL model: {e}"));
        let blob_path = blob.write_to(&tmp("bio-6-15-1.blob")).expect("write blob");
        let windows = fixtures::movement_windows(WINDOW_LEN, SEED);
        Setup {
            firmware,
            blob,
            babbling,
            blob_path,
            windows,
        }
    })
}

fn tmp(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("hil").join(name)
}

fn start(blob: Option<&std::path::Path>) -> QemuSession {
    QemuSession::start(&setup().firmware, blob, SESSION_TIMEOUT).unwrap_or_else(|e| panic!("{e}"))
}

fn sensors(values: &[f32]) -> heapless::Vec<f32, { firmware_example::protocol::MAX_INPUTS }> {
    heapless::Vec::from_slice(values).expect("at most 12 values")
}

#[test]
fn valid_blob_boots_ready_with_its_dimensions() {
    let s = setup();
    let qemu = start(Some(&s.blob_path));
    assert_eq!(
        qemu.boot_status(),
        Some(ModelStatus::Ready {
            sensory_set: SensorySet::BioInspired.code(),
            inputs: 6,
            hidden: 15,
            input_lowpass: None,
            rollback_version: None,
        })
    );
}

#[test]
fn firmware_estimates_are_bit_identical_to_the_host_estimator() {
    let s = setup();
    let mut qemu = start(Some(&s.blob_path));
    let mut compared = 0usize;
    for window in &s.windows {
        let rows = window.sensor_rows(SensorySet::BioInspired);
        let replies = qemu
            .estimate_stream(1, &rows, 8)
            .unwrap_or_else(|e| panic!("{e}"));
        for (k, (row, reply)) in rows.iter().zip(&replies).enumerate() {
            let host = s.blob.model.estimate(row).expect("host estimate");
            let Reply::Estimate {
                seq,
                joint_angle_rad,
                extrapolating,
            } = *reply
            else {
                panic!("{:?} sample {k}: {reply:?}", window.movement)
            };
            assert_eq!(seq, 1 + k as u32, "replies come in order");
            assert_eq!(
                joint_angle_rad.to_bits(),
                host.joint_angle_rad.to_bits(),
                "{:?} sample {k}: firmware {joint_angle_rad} vs host {}",
                window.movement,
                host.joint_angle_rad
            );
            assert_eq!(
                extrapolating, host.extrapolating,
                "{:?} sample {k}",
                window.movement
            );
            compared += 1;
        }
    }
    assert_eq!(compared, 4 * WINDOW_LEN);
}

/// Weights 20× the usual draw make most hidden units saturate, and inputs up to twice their babbled range away
/// extrapolate: the firmware's estimates (on a Cortex-M4F a hand-written loop with a saturation branch)
/// must still match the host's bit for bit, extrapolation flag included.
/// Rows per test movement that [`firmware_gives_the_host_bits_for_the_every_path_blob_on_the_test_movements`]
/// streams: the link carries some 350–2 000 frames/s, so every row of the four movements (803 003) would take
/// minutes per board; `INSIDEOUT_HIL_EVERY_PATH_ROWS=all` (or a number a movement) streams more.
const EVERY_PATH_ROWS_PER_MOVEMENT: usize = 2_500;

/// The blob and rows of `tests/every_path.rs` (there: the host estimator, evaluate, the C library and the exported
/// C, 0 differing bits on every row): the firmware's estimates and flags are the host's, bit for bit, on the first
/// rows of each movement, each movement one stream (the input filter reset between them).
#[test]
fn firmware_gives_the_host_bits_for_the_every_path_blob_on_the_test_movements() {
    let s = setup();
    let blob = fixtures::every_path_blob();
    let per_movement = match std::env::var("INSIDEOUT_HIL_EVERY_PATH_ROWS").as_deref() {
        Ok("all") => usize::MAX,
        Ok(n) => n
            .parse()
            .expect("INSIDEOUT_HIL_EVERY_PATH_ROWS: `all` or a number of rows"),
        Err(_) => EVERY_PATH_ROWS_PER_MOVEMENT,
    };
    let streams: Vec<Vec<Vec<f32>>> = fixtures::evaluated_movements(&blob.model)
        .iter()
        .map(|m| {
            let mut rows = fixtures::movement_rows(m, SensorySet::BioInspired);
            rows.truncate(per_movement);
            rows
        })
        .collect();
    let rows: usize = streams.iter().map(Vec::len).sum();
    // At least 100 frames/s, whatever the board and the machine's load.
    let timeout = SESSION_TIMEOUT + Duration::from_secs(rows as u64 / 100);
    let mut qemu = QemuSession::start(&s.firmware, Some(&fixtures::every_path_blob_path()), timeout)
        .unwrap_or_else(|e| panic!("{e}"));
    let mut seq = 1;
    for (k, stream) in streams.iter().enumerate() {
        if k > 0 {
            let reply = qemu
                .request(&Request::ResetInputFilter { seq })
                .expect("link works");
            assert!(matches!(reply, Reply::Status { .. }), "{reply:?}");
            seq += 1;
        }
        let replies = qemu
            .estimate_stream(seq, stream, 8)
            .unwrap_or_else(|e| panic!("{e}"));
        seq += stream.len() as u32;
        let host = insideout_tests::c_run::host_answers(&blob.model, stream);
        let differing: Vec<usize> = replies
            .iter()
            .zip(&host)
            .enumerate()
            .filter(|(_, (reply, h))| match reply {
                Reply::Estimate {
                    joint_angle_rad,
                    extrapolating,
                    ..
                } => {
                    joint_angle_rad.to_bits() != h.angle_bits || i32::from(*extrapolating) != h.extrapolating
                }
                _ => true,
            })
            .map(|(k, _)| k)
            .collect();
        assert!(
            differing.is_empty(),
            "movement {k}: {} of {} estimates differ from the host's; the first, row {}: {:?} vs host {:?}",
            differing.len(),
            stream.len(),
            differing[0],
            replies[differing[0]],
            host[differing[0]]
        );
    }
    eprintln!("every-path.blob: {rows} rows through the firmware, 0 differing bits");
}

#[test]
fn firmware_matches_the_host_on_saturating_units_and_extrapolating_inputs() {
    let s = setup();
    let set = SensorySet::BioInspired;
    let bytes = fixtures::scaled_seeded_blob(set, 15, &s.babbling, SEED + 7, 20.0);
    let blob = fixtures::BlobFixture::from_bytes(bytes).expect("valid blob");
    let path = blob
        .write_to(&tmp("bio-6-15-1-saturating.blob"))
        .expect("write blob");
    let mut qemu = start(Some(&path));
    let net = &blob.model.network;
    let (min, max) = (net.input_min().to_vec(), net.input_max().to_vec());
    let mut uniform = fixtures::uniform_stream(0x2545_f491);
    let rows: Vec<Vec<f32>> = (0..400)
        .map(|k| {
            // The first half within the babbled range, the second half up to one range width beyond either end.
            let spread = if k < 200 { 1.0 } else { 3.0 };
            (0..6)
                .map(|i| {
                    let mid = 0.5 * (min[i] + max[i]);
                    mid + (uniform() - 0.5) * spread * (max[i] - min[i])
                })
                .collect()
        })
        .collect();
    let (mut saturated, mut units, mut flagged) = (0usize, 0usize, 0usize);
    for row in &rows {
        for j in 0..net.hidden() {
            let mut a = net.b1()[j];
            for (i, &x) in row.iter().enumerate() {
                let scaled = (x - min[i]) * (2.0 / (max[i] - min[i])) - 1.0;
                a += net.w1(j, i).unwrap() * scaled;
            }
            saturated += usize::from(a.abs() > 9.0);
            units += 1;
        }
    }
    let replies = qemu
        .estimate_stream(1, &rows, 8)
        .unwrap_or_else(|e| panic!("{e}"));
    for (k, (row, reply)) in rows.iter().zip(&replies).enumerate() {
        let host = blob.model.estimate(row).expect("host estimate");
        let Reply::Estimate {
            joint_angle_rad,
            extrapolating,
            ..
        } = *reply
        else {
            panic!("sample {k}: {reply:?}")
        };
        assert_eq!(
            joint_angle_rad.to_bits(),
            host.joint_angle_rad.to_bits(),
            "sample {k}: firmware {joint_angle_rad} vs host {}",
            host.joint_angle_rad
        );
        assert_eq!(extrapolating, host.extrapolating, "sample {k}");
        if k < 200 {
            assert!(!extrapolating, "sample {k} lies within the babbled range");
        }
        flagged += usize::from(extrapolating);
    }
    assert_eq!(replies.len(), rows.len());
    assert!(
        saturated * 4 > units,
        "only {saturated} of {units} units saturate"
    );
    assert!(saturated < units, "every unit saturates");
    assert!(
        flagged > 100,
        "{flagged} of the 200 wide samples flagged as extrapolating"
    );
}

#[test]
fn firmware_mae_matches_the_trainers_f32_evaluation() {
    let s = setup();
    let mut qemu = start(Some(&s.blob_path));
    for window in &s.windows {
        let rows = window.sensor_rows(SensorySet::BioInspired);
        let replies = qemu
            .estimate_stream(0, &rows, 8)
            .unwrap_or_else(|e| panic!("{e}"));
        let firmware_rad: Vec<f64> = replies
            .iter()
            .map(|r| match r {
                Reply::Estimate { joint_angle_rad, .. } => f64::from(*joint_angle_rad),
                other => panic!("{other:?}"),
            })
            .collect();
        let firmware =
            trainer::metrics::ErrorMetrics::from_rad(window.recording.joint_angle_rad(), &firmware_rad);
        let data = trainer::evaluate::EvalData::from_recording(
            window.movement.name(),
            SensorySet::BioInspired,
            &window.recording,
        );
        let report = trainer::evaluate::evaluate(
            &s.blob.model.network,
            None,
            s.blob.model.input_filter.as_ref(),
            &data,
        )
        .expect("evaluates")
        .report;
        assert_eq!(report.samples, WINDOW_LEN);
        assert_eq!(firmware.samples, report.samples);
        assert!(firmware.mae_deg.is_finite() && firmware.mae_deg > 0.0);
        assert_eq!(firmware.mae_deg, report.mae_deg, "{:?}", window.movement);
        eprintln!(
            "{:?}: firmware MAE {:.4}° over {} samples",
            window.movement, firmware.mae_deg, firmware.samples
        );
    }
}

#[test]
fn erased_blob_region_reports_bad_magic_and_refuses_estimates() {
    let mut qemu = start(None);
    assert_eq!(
        qemu.boot_status(),
        Some(ModelStatus::Invalid {
            error: BlobFault::BadMagic
        })
    );
    let reply = qemu.estimate(5, &[0.0; 6]).expect("link works");
    assert_eq!(
        reply,
        Err(Reply::Error {
            seq: Some(5),
            error: FrameError::NoModel
        })
    );
    let status = qemu.request(&Request::Status { seq: 6 }).expect("link works");
    assert_eq!(
        status,
        Reply::Status {
            seq: Some(6),
            model: ModelStatus::Invalid {
                error: BlobFault::BadMagic
            },
            build: setup().firmware.spec.expected_build(),
        }
    );
}

#[test]
fn corrupt_blob_in_flash_is_reported_and_the_firmware_keeps_answering() {
    let s = setup();
    // One flipped bit in a weight: no prefix of the flash region ends with a matching CRC any more.
    let mut flipped = s.blob.bytes.clone();
    let middle = flipped.len() / 2;
    flipped[middle] ^= 0x10;
    assert!(matches!(
        estimator::decode::<{ MAX_INPUTS }, { MAX_HIDDEN }>(&flipped),
        Err(estimator::BlobError::BadCrc { .. })
    ));
    let path = fixtures::write_blob(&flipped, &tmp("flipped.blob")).expect("write");
    let mut qemu = start(Some(&path));
    assert_eq!(
        qemu.boot_status(),
        Some(ModelStatus::Invalid {
            error: BlobFault::NoCrcMatch
        })
    );
    let reply = qemu.estimate(1, &[0.0; 6]).expect("link works");
    assert_eq!(
        reply,
        Err(Reply::Error {
            seq: Some(1),
            error: FrameError::NoModel
        })
    );

    // A future format version: reported with the version found.
    let mut future = s.blob.bytes.clone();
    future[4] = 3;
    let path = fixtures::write_blob(&future, &tmp("future.blob")).expect("write");
    let qemu = start(Some(&path));
    assert_eq!(
        qemu.boot_status(),
        Some(ModelStatus::Invalid {
            error: BlobFault::UnsupportedVersion { found: 3 }
        })
    );
}

#[test]
fn a_blob_for_another_sensory_set_is_refused_at_boot_and_at_commit() {
    let s = setup();
    let motor_only = fixtures::seeded_blob(SensorySet::MotorPosVel, 4, &s.babbling, 7);
    let expected = BlobFault::WrongSensorySet {
        expected: SensorySet::BioInspired.code(),
        found: SensorySet::MotorPosVel.code(),
    };
    let path = fixtures::write_blob(&motor_only, &tmp("motor-only.blob")).expect("write");
    let qemu = start(Some(&path));
    assert_eq!(qemu.boot_status(), Some(ModelStatus::Invalid { error: expected }));
    drop(qemu);

    // Over the link: the commit is refused with the same reason and the bio-inspired model keeps serving.
    let board = s.firmware.spec.board;
    if !board.updates_in_qemu() {
        eprintln!(
            "{}: QEMU does not model this board's flash writes; the commit half is not run",
            board.name()
        );
        return;
    }
    let mut qemu = start(Some(&s.blob_path));
    let refused = qemu
        .update(&motor_only, 100, &mut |_, _| {})
        .expect_err("refused");
    assert!(
        matches!(
            refused,
            HarnessError::UpdateRefused {
                error: FrameError::Update(firmware_example::update::UpdateError::Invalid(fault)),
                ..
            } if fault == expected
        ),
        "{refused}"
    );
    let row = s.windows[0].sensor_rows(SensorySet::BioInspired)[0].clone();
    let reply = qemu.estimate(200, &row).expect("link works");
    assert!(reply.is_ok(), "{reply:?}");
}

#[test]
fn blob_refused_by_the_estimator_reports_the_estimators_error() {
    let s = setup();
    let babbling = &s.babbling;
    // One hidden unit more than the firmware holds: a valid blob, refused for its size.
    let hidden = MAX_HIDDEN + 1;
    let too_large = fixtures::seeded_blob(SensorySet::BioInspired, hidden, babbling, 7);
    let expected = BlobFault::from(
        estimator::decode::<{ MAX_INPUTS }, { MAX_HIDDEN }>(&too_large)
            .expect_err("too large for the firmware"),
    );
    assert_eq!(
        expected,
        BlobFault::TooLarge {
            inputs: 6,
            hidden: hidden as u32
        }
    );
    let path = fixtures::write_blob(&too_large, &tmp("too-large.blob")).expect("write");
    let qemu = start(Some(&path));
    assert_eq!(qemu.boot_status(), Some(ModelStatus::Invalid { error: expected }));

    // An unknown sensory-set code (byte 5, right after magic and version), with a valid CRC.
    let mut unknown_set = s.blob.bytes.clone();
    unknown_set[5] = 9;
    fixtures::reseal(&mut unknown_set);
    let expected = BlobFault::from(
        estimator::decode::<{ MAX_INPUTS }, { MAX_HIDDEN }>(&unknown_set).expect_err("unknown set"),
    );
    assert_eq!(expected, BlobFault::UnknownSensorySet { code: 9 });
    let path = fixtures::write_blob(&unknown_set, &tmp("unknown-set.blob")).expect("write");
    let qemu = start(Some(&path));
    assert_eq!(qemu.boot_status(), Some(ModelStatus::Invalid { error: expected }));
}

#[test]
fn malformed_frames_get_error_replies_and_later_good_frames_are_answered() {
    let s = setup();
    let mut qemu = start(Some(&s.blob_path));
    let good_row = s.windows[0].sensor_rows(SensorySet::BioInspired)[0].clone();
    let host = s.blob.model.estimate(&good_row).expect("host estimate");
    let expect_error = |qemu: &mut QemuSession, bytes: &[u8], expected: Reply| {
        qemu.send_raw(bytes).expect("send");
        assert_eq!(
            qemu.receive().expect("reply"),
            expected,
            "after sending {bytes:02x?}"
        );
    };
    // A code byte pointing past the frame's end: not COBS.
    expect_error(
        &mut qemu,
        &[0x09, 0x01, 0x02, 0x00],
        Reply::Error {
            seq: None,
            error: FrameError::BadCobs,
        },
    );
    // Valid COBS, but no CRC-32 matches: damaged on the link.
    expect_error(
        &mut qemu,
        &[0x02, 0x09, 0x00],
        Reply::Error {
            seq: None,
            error: FrameError::BadFrameCrc,
        },
    );
    // An intact payload (its CRC-32 matches) that is no request (variant 9).
    let mut payload = vec![0x09_u8];
    payload.extend_from_slice(&estimator::crc32(&[0x09]).to_le_bytes());
    let mut no_request = [0u8; 16];
    let n = firmware_example::cobs::encode(&payload, &mut no_request);
    let mut frame = no_request[..n].to_vec();
    frame.push(0);
    expect_error(
        &mut qemu,
        &frame,
        Reply::Error {
            seq: None,
            error: FrameError::BadEncoding,
        },
    );
    // Longer than any frame.
    let mut long = vec![0x55u8; 300];
    long.push(0);
    expect_error(
        &mut qemu,
        &long,
        Reply::Error {
            seq: None,
            error: FrameError::TooLong,
        },
    );
    // Wrong number of values for the bio-inspired set (6).
    let reply = qemu
        .request(&Request::Estimate {
            seq: 10,
            sensors: sensors(&good_row[..4]),
        })
        .expect("reply");
    assert_eq!(
        reply,
        Reply::Error {
            seq: Some(10),
            error: FrameError::WrongInputCount { expected: 6, got: 4 }
        }
    );
    // Non-finite values.
    for (seq, bad) in [(11u32, f32::NAN), (12, f32::INFINITY), (13, f32::NEG_INFINITY)] {
        let mut row = good_row.clone();
        row[3] = bad;
        let reply = qemu
            .request(&Request::Estimate {
                seq,
                sensors: sensors(&row),
            })
            .expect("reply");
        assert_eq!(
            reply,
            Reply::Error {
                seq: Some(seq),
                error: FrameError::NonFinite { index: 3 }
            }
        );
    }
    // A profile with no repetitions.
    let reply = qemu
        .request(&Request::Profile {
            seq: 14,
            sensors: sensors(&good_row),
            repetitions: 0,
        })
        .expect("reply");
    assert_eq!(
        reply,
        Reply::Error {
            seq: Some(14),
            error: FrameError::BadRepetitions
        }
    );
    // Finite but absurd values: the host and the firmware agree, estimate or overflow.
    let absurd = [f32::MAX, -f32::MAX, f32::MAX, -f32::MAX, f32::MAX, -f32::MAX];
    let reply = qemu.estimate(16, &absurd).expect("reply");
    match s.blob.model.estimate(&absurd) {
        Ok(e) => assert_eq!(reply, Ok((e.joint_angle_rad, e.extrapolating))),
        Err(_) => assert_eq!(
            reply,
            Err(Reply::Error {
                seq: Some(16),
                error: FrameError::EstimateOverflow
            })
        ),
    }
    // Still serving.
    let reply = qemu.estimate(15, &good_row).expect("reply");
    assert_eq!(reply, Ok((host.joint_angle_rad, host.extrapolating)));
}

#[test]
fn panic_ends_the_qemu_run_with_a_failure_code() {
    let mut qemu = start(None);
    qemu.send(&Request::Fault {
        seq: 1,
        kind: FaultKind::Panic,
    })
    .expect("send");
    let (status, console) = qemu.wait_exit().expect("QEMU exits");
    assert_eq!(status.code(), Some(1), "console: {console}");
    assert!(console.contains("panic"), "console: {console}");
}

#[test]
fn hard_fault_ends_the_qemu_run_with_a_failure_code() {
    let mut qemu = start(None);
    qemu.send(&Request::Fault {
        seq: 1,
        kind: FaultKind::HardFault,
    })
    .expect("send");
    let (status, console) = qemu.wait_exit().expect("QEMU exits");
    assert_eq!(status.code(), Some(1), "console: {console}");
    assert!(console.contains("HardFault"), "console: {console}");
}

#[test]
fn self_test_boot_mode_passes_and_exits_zero() {
    let s = setup();
    if s.firmware.spec.control_task {
        eprintln!("the control-task firmware has no self-test boot mode (the one-loop firmware's)");
        return;
    }
    let mut options = QemuOptions::new(&s.firmware);
    options.blob = Some(s.blob_path.clone());
    options.timeout = SESSION_TIMEOUT;
    options.firmware_args = vec!["self-test".into()];
    let qemu = QemuSession::start_with(&options).unwrap_or_else(|e| panic!("{e}"));
    let (status, console) = qemu.wait_exit().expect("QEMU exits");
    assert_eq!(status.code(), Some(0), "console: {console}");
    assert!(console.contains("self-test: estimate ok"), "console: {console}");
    assert!(console.contains("self-test: passed"), "console: {console}");
}

#[test]
fn profile_reply_carries_the_estimate_and_consistent_counts() {
    let s = setup();
    let mut options = QemuOptions::new(&s.firmware);
    options.blob = Some(s.blob_path.clone());
    options.timeout = SESSION_TIMEOUT;
    options.icount_shift = Some(3);
    let mut qemu = QemuSession::start_with(&options).unwrap_or_else(|e| panic!("{e}"));
    let row = s.windows[1].sensor_rows(SensorySet::BioInspired)[7].clone();
    let host = s.blob.model.estimate(&row).expect("host estimate");
    let reply = qemu
        .request(&Request::Profile {
            seq: 3,
            sensors: sensors(&row),
            repetitions: 100,
        })
        .expect("reply");
    let Reply::Profile(report) = reply else {
        panic!("{reply:?}")
    };
    assert_eq!(report.seq, 3);
    assert_eq!(report.repetitions, 100);
    assert_eq!(report.joint_angle_rad.to_bits(), host.joint_angle_rad.to_bits());
    // Under -icount the calibration loop's ticks are exactly proportional to its instructions.
    assert!(report.estimate_ticks > report.empty_loop_ticks);
    assert!(report.calibration_ticks > 0);
    assert!(report.estimate_stack_bytes > 0 && report.estimate_stack_bytes < report.peak_stack_bytes);
    assert!(
        report.peak_stack_bytes <= 8 * 1024,
        "the stack fits the 8 KiB RAM budget"
    );
    // The model (2 KiB for 12 inputs × 32 units) is decoded in place into .bss: no model-sized temporary on the
    // stack at boot (one crept in once through a layout change of `Model`). Without one the peak is about half
    // the model (1.1 KiB with the input filter's state); with one it would exceed the model's size.
    let model_bytes = std::mem::size_of::<estimator::Model<12, 32>>();
    eprintln!(
        "profile: peak stack {} B, estimate stack {} B, model {model_bytes} B; {} estimates in {} ticks (empty loop {})",
        report.peak_stack_bytes,
        report.estimate_stack_bytes,
        report.repetitions,
        report.estimate_ticks,
        report.empty_loop_ticks
    );
    assert!(
        (report.peak_stack_bytes as usize) < model_bytes,
        "peak stack {} B: a model-sized ({model_bytes} B) temporary?",
        report.peak_stack_bytes
    );
    assert!(
        report.estimate_stack_bytes <= 512,
        "estimate path {} B",
        report.estimate_stack_bytes
    );
}

/// A version-2 blob (the HIL network behind a 1.5 ms input low-pass): the firmware filters each stream of
/// estimate requests exactly as the host does, restarts the filter on `ResetInputFilter`, and the filter matters
/// (the unfiltered estimates differ).
#[test]
fn a_filtered_network_is_filtered_by_the_firmware_bit_for_bit_and_restarts_on_request() {
    let s = setup();
    let mut model = s.blob.model.clone();
    model.input_filter = Some(estimator::InputLowPass::new(1.5e-3, 1e-3).unwrap());
    let mut bytes = vec![0u8; estimator::max_encoded_len(6, 15)];
    let n = model.encode(&mut bytes).expect("encodes");
    bytes.truncate(n);
    assert_eq!(bytes[4], 2);
    let path = tmp("bio-6-15-1-lowpass.blob");
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(&path, &bytes).unwrap();
    let mut qemu = start(Some(&path));
    let window = &s.windows[1];
    let rows = window.sensor_rows(SensorySet::BioInspired);
    let angles = |replies: &[Reply]| -> Vec<u32> {
        replies
            .iter()
            .map(|r| match r {
                Reply::Estimate { joint_angle_rad, .. } => joint_angle_rad.to_bits(),
                other => panic!("{other:?}"),
            })
            .collect()
    };
    let mut state = model.input_filter_state();
    let host: Vec<u32> = rows
        .iter()
        .map(|row| {
            let mut frame = row.clone();
            state.apply(&mut frame);
            model.estimate(&frame).unwrap().joint_angle_rad.to_bits()
        })
        .collect();
    let unfiltered: Vec<u32> = rows
        .iter()
        .map(|row| model.estimate(row).unwrap().joint_angle_rad.to_bits())
        .collect();
    assert_ne!(host, unfiltered, "the filter changes the estimates");
    let first = qemu
        .estimate_stream(1, &rows, 8)
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(angles(&first), host, "{:?}", window.movement);
    // Without a reset the next stream continues the filter; after one it starts afresh.
    let continued = qemu
        .estimate_stream(1_000, &rows[..20], 8)
        .unwrap_or_else(|e| panic!("{e}"));
    assert_ne!(angles(&continued), host[..20]);
    let reply = qemu
        .request(&Request::ResetInputFilter { seq: 7 })
        .expect("link works");
    assert!(
        matches!(
            reply,
            Reply::Status {
                seq: Some(7),
                model: ModelStatus::Ready {
                    input_lowpass: Some(_),
                    ..
                },
                ..
            }
        ),
        "{reply:?}"
    );
    let again = qemu
        .estimate_stream(2_000, &rows, 8)
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(angles(&again), host);
}

#[test]
fn a_firmware_of_another_build_is_refused_before_any_comparison() {
    let s = setup();
    // The right ELF, claimed to be the other application's (one-loop or control task) and another set's build:
    // what a harness that took the first ELF it found would have compared.
    let swapped = Firmware::from_elf(
        s.firmware.elf.clone(),
        insideout_tests::FirmwareSpec {
            control_task: !s.firmware.spec.control_task,
            ..s.firmware.spec
        },
    );
    let refused = QemuSession::start(&swapped, Some(&s.blob_path), SESSION_TIMEOUT).expect_err("refused");
    let HarnessError::WrongFirmware { expected, found, .. } = &refused else {
        panic!("{refused}")
    };
    assert_eq!(found, &s.firmware.spec.expected_build());
    assert_eq!(**expected, swapped.spec);
    let message = refused.to_string();
    assert!(message.contains(&swapped.spec.label()), "{message}");
    assert!(message.contains("cargo build -p board-"), "{message}");
    let other_set = Firmware::from_elf(
        s.firmware.elf.clone(),
        s.firmware.spec.with_set(SensorySet::MotorPosVel),
    );
    assert!(matches!(
        QemuSession::start(&other_set, None, SESSION_TIMEOUT),
        Err(HarnessError::WrongFirmware { .. })
    ));
}

#[test]
fn the_control_task_answers_every_frame_at_its_rate_and_reports_its_worst_case() {
    let s = setup();
    let mut qemu = start(Some(&s.blob_path));
    let stats = |qemu: &mut QemuSession, seq| qemu.request(&Request::TaskStats { seq }).expect("link works");
    if !s.firmware.spec.control_task {
        assert_eq!(
            stats(&mut qemu, 1),
            Reply::Error {
                seq: Some(1),
                error: FrameError::NoControlTask
            }
        );
        return;
    }
    let rows = s.windows[0].sensor_rows(SensorySet::BioInspired);
    let rows = &rows[..200];
    let replies = qemu.estimate_stream(10, rows, 4).expect("stream");
    let host = s.blob.model.clone();
    for (row, reply) in rows.iter().zip(&replies) {
        let Reply::Estimate { joint_angle_rad, .. } = reply else {
            panic!("{reply:?}")
        };
        let expected = host.estimate(row).expect("host estimate").joint_angle_rad;
        assert_eq!(joint_angle_rad.to_bits(), expected.to_bits());
    }
    let Reply::TaskStats(report) = stats(&mut qemu, 2) else {
        panic!("task stats")
    };
    assert_eq!(report.seq, 2);
    assert_eq!(report.period_us, 1000);
    assert_eq!((report.frames, report.dropped_frames), (200, 0), "{report:?}");
    assert!(report.runs >= report.frames, "{report:?}");
    // Durations mean instructions only under `-icount` (the `hil_measure` example takes them); here, that they
    // were taken.
    assert!(
        report.worst_ticks > 0 && report.calibration_ticks > 0,
        "{report:?}"
    );
}

//! Weight updates over the link (A/B slots, `firmware_example::update`) on the firmware under QEMU: an update
//! switches the model without a reboot and survives one; the old model serves during the transfer; corrupt or
//! invalid transfers are refused; and a power cut at random points of an update (QEMU stopped between two
//! instructions through its monitor, the flash saved with `memsave` and booted in a fresh QEMU) always boots the
//! old or the new model, never none and never a mix.
//!
//! `INSIDEOUT_POWER_CUTS=N` sets the number of cut points (default 24; the README's figure is from 120).
//! `INSIDEOUT_HIL_SIGNED=1` runs every test on the firmware built with `signed-updates` (the test key), with every
//! blob signed by that key at one rollback version (hil_signed.rs has the refusals).

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use estimator::SensorySet;
use firmware_example::client::{check_reply, requests, Step};
use firmware_example::update::UpdateError;
use firmware_example::{FrameError, ModelStatus, Reply, Request};
use insideout_tests::fixtures;
use insideout_tests::{Firmware, FirmwareSpec, HarnessError, QemuMonitor, QemuOptions, QemuSession};
use rand::{Rng, SeedableRng};

const TIMEOUT: Duration = Duration::from_secs(60);
/// Both slots.
const FLASH_IMAGE_LEN: u32 = 2 * firmware_example::WEIGHT_BLOB_REGION_LEN;

type Model = estimator::Model<12, 32>;

fn tmp(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("hil_update");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

struct Blobs {
    firmware: Firmware,
    /// The firmware checks signatures and every blob here is signed.
    signed: bool,
    old: Vec<u8>,
    new: Vec<u8>,
    old_path: PathBuf,
    row: Vec<f32>,
}

/// The firmware and two blobs; `tag` names this test's files (the tests run in parallel). `None`, said on stderr,
/// on a board whose flash writes QEMU does not model.
fn blobs(tag: &str) -> Option<Blobs> {
    assert!(insideout_tests::qemu_available(), "{}", HarnessError::QemuMissing);
    let signed = std::env::var("INSIDEOUT_HIL_SIGNED").is_ok_and(|v| v == "1");
    let spec = FirmwareSpec::for_host().unwrap_or_else(|e| panic!("{e}"));
    let firmware =
        Firmware::for_spec(if signed { spec.signed() } else { spec }).unwrap_or_else(|e| panic!("{e}"));
    if !firmware.spec.board.updates_in_qemu() {
        eprintln!(
            "{}: QEMU does not model this board's flash writes; no update test runs on it",
            firmware.spec.board.name()
        );
        return None;
    }
    let babbling = fixtures::babbling(1.0, 17);
    let old = sign_if(
        signed,
        fixtures::seeded_blob(SensorySet::BioInspired, 4, &babbling, 1),
    );
    let new = sign_if(
        signed,
        fixtures::seeded_blob(SensorySet::BioInspired, 15, &babbling, 2),
    );
    let old_path = tmp(&format!("old-{tag}.blob"));
    std::fs::write(&old_path, &old).unwrap();
    let row: Vec<f32> = SensorySet::BioInspired
        .signals()
        .iter()
        .map(|&s| babbling.signal(s)[500] as f32)
        .collect();
    Some(Blobs {
        firmware,
        signed,
        old,
        new,
        old_path,
        row,
    })
}

/// Every signed blob's rollback version (one for all, so that the tests may update in any order).
const ROLLBACK_VERSION: u32 = 5;

/// `blob` signed by the test key if `signed`.
fn sign_if(signed: bool, blob: Vec<u8>) -> Vec<u8> {
    if signed {
        fixtures::signed(&blob, ROLLBACK_VERSION, &fixtures::TEST_SIGNING_SECRET)
    } else {
        blob
    }
}

fn host_estimate(blob: &[u8], row: &[f32]) -> u32 {
    let model: Model = estimator::decode(blob).unwrap();
    model.estimate(row).unwrap().joint_angle_rad.to_bits()
}

fn firmware_estimate(qemu: &mut QemuSession, seq: u32, row: &[f32]) -> u32 {
    match qemu.estimate(seq, row).unwrap_or_else(|e| panic!("{e}")) {
        Ok((angle, _)) => angle.to_bits(),
        Err(e) => panic!("estimate refused: {e:?}"),
    }
}

fn hidden_of(status: Option<ModelStatus>) -> Option<u8> {
    match status {
        Some(ModelStatus::Ready { hidden, .. }) => Some(hidden),
        _ => None,
    }
}

/// Where the board under test keeps slot A (slot B follows it; both are saved and restored together).
fn blob_address() -> u32 {
    insideout_tests::HilBoard::from_env()
        .unwrap_or_else(|e| panic!("{e}"))
        .blob_address()
}

fn options(firmware: &Firmware, image: &Path, monitor: Option<PathBuf>) -> QemuOptions {
    let mut o = QemuOptions::new(firmware);
    o.blob = Some(image.to_path_buf());
    o.timeout = TIMEOUT;
    o.monitor = monitor;
    o
}

/// Stops QEMU through its monitor and saves both slots to `image`.
fn save_flash(monitor: &mut QemuMonitor, image: &Path) {
    let _ = std::fs::remove_file(image);
    monitor.stop_machine().unwrap();
    monitor
        .save_memory(blob_address(), FLASH_IMAGE_LEN, image)
        .unwrap();
}

/// Stops `qemu` through its monitor at `socket`, saves both slots to the image `name`, and boots a fresh QEMU from it.
fn reboot_from_flash(b: &Blobs, qemu: QemuSession, socket: &Path, name: &str) -> QemuSession {
    let mut monitor = QemuMonitor::connect(socket, Duration::from_secs(5)).unwrap();
    let image = tmp(name);
    save_flash(&mut monitor, &image);
    qemu.stop();
    QemuSession::start_with(&options(&b.firmware, &image, None)).unwrap()
}

#[test]
fn an_update_switches_the_model_while_the_old_one_serves_and_survives_a_reboot() {
    let Some(b) = blobs("switch") else {
        return;
    };
    let (old_bits, new_bits) = (host_estimate(&b.old, &b.row), host_estimate(&b.new, &b.row));
    assert_ne!(old_bits, new_bits);
    let socket = tmp("monitor-update.sock");
    let _ = std::fs::remove_file(&socket);
    let mut qemu = QemuSession::start_with(&options(&b.firmware, &b.old_path, Some(socket.clone()))).unwrap();
    assert_eq!(hidden_of(qemu.boot_status()), Some(4));
    // By hand, with an estimate between every step: the old model serves until the commit.
    let started = Instant::now();
    let mut seq = 1000;
    for request in requests(&b.new, 1) {
        let is_commit = matches!(request, Request::UpdateCommit { .. });
        qemu.send(&request).unwrap();
        let step = loop {
            match check_reply(&request, &qemu.receive().unwrap()) {
                Step::Other => continue,
                step => break step,
            }
        };
        if is_commit {
            assert_eq!(step, Step::Committed { slot: 1, sequence: 1 });
        } else {
            assert_eq!(step, Step::Accepted);
            seq += 1;
            assert_eq!(
                firmware_estimate(&mut qemu, seq, &b.row),
                old_bits,
                "the old model serves"
            );
        }
    }
    println!(
        "update of a {}-byte 6-15-1 blob with an estimate after every step: {:.3} s",
        b.new.len(),
        started.elapsed().as_secs_f64()
    );
    assert_eq!(
        firmware_estimate(&mut qemu, 1, &b.row),
        new_bits,
        "the new model serves at once"
    );
    match qemu.request(&Request::Status { seq: 5 }).unwrap() {
        Reply::Status { model, .. } => assert_eq!(hidden_of(Some(model)), Some(15)),
        other => panic!("{other:?}"),
    }
    // Timed alone (no estimates in between), back into slot A.
    let report = qemu.update(&b.old, 2000, &mut |_, _| {}).unwrap();
    assert_eq!((report.slot, report.sequence), (0, 2));
    println!(
        "update of a {}-byte 4-4-1 blob: {} requests in {:.3} s",
        b.old.len(),
        report.requests,
        report.seconds
    );
    let report = qemu.update(&b.new, 3000, &mut |_, _| {}).unwrap();
    assert_eq!((report.slot, report.sequence), (1, 3));
    println!(
        "update of a {}-byte 6-15-1 blob: {} requests in {:.3} s",
        b.new.len(),
        report.requests,
        report.seconds
    );
    // Reboot from the flash as it is now: the newest slot (the 6-15-1 model) boots.
    let mut rebooted = reboot_from_flash(&b, qemu, &socket, "after-update.img");
    assert_eq!(hidden_of(rebooted.boot_status()), Some(15));
    assert_eq!(firmware_estimate(&mut rebooted, 9, &b.row), new_bits);
    rebooted.stop();
}

#[test]
fn corrupt_and_invalid_transfers_are_refused_and_the_old_model_stays() {
    let Some(b) = blobs("refusals") else {
        return;
    };
    let old_bits = host_estimate(&b.old, &b.row);
    let mut qemu = QemuSession::start_with(&options(&b.firmware, &b.old_path, None)).unwrap();
    // A byte flipped in transit: every chunk is accepted, the commit refuses the CRC.
    let mut corrupt = b.new.clone();
    corrupt[100] ^= 0x04;
    let announced_crc = estimator::crc32(&b.new);
    let mut requests_sent: Vec<Request> = requests(&corrupt, 1).collect();
    if let Request::UpdateBegin { crc32, .. } = &mut requests_sent[0] {
        *crc32 = announced_crc;
    }
    let mut refused = None;
    for request in &requests_sent {
        match check_reply(request, &qemu.request(request).unwrap()) {
            Step::Accepted => {}
            Step::Refused(e) => refused = Some(e),
            other => panic!("{other:?}"),
        }
    }
    assert!(
        matches!(refused, Some(FrameError::Update(UpdateError::BadCrc { .. }))),
        "{refused:?}"
    );
    assert_eq!(firmware_estimate(&mut qemu, 1, &b.row), old_bits);
    // Intact bytes that are no blob: refused by the full decode.
    let garbage = vec![0x5A_u8; 200];
    match qemu.update(&garbage, 100, &mut |_, _| {}) {
        Err(HarnessError::UpdateRefused {
            error: FrameError::Update(UpdateError::Invalid(_)),
            ..
        }) => {}
        other => panic!("{other:?}"),
    }
    // Out of order, and a chunk without a begin.
    let chunk = Request::UpdateChunk {
        seq: 7,
        offset: 64,
        data: heapless::Vec::from_slice(&b.new[64..96]).unwrap(),
    };
    match qemu.request(&chunk).unwrap() {
        Reply::Error {
            error: FrameError::Update(UpdateError::NotStarted),
            ..
        } => {}
        other => panic!("{other:?}"),
    }
    assert_eq!(
        firmware_estimate(&mut qemu, 2, &b.row),
        old_bits,
        "still the old model"
    );
    qemu.stop();
}

/// One power cut: start an update, stop the machine after `requests_before` acknowledged requests plus the next
/// one sent and `delay` of run time, save the flash, boot it in a fresh QEMU. Returns the hidden count booted and
/// the estimate's bits.
fn cut_once(b: &Blobs, requests_before: usize, delay: Duration, index: usize) -> (Option<u8>, Option<u32>) {
    let socket = tmp(&format!("monitor-cut-{index}.sock"));
    let _ = std::fs::remove_file(&socket);
    let mut qemu = QemuSession::start_with(&options(&b.firmware, &b.old_path, Some(socket.clone()))).unwrap();
    let mut monitor = QemuMonitor::connect(&socket, Duration::from_secs(5)).unwrap();
    let all: Vec<Request> = requests(&b.new, 1).collect();
    for request in all.iter().take(requests_before) {
        loop {
            qemu.send(request).unwrap();
            match check_reply(request, &qemu.receive().unwrap()) {
                Step::Accepted | Step::Committed { .. } => break,
                Step::Other => continue,
                Step::Refused(e) => panic!("refused {request:?}: {e}"),
            }
        }
    }
    if let Some(next) = all.get(requests_before) {
        qemu.send(next).unwrap();
    }
    std::thread::sleep(delay);
    let image = tmp(&format!("cut-{index}.img"));
    save_flash(&mut monitor, &image);
    qemu.stop();
    let _ = std::fs::remove_file(&socket);
    let mut booted = QemuSession::start_with(&options(&b.firmware, &image, None)).unwrap();
    let hidden = hidden_of(booted.boot_status());
    let bits = hidden.map(|_| firmware_estimate(&mut booted, 1, &b.row));
    if hidden.is_none() {
        eprintln!(
            "cut {index}: boot status {:?}; image kept at {}",
            booted.boot_status(),
            image.display()
        );
    } else {
        let _ = std::fs::remove_file(&image);
    }
    booted.stop();
    (hidden, bits)
}

#[test]
fn a_power_cut_anywhere_in_an_update_boots_the_old_or_the_new_model() {
    let Some(b) = blobs("cuts") else {
        return;
    };
    let (old_bits, new_bits) = (host_estimate(&b.old, &b.row), host_estimate(&b.new, &b.row));
    let cuts: usize = std::env::var("INSIDEOUT_POWER_CUTS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(24);
    let total = requests(&b.new, 1).count();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x9047);
    let (mut old, mut new) = (0, 0);
    for index in 0..cuts {
        // Spread over the whole update, with extra weight on the commit (the last request), where the slot
        // becomes valid.
        let before = if index % 4 == 3 {
            total - 1
        } else {
            rng.random_range(0..=total)
        };
        let delay = Duration::from_micros(rng.random_range(0..3000));
        match cut_once(&b, before, delay, index) {
            (Some(4), Some(bits)) => {
                assert_eq!(bits, old_bits, "cut {index}: the old model, whole");
                old += 1;
            }
            (Some(15), Some(bits)) => {
                assert_eq!(bits, new_bits, "cut {index}: the new model, whole");
                new += 1;
            }
            other => panic!("cut {index} after {before} of {total} requests, {delay:?}: booted {other:?}"),
        }
    }
    println!("power cuts: {cuts} points, {old} booted the old model, {new} the new one, 0 neither, 0 a mix");
    assert_eq!(old + new, cuts);
    assert!(old > 0 && new > 0, "both outcomes occur: old {old}, new {new}");
}

/// `insideout flash-update`'s client (`insideout_cli::flash_update`) over the QEMU link: the update goes through,
/// and a file that is no blob is refused before anything is sent, naming the file.
#[test]
fn the_flash_update_command_updates_the_firmware_and_refuses_a_bad_file() {
    let Some(b) = blobs("cli") else {
        return;
    };
    let new_bits = host_estimate(&b.new, &b.row);
    let socket = tmp("monitor-cli.sock");
    let _ = std::fs::remove_file(&socket);
    let qemu = QemuSession::start_with(&options(&b.firmware, &b.old_path, Some(socket.clone()))).unwrap();
    let reader = qemu.link().unwrap();
    let mut writer = qemu.link().unwrap();
    let mut steps = 0;
    let outcome = insideout_cli::flash_update::update_over(
        reader,
        &mut writer,
        &b.new,
        Path::new("new.postcard"),
        Duration::from_secs(5),
        &mut |_, _| steps += 1,
    )
    .unwrap();
    assert_eq!((outcome.slot, outcome.sequence, outcome.lost_replies), (1, 1, 0));
    assert_eq!(outcome.build, b.firmware.spec.expected_build());
    assert_eq!(hidden_of(Some(outcome.before)), Some(4));
    assert_eq!(hidden_of(outcome.after), Some(15));
    let described = insideout_cli::flash_update::describe_model(&outcome.after.unwrap());
    let signed_suffix = if b.signed {
        format!(", signed, rollback version {ROLLBACK_VERSION}")
    } else {
        String::new()
    };
    assert_eq!(
        described,
        format!("bio set, 6-15-1, no input filter{signed_suffix}")
    );
    assert_eq!(steps, requests(&b.new, 0).count());
    println!(
        "flash-update client: {} bytes in {} requests, {:.3} s",
        b.new.len(),
        outcome.requests_sent,
        outcome.seconds
    );
    // The client's reader thread still holds the link and may take the next reply: check the flash by a reboot.
    let mut rebooted = reboot_from_flash(&b, qemu, &socket, "after-cli.img");
    assert_eq!(hidden_of(rebooted.boot_status()), Some(15));
    assert_eq!(firmware_estimate(&mut rebooted, 9, &b.row), new_bits);
    // A network for another sensory set than the firmware reads: refused before anything is written.
    let motor_only = sign_if(
        b.signed,
        fixtures::seeded_blob(SensorySet::MotorPosVel, 4, &fixtures::babbling(1.0, 17), 3),
    );
    let refused = insideout_cli::flash_update::update_over(
        rebooted.link().unwrap(),
        &mut rebooted.link().unwrap(),
        &motor_only,
        Path::new("motor-only.postcard"),
        Duration::from_secs(5),
        &mut |_, _| panic!("no update request may be sent"),
    )
    .expect_err("another set");
    let message = refused.to_string();
    assert!(
        message.contains("motor-only.postcard")
            && message.contains("reads the bio set")
            && message.contains("motor-pos-vel"),
        "{message}"
    );
    rebooted.stop();
    let not_a_blob = tmp("not-a-blob.postcard");
    std::fs::write(&not_a_blob, b"hello").unwrap();
    let err = insideout_cli::flash_update::read_blob(&not_a_blob)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("not-a-blob.postcard") && err.contains("not a weight blob"),
        "{err}"
    );
}

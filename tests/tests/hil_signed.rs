//! Signed updates on the firmware under QEMU (built with `signed-updates`, trusting the test key only): it boots a
//! signed image and refuses an unsigned one; over the link it refuses an unsigned image, an older rollback version,
//! another key's signature, a signature over other bytes and a cut-off signature, each with its reason and the old
//! model still serving, also after a reboot; a newer image commits and survives a reboot. And the verifier's cost:
//! the boot's SysTick ticks with and without a signature, in instructions by a profile's calibration (`-icount`).
//!
//! The power cut during a signed update is hil_update.rs's test under `INSIDEOUT_HIL_SIGNED=1` (./ci.sh runs it).

use std::path::{Path, PathBuf};
use std::time::Duration;

use estimator::signature::{key_id, public_key};
use estimator::SensorySet;
use firmware_example::update::UpdateError;
use firmware_example::{BlobFault, FrameError, ModelStatus, Reply, Request};
use insideout_tests::fixtures::{self, TEST_SIGNING_SECRET, UNTRUSTED_SIGNING_SECRET};
use insideout_tests::{Firmware, FirmwareSpec, HarnessError, QemuMonitor, QemuOptions, QemuSession};

const TIMEOUT: Duration = Duration::from_secs(60);
const FLASH_IMAGE_LEN: u32 = 2 * firmware_example::WEIGHT_BLOB_REGION_LEN;

fn tmp(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("hil_signed");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// The signed firmware, or `None` (said on stderr) on a board whose flash writes QEMU does not model.
fn signed_firmware() -> Option<Firmware> {
    assert!(insideout_tests::qemu_available(), "{}", HarnessError::QemuMissing);
    let spec = FirmwareSpec::for_host().unwrap_or_else(|e| panic!("{e}"));
    if !spec.board.updates_in_qemu() {
        eprintln!(
            "{}: QEMU does not model this board's flash writes",
            spec.board.name()
        );
        return None;
    }
    Some(Firmware::for_spec(spec.signed()).unwrap_or_else(|e| panic!("{e}")))
}

fn options(firmware: &Firmware, image: &Path, monitor: Option<PathBuf>) -> QemuOptions {
    let mut o = QemuOptions::new(firmware);
    o.blob = Some(image.to_path_buf());
    o.timeout = TIMEOUT;
    o.monitor = monitor;
    o
}

fn write(name: &str, bytes: &[u8]) -> PathBuf {
    let path = tmp(name);
    std::fs::write(&path, bytes).unwrap();
    path
}

fn row(babbling: &host_sim::Recording) -> Vec<f32> {
    SensorySet::BioInspired
        .signals()
        .iter()
        .map(|&s| babbling.signal(s)[400] as f32)
        .collect()
}

fn estimate_bits(qemu: &mut QemuSession, seq: u32, row: &[f32]) -> u32 {
    match qemu.estimate(seq, row).unwrap_or_else(|e| panic!("{e}")) {
        Ok((angle, _)) => angle.to_bits(),
        Err(e) => panic!("estimate refused: {e:?}"),
    }
}

fn rollback_version(status: Option<ModelStatus>) -> Option<u32> {
    match status {
        Some(ModelStatus::Ready { rollback_version, .. }) => rollback_version,
        other => panic!("no model: {other:?}"),
    }
}

fn reboot(firmware: &Firmware, qemu: QemuSession, socket: &Path, name: &str) -> QemuSession {
    let mut monitor = QemuMonitor::connect(socket, Duration::from_secs(5)).unwrap();
    let image = tmp(name);
    let _ = std::fs::remove_file(&image);
    monitor.stop_machine().unwrap();
    let address = firmware.spec.board.blob_address();
    monitor.save_memory(address, FLASH_IMAGE_LEN, &image).unwrap();
    qemu.stop();
    QemuSession::start_with(&options(firmware, &image, None)).unwrap()
}

#[test]
fn a_signed_firmware_boots_only_its_keys_images() {
    let Some(firmware) = signed_firmware() else {
        return;
    };
    let blob = fixtures::seeded_blob(SensorySet::BioInspired, 4, &fixtures::babbling(1.0, 17), 1);
    let signed = write(
        "boot-signed.blob",
        &fixtures::signed(&blob, 3, &TEST_SIGNING_SECRET),
    );
    let qemu = QemuSession::start_with(&options(&firmware, &signed, None)).unwrap();
    assert_eq!(rollback_version(qemu.boot_status()), Some(3));
    qemu.stop();
    for (name, image, fault) in [
        ("boot-unsigned.blob", blob.clone(), BlobFault::Unsigned),
        (
            "boot-stranger.blob",
            fixtures::signed(&blob, 3, &UNTRUSTED_SIGNING_SECRET),
            BlobFault::UnknownKey {
                key_id: key_id(&public_key(&UNTRUSTED_SIGNING_SECRET)),
            },
        ),
    ] {
        let qemu = QemuSession::start_with(&options(&firmware, &write(name, &image), None)).unwrap();
        assert_eq!(
            qemu.boot_status(),
            Some(ModelStatus::Invalid { error: fault }),
            "{name}"
        );
        qemu.stop();
    }
}

#[test]
fn bad_signed_updates_are_refused_with_their_reason_and_a_newer_one_commits() {
    let Some(firmware) = signed_firmware() else {
        return;
    };
    let babbling = fixtures::babbling(1.0, 17);
    let row = row(&babbling);
    let old = fixtures::signed(
        &fixtures::seeded_blob(SensorySet::BioInspired, 4, &babbling, 1),
        10,
        &TEST_SIGNING_SECRET,
    );
    let network = fixtures::seeded_blob(SensorySet::BioInspired, 15, &babbling, 2);
    let good = fixtures::signed(&network, 11, &TEST_SIGNING_SECRET);
    let mut changed_version = good.clone();
    changed_version[network.len() + 4] = 12;
    let mut other_bytes = good.clone();
    // A weight changed and the blob's CRC made right again: intact to the CRC, not to the signature.
    other_bytes[40] ^= 0x01;
    let crc = estimator::crc32(&other_bytes[..network.len() - 4]);
    other_bytes[network.len() - 4..network.len()].copy_from_slice(&crc.to_le_bytes());

    let socket = tmp("monitor-signed.sock");
    let _ = std::fs::remove_file(&socket);
    let mut qemu = QemuSession::start_with(&options(
        &firmware,
        &write("old.blob", &old),
        Some(socket.clone()),
    ))
    .unwrap();
    let serving = estimate_bits(&mut qemu, 1, &row);
    let cases = [
        ("unsigned", network.clone(), BlobFault::Unsigned),
        (
            "older version",
            fixtures::signed(&network, 9, &TEST_SIGNING_SECRET),
            BlobFault::Rollback {
                running: 10,
                offered: 9,
            },
        ),
        (
            "another key",
            fixtures::signed(&network, 11, &UNTRUSTED_SIGNING_SECRET),
            BlobFault::UnknownKey {
                key_id: key_id(&public_key(&UNTRUSTED_SIGNING_SECRET)),
            },
        ),
        ("changed version", changed_version, BlobFault::BadSignature),
        ("other bytes", other_bytes, BlobFault::BadSignature),
        (
            "cut-off signature",
            good[..good.len() - 8].to_vec(),
            BlobFault::Unsigned,
        ),
    ];
    for (k, (what, image, fault)) in cases.into_iter().enumerate() {
        match qemu.update(&image, 100 * (k as u32 + 1), &mut |_, _| {}) {
            Err(HarnessError::UpdateRefused {
                error: FrameError::Update(UpdateError::Invalid(refused)),
                ..
            }) => assert_eq!(refused, fault, "{what}"),
            other => panic!("{what}: {other:?}"),
        }
        assert_eq!(
            estimate_bits(&mut qemu, 2, &row),
            serving,
            "{what}: the old model serves"
        );
    }
    let mut rebooted = reboot(&firmware, qemu, &socket, "after-refusals.img");
    assert_eq!(rollback_version(rebooted.boot_status()), Some(10));
    assert_eq!(
        estimate_bits(&mut rebooted, 3, &row),
        serving,
        "the refusals left nothing bootable"
    );

    let report = rebooted.update(&good, 900, &mut |_, _| {}).unwrap();
    assert_eq!((report.slot, report.sequence), (1, 1));
    let new_bits = estimate_bits(&mut rebooted, 4, &row);
    assert_ne!(new_bits, serving);
    match rebooted.request(&Request::Status { seq: 5 }).unwrap() {
        Reply::Status { model, build, .. } => {
            assert_eq!(rollback_version(Some(model)), Some(11));
            assert_eq!((build.trusted_keys, build.allows_rollback), (1, false));
        }
        other => panic!("{other:?}"),
    }
    rebooted.stop();
}

/// The boot's SysTick ticks, from the console line `firmware-example: boot took N SysTick ticks`.
fn boot_ticks(console: &str) -> u64 {
    console
        .lines()
        .find_map(|l| l.strip_prefix("firmware-example: boot took "))
        .and_then(|rest| rest.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no boot time on the console: {console}"))
}

/// Boots `image` on `firmware` under `-icount`; the boot's instructions (its ticks by a profile's calibration) and
/// the profile's peak stack (the boot's included).
fn boot_cost(firmware: &Firmware, image: &Path, row: &[f32]) -> (f64, u32) {
    let mut o = options(firmware, image, None);
    o.icount_shift = Some(3);
    let mut qemu = QemuSession::start_with(&o).unwrap();
    let reply = qemu
        .request(&Request::Profile {
            seq: 1,
            sensors: heapless::Vec::from_slice(row).unwrap(),
            repetitions: 1,
        })
        .unwrap();
    let Reply::Profile(report) = reply else {
        panic!("{reply:?}")
    };
    // The console is collected by a thread of the harness: wait for the line rather than race it.
    let started = std::time::Instant::now();
    let mut console = qemu.console();
    while !console.contains("boot took") && started.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(20));
        console = qemu.console();
    }
    let ticks = boot_ticks(&console);
    qemu.stop();
    let per_tick = f64::from(report.calibration_instructions) / f64::from(report.calibration_ticks);
    (ticks as f64 * per_tick, report.peak_stack_bytes)
}

#[test]
fn the_verifier_costs_its_instructions_once_per_boot_and_fits_the_stack() {
    let Some(signed_fw) = signed_firmware() else {
        return;
    };
    let plain_fw = Firmware::locate().unwrap_or_else(|e| panic!("{e}"));
    let babbling = fixtures::babbling(1.0, 17);
    let row = row(&babbling);
    let blob = fixtures::seeded_blob(SensorySet::BioInspired, 15, &babbling, 2);
    let unsigned = write("cost-unsigned.blob", &blob);
    let signed = write(
        "cost-signed.blob",
        &fixtures::signed(&blob, 1, &TEST_SIGNING_SECRET),
    );
    let (plain_instructions, plain_stack) = boot_cost(&plain_fw, &unsigned, &row);
    let (signed_instructions, signed_stack) = boot_cost(&signed_fw, &signed, &row);
    let verify = signed_instructions - plain_instructions;
    println!(
        "boot of a 6-15-1 blob on {}: {plain_instructions:.0} instructions unsigned, {signed_instructions:.0} \
         signed (verification ≈ {verify:.0}); peak stack {plain_stack} B unsigned, {signed_stack} B signed",
        signed_fw.spec.board.name()
    );
    // An Ed25519 verification is a double scalar multiplication over 255-bit field elements: far more work than
    // the boot's CRC scan and decode, and more stack; a signed build has 16 KiB of RAM (board_build.rs), of which
    // the control firmware's data and bss take 4.9 KiB, leaving 11 KiB for the deepest stack.
    assert!(
        verify > plain_instructions,
        "verification {verify:.0} instructions"
    );
    assert!(
        signed_stack > plain_stack && signed_stack <= 11 * 1024,
        "{signed_stack} B"
    );
}

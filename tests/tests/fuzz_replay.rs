//! Replays the committed fuzz inputs on stable: every file of `tests/fuzz/corpus/<target>/` (the seeds and the
//! minimised corpus of the fuzz runs) and `tests/fuzz/regressions/<target>/` (every input a run ever found to
//! fail) through the same checks the cargo-fuzz targets run (`insideout_tests::fuzz_checks`). A regression fails
//! `cargo test` (and so `./ci.sh`) without nightly. Fuzzing itself: `tests/fuzz/README.md`.

use std::path::{Path, PathBuf};

use insideout_tests::fuzz_checks;

fn fuzz_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz")
}

/// Runs `check` on every committed input of `target`; returns how many there were.
fn replay(target: &str, check: fn(&[u8])) -> usize {
    let mut count = 0;
    for kind in ["corpus", "regressions"] {
        let dir = fuzz_dir().join(kind).join(target);
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        let mut paths: Vec<PathBuf> = entries
            .map(|e| e.unwrap().path())
            .filter(|p| p.is_file())
            .collect();
        paths.sort();
        for path in paths {
            let bytes = std::fs::read(&path).unwrap();
            let outcome = std::panic::catch_unwind(|| check(&bytes));
            assert!(outcome.is_ok(), "{target}: {} fails the check", path.display());
            count += 1;
        }
    }
    count
}

#[test]
fn blob_inputs_replay() {
    let n = replay("blob", fuzz_checks::blob);
    assert!(n >= 5, "only {n} blob inputs committed");
}

#[test]
fn frame_inputs_replay() {
    let n = replay("frames", fuzz_checks::frames);
    assert!(n >= 5, "only {n} frame inputs committed");
}

#[test]
fn csv_inputs_replay() {
    let n = replay("csv", fuzz_checks::csv);
    assert!(n >= 5, "only {n} CSV inputs committed");
}

#[test]
fn update_inputs_replay() {
    let n = replay("update", fuzz_checks::update);
    assert!(n >= 3, "only {n} update inputs committed");
}

#[test]
fn signed_inputs_replay() {
    let n = replay("signed", fuzz_checks::signed);
    assert!(n >= 3, "only {n} signed-image inputs committed");
}

#[test]
fn the_signed_check_accepts_the_genuine_images_only() {
    let genuine = fuzz_checks::genuine_signed_images();
    assert!(genuine.iter().all(|image| fuzz_checks::signed_accepts(image)));
    let mut forged = genuine[1].clone();
    let last = forged.len() - 1;
    forged[last] ^= 1;
    assert!(!fuzz_checks::signed_accepts(&forged));
}

/// Writes the seed inputs (`seed-*` files) of the three corpora: the golden blob and trained blobs of every set,
/// frames of every request and reply kind, small simulator CSVs. Run by hand when the formats change:
/// `cargo test -p insideout-tests --test fuzz_replay -- --ignored write_seed_corpus`.
#[test]
#[ignore = "writes tests/fuzz/corpus/*/seed-*"]
fn write_seed_corpus() {
    use estimator::SensorySet;
    use firmware_example::protocol::{encode_frame, MAX_FRAME_LEN};
    use firmware_example::{Reply, Request};
    use insideout_tests::fixtures;

    let write = |target: &str, name: &str, bytes: &[u8]| {
        let dir = fuzz_dir().join("corpus").join(target);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join(format!("seed-{name}")), bytes).unwrap();
    };
    for (k, image) in insideout_tests::fuzz_checks::genuine_signed_images()
        .iter()
        .enumerate()
    {
        write("signed", &format!("image-{k}"), image);
        write("signed", &format!("truncated-{k}"), &image[..image.len() - 1]);
    }
    let golden = std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../estimator/tests/fixtures/golden-v1.blob"),
    )
    .unwrap();
    write("blob", "golden-v1", &golden);
    let golden_v2 = std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../estimator/tests/fixtures/golden-v2.blob"),
    )
    .unwrap();
    write("blob", "golden-v2", &golden_v2);
    let babbling = fixtures::babbling(1.0, 3);
    for (set, hidden) in [
        (SensorySet::BioInspired, 15),
        (SensorySet::AllAvailable, 4),
        (SensorySet::MotorPosVel, 2),
        (SensorySet::AllMotor, 1),
    ] {
        let blob = fixtures::seeded_blob(set, hidden, &babbling, 5);
        write("blob", &format!("{}-{hidden}", set.cli_name()), &blob);
        // The blob region as flash holds it: the blob, then erased bytes.
        let mut region = blob.clone();
        region.extend(std::iter::repeat_n(0xff_u8, 64));
        write("blob", &format!("{}-{hidden}-region", set.cli_name()), &region);
    }
    let sensors = heapless::Vec::from_slice(&[3.1_f32, 0.5, -2.0, 0.1, 120.0, 95.5]).unwrap();
    let requests = [
        Request::Estimate {
            seq: 1,
            sensors: sensors.clone(),
        },
        Request::Status { seq: 2 },
        Request::Profile {
            seq: 3,
            sensors,
            repetitions: 10,
        },
        Request::ResetInputFilter { seq: 4 },
    ];
    let mut stream = Vec::new();
    for (k, request) in requests.iter().enumerate() {
        let mut out = [0_u8; MAX_FRAME_LEN + 1];
        let frame = encode_frame(request, &mut out).unwrap();
        write("frames", &format!("request-{k}"), frame);
        stream.extend_from_slice(frame);
    }
    let reply = Reply::Estimate {
        seq: 7,
        joint_angle_rad: 2.5,
        extrapolating: false,
    };
    let mut out = [0_u8; 4 * MAX_FRAME_LEN];
    let frame = encode_frame(&reply, &mut out).unwrap();
    write("frames", "reply-estimate", frame);
    stream.extend_from_slice(frame);
    write("frames", "stream", &stream);
    let full = babbling.to_table();
    let table = host_sim::SignalTable::from_columns(
        full.names()
            .iter()
            .map(|n| (n.clone(), full.column(n).unwrap()[..30].to_vec()))
            .collect(),
    )
    .unwrap();
    let csv = table.to_csv_bytes("seed.csv").unwrap();
    write("csv", "babble", &csv);
    let text = String::from_utf8(csv.clone()).unwrap();
    write("csv", "babble-crlf", text.replace('\n', "\r\n").as_bytes());
    let mut mapped = String::from(
        "{\"time_s\": {\"column\": \"t\", \"unit\": \"ms\"}, \"motor1_angle_rad\": {\"column\": \"enc1\", \"counts_per_rev\": 4096}}\n",
    );
    mapped.push_str("t,enc1,joint_angle_rad\n0,10,3.1\n1,12,3.1\n2,15,3.2\n");
    write("csv", "mapped", mapped.as_bytes());
    write(
        "csv",
        "exclude",
        b"time_s,joint_angle_rad,exclude\n0,3,0\n0.001,3.1,1\n0.002,3.2,0\n",
    );
    write(
        "csv",
        "bad-time",
        b"time_s,joint_angle_rad\n0,3\n0.001,3\n0.0015,3\n",
    );
    // Update operations: begin, the real blob's chunks in order (32-byte offsets), commit; cut short; commit first.
    let mut whole = vec![0_u8];
    for k in 0..8_u16 {
        let offset = k * 32;
        whole.extend_from_slice(&[1, offset as u8, (offset >> 8) as u8, 32]);
    }
    whole.push(2);
    write("update", "whole", &whole);
    write("update", "cut", &whole[..whole.len() / 2]);
    write("update", "commit-first", &[2, 0, 1, 0, 0, 32, 2]);
}

//! The properties the fuzz targets (`tests/fuzz/`, cargo-fuzz) check on arbitrary input, shared with the stable
//! corpus replay (`tests/tests/fuzz_replay.rs`, run by `cargo test`). Each function must return normally on every
//! input: a panic (including a failed assertion) is a finding.

use std::path::Path;

use estimator::SensorySet;
use firmware_example::protocol::{
    decode_frame, encode_frame, FrameAccumulator, Pushed, FRAME_CRC_LEN, MAX_FRAME_LEN, MAX_PAYLOAD_LEN,
};
use firmware_example::{Reply, Request};
use host_sim::SignalTable;
use trainer::recorded::{ColumnMap, LogData};

/// Blob decoding (`estimator::decode`, `inspect`, the firmware's flash-region scan): never panics; a blob that
/// decodes re-encodes to one that decodes to the same model, and the model estimates without panicking.
pub fn blob(data: &[u8]) {
    let _ = estimator::inspect(data);
    let _ = firmware_example::flash::decode_region::<{ SensorySet::MAX_INPUTS }, 32>(data, None);
    let Ok(model) = estimator::decode::<{ SensorySet::MAX_INPUTS }, 64>(data) else {
        return;
    };
    let (inputs, hidden) = (model.network.inputs(), model.network.hidden());
    let mut out = vec![0_u8; estimator::max_encoded_len(inputs, hidden)];
    let len = model
        .encode(&mut out)
        .expect("a decoded model re-encodes into max_encoded_len bytes");
    let again: estimator::Model<{ SensorySet::MAX_INPUTS }, 64> =
        estimator::decode(&out[..len]).expect("a re-encoded blob decodes");
    // Compared as bytes (a NaN in the provenance would make the models unequal to themselves).
    let mut out_again = vec![0_u8; out.len()];
    let len_again = again.encode(&mut out_again).expect("re-encodes");
    assert_eq!(
        &out_again[..len_again],
        &out[..len],
        "encode ∘ decode is the identity on encoded blobs"
    );
    let (lo, hi) = (
        model.network.input_min().to_vec(),
        model.network.input_max().to_vec(),
    );
    for t in [0.0_f32, 0.5, 1.0, -3.0, 4.0] {
        let x: Vec<f32> = lo.iter().zip(&hi).map(|(&a, &b)| a + t * (b - a)).collect();
        let _ = model.estimate(&x);
    }
}

/// The firmware's link decoder: bytes through the frame accumulator, each frame decoded as a `Request` (and, as
/// the host harness does, as a `Reply`), and each zero-free piece of the input decoded as a payload with a valid
/// CRC-32. Never panics; a request or reply that decodes re-encodes and decodes to itself.
pub fn frames(data: &[u8]) {
    let mut accumulator = FrameAccumulator::<MAX_FRAME_LEN>::new();
    for &byte in data {
        let Pushed::Frame(frame) = accumulator.push(byte) else {
            continue;
        };
        let mut copy = frame.to_vec();
        if let Ok(request) = decode_frame::<Request>(frame) {
            round_trip(&request);
        }
        if let Ok(reply) = decode_frame::<Reply>(&mut copy) {
            round_trip(&reply);
        }
    }
    // Random frames almost never carry a matching CRC-32: also decode each piece of the input as a payload with its
    // CRC appended, so the postcard decoding behind the CRC is fuzzed too.
    for piece in data
        .split(|&b| b == 0)
        .filter(|p| !p.is_empty() && p.len() <= MAX_PAYLOAD_LEN - FRAME_CRC_LEN)
    {
        let mut payload = piece.to_vec();
        payload.extend_from_slice(&estimator::crc32(piece).to_le_bytes());
        let mut frame = [0_u8; 2 * MAX_FRAME_LEN];
        let Ok(n) = firmware_example::cobs::try_encode(&payload, &mut frame) else {
            continue;
        };
        let mut reply_frame = frame[..n].to_vec();
        if let Ok(request) = decode_frame::<Request>(&mut frame[..n]) {
            round_trip(&request);
        }
        if let Ok(reply) = decode_frame::<Reply>(&mut reply_frame) {
            round_trip(&reply);
        }
    }
}

/// A decoded message encodes to a frame that decodes to a message with the same encoding (compared as bytes: NaN
/// sensor values are legal on the wire and unequal to themselves).
fn round_trip<T: serde::Serialize + serde::de::DeserializeOwned>(message: &T) {
    let mut out = [0_u8; 4 * MAX_FRAME_LEN];
    let Ok(first) = encode_frame(message, &mut out) else {
        return;
    };
    let first = first.to_vec();
    let mut body = first[..first.len() - 1].to_vec();
    let decoded: T = decode_frame(&mut body).expect("a re-encoded frame decodes");
    let mut out_again = [0_u8; 4 * MAX_FRAME_LEN];
    let again = encode_frame(&decoded, &mut out_again).expect("and encodes again");
    assert_eq!(again, &first[..], "decode ∘ encode keeps the frame");
}

/// The CSV import of `train --data` / `evaluate --data`: the table parser, the column map (the input's first line,
/// if it is JSON, is tried as a map) and the log checks for every sensory set. Never panics; a table that parses
/// writes back to bytes that parse to the same table.
pub fn csv(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let path = Path::new("fuzz.csv");
    let (map_line, csv_text) = match text.split_once('\n') {
        Some((first, rest)) if first.starts_with('{') => (Some(first), rest),
        _ => (None, text),
    };
    let Ok(mut table) = SignalTable::from_csv_text(csv_text, path) else {
        return;
    };
    if let Ok(bytes) = table.to_csv_bytes(path) {
        let written = String::from_utf8(bytes).expect("the writer writes UTF-8");
        let again = SignalTable::from_csv_text(&written, path).expect("a written table parses");
        assert_eq!(again, table, "parse ∘ write is the identity");
    }
    if let Some(map) = map_line.and_then(|line| serde_json::from_str::<ColumnMap>(line).ok()) {
        match map.apply(Path::new("map.json"), path, &table) {
            Ok(mapped) => table = mapped,
            Err(_) => return,
        }
    }
    for set in SensorySet::ALL {
        let _ = LogData::from_table(path, set, &table);
    }
}

/// The firmware's update state machine (`firmware_example::update`, as `fw/blob.rs` drives it) on a RAM NOR
/// flash, driven by the input as a sequence of operations (begin, chunk, commit, each with fuzzed fields; chunks
/// carry either the input's bytes or a real blob's), at most 64 of them. Never panics; a boot after every commit,
/// every 4th operation and at the end finds a model, and it is the original one or one that was committed.
pub fn update(data: &[u8]) {
    use firmware_example::slots::{boot_into, SlotHeader, SLOT_COUNT, SLOT_HEADER_LEN, SLOT_LEN};
    use firmware_example::update::{RamNorFlash, Updater, CHUNK_LEN};
    use firmware_example::UpdatePolicy;
    type Model = estimator::Model<{ SensorySet::MAX_INPUTS }, 32>;
    let (old, new) = update_blobs();
    let mut flash = RamNorFlash::<{ SLOT_COUNT * SLOT_LEN }>::erased();
    // Slot A holds the old blob under a slot header (a bare blob boots too, but its CRC scan over the whole slot
    // would slow the target down; the `blob` target covers that path).
    let header = SlotHeader::for_blob(0, old).to_bytes();
    flash.bytes[..SLOT_HEADER_LEN].copy_from_slice(&header);
    flash.bytes[SLOT_HEADER_LEN..SLOT_HEADER_LEN + old.len()].copy_from_slice(old);
    let mut model = Model::empty();
    // Decoded models hold only finite weights, so `==` compares them fully.
    let mut known: Vec<Model> = vec![estimator::decode::<{ SensorySet::MAX_INPUTS }, 32>(old).unwrap()];
    let mut live = boot_into(
        [&flash.bytes[..SLOT_LEN], &flash.bytes[SLOT_LEN..]],
        None,
        &UpdatePolicy::ACCEPT_UNSIGNED,
        &mut model,
    )
    .expect("boots");
    let mut updater = Updater::new();
    let mut bytes = data.iter().copied();
    let mut next = || bytes.next();
    // At most 64 operations an input (longer inputs add nothing the fuzzer cannot reach by splitting them).
    let mut ops = 0;
    while let Some(op) = next() {
        ops += 1;
        if ops > 64 {
            break;
        }
        let word =
            |a: Option<u8>, b: Option<u8>| u32::from(a.unwrap_or(0)) | (u32::from(b.unwrap_or(0)) << 8);
        match op % 4 {
            0 => {
                // Begin: the real new blob's length and CRC, or fuzzed ones.
                let fuzzed = op & 0x80 != 0;
                let (length, crc) = if fuzzed {
                    (
                        word(next(), next()),
                        word(next(), next()) | (word(next(), next()) << 16),
                    )
                } else {
                    (new.len() as u32, estimator::crc32(new))
                };
                let _ = updater.begin(&mut flash, 1 - live.slot, length, crc);
            }
            1 => {
                let offset = word(next(), next()) % 1024;
                let len = usize::from(next().unwrap_or(0)) % (CHUNK_LEN + 1);
                let chunk: Vec<u8> = if op & 0x80 != 0 {
                    (0..len).map(|_| next().unwrap_or(0)).collect()
                } else {
                    let start = (offset as usize).min(new.len());
                    new[start..(start + len).min(new.len())].to_vec()
                };
                let _ = updater.chunk(&mut flash, offset, &chunk);
            }
            2 => {
                if let Ok(arrived) = updater.finish() {
                    let start = arrived.slot * SLOT_LEN + SLOT_HEADER_LEN;
                    let blob = flash.bytes[start..start + arrived.length as usize].to_vec();
                    let mut spare = Model::empty();
                    if estimator::blob::decode_into(&blob, None, &mut spare).is_ok() {
                        let header = SlotHeader::for_blob(live.sequence.wrapping_add(1), &blob);
                        updater
                            .write_header(&mut flash, arrived.slot, &header)
                            .expect("the header is written");
                        known.push(spare);
                    }
                }
            }
            _ => {}
        }
        // A power cut after this operation: the boot must find a whole model (checked after every commit and every
        // 4th operation, to keep the target fast; and at the end).
        if op % 4 == 2 || ops % 4 == 0 {
            live = boot_into(
                [&flash.bytes[..SLOT_LEN], &flash.bytes[SLOT_LEN..]],
                None,
                &UpdatePolicy::ACCEPT_UNSIGNED,
                &mut model,
            )
            .expect("after any operation a slot boots");
            assert!(known.contains(&model), "the booted model was never committed");
        }
    }
    boot_into(
        [&flash.bytes[..SLOT_LEN], &flash.bytes[SLOT_LEN..]],
        None,
        &UpdatePolicy::ACCEPT_UNSIGNED,
        &mut model,
    )
    .expect("a slot boots at the end");
    assert!(known.contains(&model), "the booted model was never committed");
}

/// Two small valid blobs (4-2-1 and 4-3-1, motor position and velocity), built once.
fn update_blobs() -> (&'static [u8], &'static [u8]) {
    static BLOBS: std::sync::OnceLock<(Vec<u8>, Vec<u8>)> = std::sync::OnceLock::new();
    let (a, b) = BLOBS.get_or_init(|| {
        let make = |hidden: usize, scale: f32| {
            let inputs = 4;
            let w1: Vec<f32> = (0..inputs * hidden)
                .map(|k| scale * (k as f32 * 0.37).sin())
                .collect();
            let b1: Vec<f32> = (0..hidden).map(|k| 0.1 * k as f32).collect();
            let w2: Vec<f32> = (0..hidden).map(|k| 0.5 - 0.2 * k as f32).collect();
            let weights = estimator::NetworkWeights {
                inputs,
                hidden,
                input_min: &[-1.0; 4],
                input_max: &[1.0; 4],
                target_min_rad: 1.5,
                target_max_rad: 4.7,
                w1: &w1,
                b1: &b1,
                w2: &w2,
                b2: 0.01,
            };
            let mut out = vec![0u8; estimator::max_encoded_len(inputs, hidden)];
            let n = estimator::encode(
                SensorySet::MotorPosVel,
                &weights,
                &Default::default(),
                None,
                &mut out,
            )
            .unwrap();
            out.truncate(n);
            out
        };
        (make(2, 1.0), make(3, 0.5))
    });
    (a, b)
}

/// The signed images the `signed` target's inputs start from: the two update blobs signed by the test key at
/// rollback versions 9 (older than the running 10) and 11 (newer), in that order.
pub fn genuine_signed_images() -> &'static [Vec<u8>; 2] {
    static IMAGES: std::sync::OnceLock<[Vec<u8>; 2]> = std::sync::OnceLock::new();
    IMAGES.get_or_init(|| {
        let (old, new) = update_blobs();
        let secret = &crate::fixtures::TEST_SIGNING_SECRET;
        [
            crate::fixtures::signed(old, SIGNED_RUNNING_VERSION - 1, secret),
            crate::fixtures::signed(new, SIGNED_RUNNING_VERSION + 1, secret),
        ]
    })
}

/// The rollback version of the model the `signed` target's firmware runs.
pub const SIGNED_RUNNING_VERSION: u32 = 10;

/// A firmware trusting the test key only, refusing rollbacks, running version [`SIGNED_RUNNING_VERSION`]
/// (`firmware_example::signing`, as boot and `UpdateCommit` apply it), on every input: never panics; accepts only
/// a genuine image byte for byte, and lets through the rollback check only one not older than the running model;
/// whatever it accepts decodes. Each input is also checked as a forger would send it: its last 80 bytes given the
/// trailer's magic and the bytes before them their own CRC-32 again, so that every mutation of a blob byte, the
/// version or the key id reaches the signature check instead of stopping at the CRC.
pub fn signed(data: &[u8]) {
    let _ = signed_accepts(data);
    let trailer_len = estimator::signature::TRAILER_LEN;
    let Some(blob_len) = data.len().checked_sub(trailer_len) else {
        return;
    };
    if blob_len < estimator::blob::HEADER_LEN + estimator::blob::CRC_LEN {
        return;
    }
    let mut forged = data.to_vec();
    forged[blob_len..blob_len + 4].copy_from_slice(&estimator::signature::SIGNATURE_MAGIC);
    let crc = estimator::crc32(&forged[..blob_len - 4]);
    forged[blob_len - 4..blob_len].copy_from_slice(&crc.to_le_bytes());
    let _ = signed_accepts(&forged);
}

/// [`signed`], saying whether the policy accepted `data`.
pub fn signed_accepts(data: &[u8]) -> bool {
    use firmware_example::UpdatePolicy;
    static KEYS: std::sync::OnceLock<[[u8; 32]; 1]> = std::sync::OnceLock::new();
    let keys = KEYS.get_or_init(|| {
        [estimator::signature::public_key(
            &crate::fixtures::TEST_SIGNING_SECRET,
        )]
    });
    let policy = UpdatePolicy::signed(keys, false);
    let Ok(accepted) = policy.check(data) else {
        return false;
    };
    let genuine = genuine_signed_images();
    assert!(
        genuine.iter().any(|image| image.as_slice() == data),
        "an image that is not a genuine signed image was accepted"
    );
    let rollback = policy.check_rollback(Some(SIGNED_RUNNING_VERSION), accepted.rollback_version);
    assert_eq!(
        rollback.is_ok(),
        data == genuine[1].as_slice(),
        "only the newer image passes the rollback check"
    );
    estimator::decode::<{ SensorySet::MAX_INPUTS }, 32>(accepted.blob).expect("an accepted image decodes");
    true
}

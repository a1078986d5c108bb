//! Test fixtures shared by the HIL tests and the HIL measurement example: a weight blob, sensor windows of the four
//! test movements, helpers to corrupt blobs.

use std::path::{Path, PathBuf};

use estimator::{NetworkWeights, Provenance, SensorySet};
use host_sim::{babble, simulate_movement, BabblingConfig, Movement, MovementConfig, Recording};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The host estimator at the trainer's capacity (the firmware holds up to 32 hidden units, the host 64).
pub type HostModel = trainer::HostModel;

/// A weight blob and the model it decodes to on the host.
#[derive(Debug, Clone)]
pub struct BlobFixture {
    /// The encoded blob, as `insideout train` would write it.
    pub bytes: Vec<u8>,
    /// Its decoding on the host.
    pub model: HostModel,
}

impl BlobFixture {
    /// Decodes `bytes` on the host.
    pub fn from_bytes(bytes: Vec<u8>) -> Result<Self, estimator::BlobError> {
        let model = estimator::decode(&bytes)?;
        Ok(BlobFixture { bytes, model })
    }

    /// Writes the blob to `path` (for QEMU's `-device loader`) and returns the path.
    pub fn write_to(&self, path: &Path) -> std::io::Result<PathBuf> {
        write_blob(&self.bytes, path)
    }
}

/// Writes `bytes` to `path`, creating its directory.
pub fn write_blob(bytes: &[u8], path: &Path) -> std::io::Result<PathBuf> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    std::fs::write(path, bytes)?;
    Ok(path.to_path_buf())
}

/// A network trained by the trainer's pipeline (motor babbling, then Levenberg–Marquardt) on a short babbling run
/// with a reduced epoch limit, so that it trains in seconds: `insideout train` at small settings. Also returns the
/// babbling record it was trained on.
pub fn trained_blob(
    set: SensorySet,
    hidden: usize,
    babbling_seconds: f64,
    epochs: usize,
    seed: u64,
) -> Result<(BlobFixture, Recording), trainer::pipeline::PipelineError> {
    let request = trainer::pipeline::TrainRequest {
        sensory_set: set,
        hidden,
        babbling_seconds,
        seed,
        lm: trainer::lm::LmConfig {
            epochs,
            ..trainer::lm::LmConfig::default()
        },
        ..trainer::pipeline::TrainRequest::default()
    };
    let (babbling, trained) = trainer::pipeline::train_model(&request, &mut |_| {})?;
    Ok((
        BlobFixture {
            bytes: trained.blob,
            model: trained.model,
        },
        babbling.recording,
    ))
}

/// The same network as `blob` behind an input low-pass of time constant `time_constant_s` at 1 ms (a version-2
/// blob, as `insideout train --input-lowpass` writes it).
pub fn with_input_lowpass(blob: &BlobFixture, time_constant_s: f32) -> BlobFixture {
    let mut model = blob.model.clone();
    model.input_filter = estimator::InputLowPass::new(time_constant_s, 1e-3);
    assert!(model.input_filter.is_some(), "a valid low-pass");
    let mut bytes = vec![0u8; estimator::max_encoded_len(model.network.inputs(), model.network.hidden())];
    let n = model.encode(&mut bytes).expect("a decoded model re-encodes");
    bytes.truncate(n);
    BlobFixture { bytes, model }
}

/// A blob for `set` with `hidden` units whose input and target ranges come from `babbling` (mapminmax over the
/// whole record, SPEC §6.3) and whose weights are drawn U[−1, 1] from a ChaCha8 seeded with `seed` (the paper's
/// initialisation, SPEC §9.1): an untrained but well-scaled network, enough for bit-identity and error-path tests.
pub fn seeded_blob(set: SensorySet, hidden: usize, babbling: &Recording, seed: u64) -> Vec<u8> {
    scaled_seeded_blob(set, hidden, babbling, seed, 1.0)
}

/// [`seeded_blob`] with the input weights and hidden biases drawn U[−`scale`, `scale`] instead: with a large scale
/// many hidden units saturate (|a| beyond the rational tanh's ±9 cut-off), which exercises that path.
pub fn scaled_seeded_blob(
    set: SensorySet,
    hidden: usize,
    babbling: &Recording,
    seed: u64,
    scale: f32,
) -> Vec<u8> {
    let (input_min, input_max): (Vec<f32>, Vec<f32>) = set
        .signals()
        .iter()
        .map(|&s| {
            let column = babbling.signal(s);
            let min = column.iter().copied().fold(f64::INFINITY, f64::min);
            let max = column.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            (min as f32, max as f32)
        })
        .unzip();
    let angles = babbling.joint_angle_rad();
    let target_min = angles.iter().copied().fold(f64::INFINITY, f64::min) as f32;
    let target_max = angles.iter().copied().fold(f64::NEG_INFINITY, f64::max) as f32;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut draw = |n: usize| -> Vec<f32> { (0..n).map(|_| rng.random_range(-1.0f32..=1.0)).collect() };
    let inputs = set.input_count();
    let w1: Vec<f32> = draw(hidden * inputs).iter().map(|w| w * scale).collect();
    let b1: Vec<f32> = draw(hidden).iter().map(|b| b * scale).collect();
    let w2 = draw(hidden);
    let b2 = draw(1)[0];
    encode_weights(
        set,
        &NetworkWeights {
            inputs,
            hidden,
            input_min: &input_min,
            input_max: &input_max,
            target_min_rad: target_min,
            target_max_rad: target_max,
            w1: &w1,
            b1: &b1,
            w2: &w2,
            b2,
        },
        &Provenance {
            seed,
            ..Provenance::default()
        },
    )
}

/// Encodes `weights` as a blob (panics on weights the estimator refuses: fixtures are meant to be valid).
pub fn encode_weights(set: SensorySet, weights: &NetworkWeights<'_>, provenance: &Provenance) -> Vec<u8> {
    let mut out = vec![0u8; estimator::max_encoded_len(weights.inputs, weights.hidden)];
    let n = estimator::encode(set, weights, provenance, None, &mut out).expect("fixture weights encode");
    out.truncate(n);
    out
}

/// Recomputes a blob's trailing CRC-32 after its body was edited, so that the edit reaches the body checks.
pub fn reseal(blob: &mut [u8]) {
    let n = blob.len();
    let crc = estimator::crc32(&blob[..n - 4]);
    blob[n - 4..].copy_from_slice(&crc.to_le_bytes());
}

/// A short babbling run (the plant of the main experiment).
pub fn babbling(duration_s: f64, seed: u64) -> Recording {
    babble(&BabblingConfig {
        duration_s,
        seed,
        ..BabblingConfig::default()
    })
    .expect("babbling accepted")
    .recording
}

/// A contiguous window of one test movement's scored samples.
#[derive(Debug, Clone)]
pub struct MovementWindow {
    /// Which movement.
    pub movement: Movement,
    /// The window's samples (a [`Recording`] of `len` samples, from the middle of the scored part).
    pub recording: Recording,
}

impl MovementWindow {
    /// The sensor values of each sample, in the order of `set` (f32, as sent to the firmware).
    pub fn sensor_rows(&self, set: SensorySet) -> Vec<Vec<f32>> {
        let columns: Vec<&[f64]> = set.signals().iter().map(|&s| self.recording.signal(s)).collect();
        (0..self.recording.len())
            .map(|k| columns.iter().map(|c| c[k] as f32).collect())
            .collect()
    }
}

/// `len` samples from the middle of each of the four test movements (main experiment, seed `seed`).
pub fn movement_windows(len: usize, seed: u64) -> Vec<MovementWindow> {
    Movement::ALL
        .iter()
        .map(|&movement| {
            let run = simulate_movement(&MovementConfig::main(movement, seed)).expect("movement simulates");
            let mut recording = run.recording;
            let n = recording.len();
            let start = n.saturating_sub(len) / 2;
            let keep: Vec<bool> = (0..n).map(|k| (start..start + len).contains(&k)).collect();
            recording.retain(&keep);
            MovementWindow { movement, recording }
        })
        .collect()
}

/// A portable xorshift32 stream of uniform draws in [0, 1] from `seed` (non-zero), for test inputs.
pub fn uniform_stream(seed: u32) -> impl FnMut() -> f32 {
    let mut state = seed;
    move || {
        state ^= state << 13;
        state ^= state >> 17;
        state ^= state << 5;
        state as f32 / u32::MAX as f32
    }
}

/// The secret key the HIL tests sign with (`FirmwareSpec::signed` firmware trusts its public key). A test key in
/// a public repository: never build a firmware for a robot with it.
pub const TEST_SIGNING_SECRET: [u8; 32] = *b"insideout HIL test key, not real";

/// Another key, which the signed test firmware does not trust.
pub const UNTRUSTED_SIGNING_SECRET: [u8; 32] = *b"insideout untrusted HIL test key";

/// [`TEST_SIGNING_SECRET`]'s public key in hex, as `INSIDEOUT_UPDATE_KEYS` takes it.
pub fn test_signing_public_key_hex() -> String {
    estimator::signature::public_key(&TEST_SIGNING_SECRET)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// `blob` signed by `secret` at `rollback_version`.
pub fn signed(blob: &[u8], rollback_version: u32, secret: &[u8; 32]) -> Vec<u8> {
    let mut out = vec![0u8; blob.len() + estimator::signature::TRAILER_LEN];
    let len = estimator::signature::sign(blob, rollback_version, secret, &mut out).expect("a blob to sign");
    out.truncate(len);
    out
}

/// `tests/fixtures/every-path.blob`: the main job's network (`insideout train --seed 0`: bio-inspired, 15 hidden
/// units, 15 s of babbling) trained behind a 1.5 ms input low-pass (`--input-lowpass 1.5`), the blob every estimate
/// path is checked on (`tests/every_path.rs`, the HIL tests, the Python package's tests).
pub fn every_path_blob_path() -> PathBuf {
    crate::workspace_root().join("tests/fixtures/every-path.blob")
}

/// [`every_path_blob_path`]'s blob, decoded on the host.
pub fn every_path_blob() -> BlobFixture {
    let bytes = std::fs::read(every_path_blob_path()).expect("read tests/fixtures/every-path.blob");
    BlobFixture::from_bytes(bytes).expect("every-path.blob decodes")
}

/// The four test movements as `insideout evaluate --model` scores `model` without `--data`: the main
/// experiment's, on the plant of the blob's provenance (the default plant if it names no preset), movement seed 0,
/// ideal sensors.
pub fn evaluated_movements(model: &HostModel) -> Vec<trainer::pipeline::TestMovement> {
    let plant = trainer::pipeline::blob_plant(model).unwrap_or_default();
    trainer::pipeline::simulate_test_movements(&plant, 0, host_sim::SensorPreset::Ideal)
        .expect("the test movements simulate")
}

/// A movement's samples as rows of `set`'s inputs (f32, as a firmware reads them).
pub fn movement_rows(movement: &trainer::pipeline::TestMovement, set: SensorySet) -> Vec<Vec<f32>> {
    MovementWindow {
        movement: movement.movement,
        recording: movement.recording.clone(),
    }
    .sensor_rows(set)
}

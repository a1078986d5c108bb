//! Shared by the integration tests, the golden-blob generator (`examples/make_golden.rs`) and the benchmark: the
//! golden network's formulas, an f64 reference evaluation and a blob re-sealer.
#![allow(dead_code)]

use estimator::{NetworkWeights, Provenance, SensorySet, StopReason};

/// Where the golden blob lives, relative to the estimator crate.
pub const GOLDEN_PATH: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/golden-v1.blob");

/// The golden network: bio-inspired set (R = 6), H = 15, the paper's default size (SPEC §6.2).
pub const GOLDEN_SET: SensorySet = SensorySet::BioInspired;
/// R of the golden network.
pub const GOLDEN_INPUTS: usize = 6;
/// H of the golden network.
pub const GOLDEN_HIDDEN: usize = 15;

/// The golden network's weights, from formulas (see `BLOB.md`, "Golden blob"). `sin`/`cos` are `libm`'s f64
/// versions (pure Rust, the same bits on every machine), rounded once to f32.
pub struct GoldenWeights {
    pub input_min: Vec<f32>,
    pub input_max: Vec<f32>,
    pub w1: Vec<f32>,
    pub b1: Vec<f32>,
    pub w2: Vec<f32>,
}

pub const GOLDEN_TARGET_MIN_RAD: f32 = core::f32::consts::FRAC_PI_2; // LB, SPEC §1.1
pub const GOLDEN_TARGET_MAX_RAD: f32 = (3.0 * core::f64::consts::FRAC_PI_2) as f32; // UB, SPEC §1.1
pub const GOLDEN_B2: f32 = 0.125;

/// input_min[i] = −(1 + i), input_max[i] = 1 + 2i, w1[k] = 0.5·sin(k + 1) (k = j·R + i), b1[j] = 0.25·cos(j + 1),
/// w2[j] = 0.5·cos(2(j + 1)).
pub fn golden_weights() -> GoldenWeights {
    let r = GOLDEN_INPUTS;
    let h = GOLDEN_HIDDEN;
    GoldenWeights {
        input_min: (0..r).map(|i| -(1.0 + i as f32)).collect(),
        input_max: (0..r).map(|i| 1.0 + 2.0 * i as f32).collect(),
        w1: (0..r * h)
            .map(|k| (0.5 * libm::sin((k + 1) as f64)) as f32)
            .collect(),
        b1: (0..h)
            .map(|j| (0.25 * libm::cos((j + 1) as f64)) as f32)
            .collect(),
        w2: (0..h)
            .map(|j| (0.5 * libm::cos(2.0 * (j + 1) as f64)) as f32)
            .collect(),
    }
}

impl GoldenWeights {
    pub fn view(&self) -> NetworkWeights<'_> {
        NetworkWeights {
            inputs: GOLDEN_INPUTS,
            hidden: GOLDEN_HIDDEN,
            input_min: &self.input_min,
            input_max: &self.input_max,
            target_min_rad: GOLDEN_TARGET_MIN_RAD,
            target_max_rad: GOLDEN_TARGET_MAX_RAD,
            w1: &self.w1,
            b1: &self.b1,
            w2: &self.w2,
            b2: GOLDEN_B2,
        }
    }
}

/// The golden provenance.
pub fn golden_provenance() -> Provenance {
    Provenance {
        seed: 20_210_527,
        babbling_seconds: 15.0,
        plant_preset: Provenance::preset_label("low").unwrap(),
        training_mse_rad2: 1.5e-10,
        validation_mse_rad2: 2.0e-10,
        test_mse_rad2: 2.25e-10,
        epochs_run: 2900,
        best_epoch: 2894,
        stop_reason: StopReason::MinGradient,
        training_mode: 0,
    }
}

/// The golden test input: input i at 0.25 + 0.1·i of its range (inside the babbled range).
pub fn golden_input() -> Vec<f32> {
    let w = golden_weights();
    (0..GOLDEN_INPUTS)
        .map(|i| w.input_min[i] + (w.input_max[i] - w.input_min[i]) * (0.25 + 0.1 * i as f32))
        .collect()
}

/// The network's function evaluated in f64 from the same (f32) weights: mapminmax (SPEC §6.3), tanh hidden layer,
/// linear output, reverse mapminmax (SPEC §6.8).
pub fn estimate_f64(w: &NetworkWeights<'_>, x: &[f32]) -> f64 {
    let r = w.inputs;
    let scaled: Vec<f64> = (0..r)
        .map(|i| {
            let (lo, hi) = (w.input_min[i] as f64, w.input_max[i] as f64);
            2.0 * (x[i] as f64 - lo) / (hi - lo) - 1.0
        })
        .collect();
    let mut out = w.b2 as f64;
    for j in 0..w.hidden {
        let mut a = w.b1[j] as f64;
        for (i, &x) in scaled.iter().enumerate() {
            a += w.w1[j * r + i] as f64 * x;
        }
        out += w.w2[j] as f64 * a.tanh();
    }
    let (tmin, tmax) = (w.target_min_rad as f64, w.target_max_rad as f64);
    (out + 1.0) * (tmax - tmin) / 2.0 + tmin
}

/// Recomputes and rewrites a blob's trailing CRC-32 after a deliberate edit (IEEE, reflected, as zlib).
pub fn reseal(blob: &mut [u8]) {
    let n = blob.len() - 4;
    let crc = estimator::crc32(&blob[..n]);
    blob[n..].copy_from_slice(&crc.to_le_bytes());
}

/// Encodes weights into a fresh `Vec`.
pub fn encode_vec(set: SensorySet, w: &NetworkWeights<'_>, p: &Provenance) -> Vec<u8> {
    let mut buf = vec![0u8; estimator::max_encoded_len(w.inputs, w.hidden)];
    let n = estimator::encode(set, w, p, None, &mut buf).expect("encodable");
    buf.truncate(n);
    buf
}

/// The version-2 golden blob: the golden network behind a 1.5 ms input low-pass at 1 kHz.
pub const GOLDEN_V2_PATH: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/golden-v2.blob");

/// The input filter of the version-2 golden blob.
pub fn golden_input_filter() -> estimator::InputLowPass {
    estimator::InputLowPass::new(1.5e-3, 1e-3).expect("a valid low-pass")
}

/// [`encode_vec`] with an input filter (a version-2 blob).
pub fn encode_vec_filtered(
    set: SensorySet,
    w: &NetworkWeights<'_>,
    p: &Provenance,
    filter: &estimator::InputLowPass,
) -> Vec<u8> {
    let mut buf = vec![0u8; estimator::max_encoded_len(w.inputs, w.hidden)];
    let n = estimator::encode(set, w, p, Some(filter), &mut buf).expect("encodable");
    buf.truncate(n);
    buf
}

//! The LM epoch that `benches/lm_epoch.rs` and `examples/lm_epoch_time.rs` time, on the same synthetic data:
//! 15 001 samples (10 501 training) × 6 inputs, H = 15 (121 parameters), the paper's bio-inspired size.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use trainer::data::TrainingData;
use trainer::init::{initialise, Initialisation};
use trainer::lm::Engine;
use trainer::network::Mlp;

/// Samples of the synthetic babbling (15 s at 1 kHz).
pub const SAMPLES: usize = 15_001;
/// Network inputs (the bio-inspired set).
pub const INPUTS: usize = 6;
/// Hidden units.
pub const HIDDEN: usize = 15;

/// The synthetic data (seeded) and a network initialised on them.
pub fn synthetic() -> (TrainingData, Mlp) {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let inputs: Vec<Vec<f64>> = (0..INPUTS)
        .map(|_| (0..SAMPLES).map(|_| rng.random_range(-1.0..1.0)).collect())
        .collect();
    let target: Vec<f64> = (0..SAMPLES)
        .map(|k| {
            let x: Vec<f64> = inputs.iter().map(|s| s[k]).collect();
            1.0 + 0.5 * (x[0] + 0.3 * x[1] * x[2]).sin() + 0.1 * x[3] * x[4] - 0.05 * x[5]
        })
        .collect();
    let data = TrainingData::new(&inputs, &target, 7).expect("synthetic data is valid");
    let mut net = Mlp::zeros(INPUTS, HIDDEN).expect("sizes");
    initialise(&mut net, Initialisation::Uniform, &mut rng);
    (data, net)
}

/// One whole epoch with one accepted try, as in `lm::train`: JᵀJ and Jᵀe, validation and test forward passes,
/// the Cholesky solve and the trial's forward pass.
pub fn one_epoch(engine: &mut Engine, params: &[f64]) -> (f64, (f64, f64), f64) {
    let sse = engine.accumulate(params);
    let vt = engine.validation_test_sse(params);
    let delta = engine.solve(1e-3, None).expect("positive definite");
    let trial: Vec<f64> = params
        .iter()
        .zip(delta.iter())
        .map(|(w, d)| w + 1e-9 * d)
        .collect();
    let trial_sse = engine.trial_sse(&trial);
    (sse, vt, trial_sse)
}

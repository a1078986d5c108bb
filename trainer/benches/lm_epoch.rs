//! One Levenberg–Marquardt epoch at the paper's size: 15 001 samples (10 501 training) × 6 inputs, H = 15
//! (121 parameters), on synthetic data.
//!
//! `cargo bench -p trainer --bench lm_epoch -- --warm-up-time 1 --measurement-time 3`
//!
//! - `jtj_accumulate`: Jacobian rows + JᵀJ (upper triangle) + Jᵀe over the training set. Its throughput is
//!   given in FLOP as N·P² (the multiply-adds of the full symmetric JᵀJ counted as 2 FLOP each, halved for
//!   the triangle that is actually computed): the `elem/s` criterion prints is then GFLOP/s of useful work.
//! - `cholesky_solve`: forming JᵀJ + μI and solving by Cholesky.
//! - `trial_forward`: the training-set forward pass that tests one step.
//! - `validation_test_forward`: the forward pass over validation and test sets.
//! - `epoch`: one whole epoch with one accepted try, as in `lm::train`.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use trainer::data::TrainingData;
use trainer::init::{initialise, Initialisation};
use trainer::lm::Engine;
use trainer::network::Mlp;

const SAMPLES: usize = 15_001;
const INPUTS: usize = 6;
const HIDDEN: usize = 15;

fn synthetic() -> (TrainingData, Mlp) {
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

fn bench(c: &mut Criterion) {
    let (data, net) = synthetic();
    let threads = std::env::var("LM_THREADS").ok().and_then(|v| v.parse().ok());
    let mut engine = Engine::new(&data, HIDDEN, threads).expect("engine");
    let n = engine.train_len() as u64;
    let p = net.param_count() as u64;
    let params = net.params.clone();
    engine.trial_sse(&params);
    engine.accept_trial();
    engine.accumulate(&params);

    let mut group = c.benchmark_group("lm_epoch");
    group.throughput(Throughput::Elements(n * p * p));
    group.bench_function("jtj_accumulate", |b| b.iter(|| engine.accumulate(&params)));
    group.throughput(Throughput::Elements(1));
    group.bench_function("cholesky_solve", |b| b.iter(|| engine.solve(1e-3, None)));
    group.bench_function("trial_forward", |b| b.iter(|| engine.trial_sse(&params)));
    group.bench_function("validation_test_forward", |b| {
        b.iter(|| engine.validation_test_sse(&params))
    });
    group.bench_function("epoch", |b| {
        b.iter(|| {
            let sse = engine.accumulate(&params);
            let vt = engine.validation_test_sse(&params);
            let delta = engine.solve(1e-3, None).expect("positive definite");
            let trial: Vec<f64> = params
                .iter()
                .zip(delta.iter())
                .map(|(w, d)| w + 1e-9 * d)
                .collect();
            let trial_sse = engine.trial_sse(&trial);
            (sse, vt, trial_sse)
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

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
//! - `jtj_accumulate_blocked`, `epoch_blocked`: the same on the previous engine (`blocked-jtj-1`).
//!
//! The default engine is `structured-jtj-2` on the CPU's best kernels (printed first).

mod common;

use common::{one_epoch, synthetic, HIDDEN};
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use trainer::lm::{Engine, JtjEngine};

fn bench(c: &mut Criterion) {
    let (data, net) = synthetic();
    let threads = std::env::var("LM_THREADS").ok().and_then(|v| v.parse().ok());
    let mut engine = Engine::new(&data, HIDDEN, threads).expect("engine");
    eprintln!("kernels: {}", engine.isa().name());
    let mut blocked = Engine::with_jtj(&data, HIDDEN, threads, JtjEngine::Blocked).expect("engine");
    let n = engine.train_len() as u64;
    let p = net.param_count() as u64;
    let params = net.params.clone();
    engine.trial_sse(&params);
    engine.accept_trial();
    engine.accumulate(&params);
    blocked.trial_sse(&params);
    blocked.accept_trial();

    let mut group = c.benchmark_group("lm_epoch");
    group.throughput(Throughput::Elements(n * p * p));
    group.bench_function("jtj_accumulate", |b| b.iter(|| engine.accumulate(&params)));
    group.throughput(Throughput::Elements(1));
    group.bench_function("cholesky_solve", |b| b.iter(|| engine.solve(1e-3, None)));
    group.bench_function("trial_forward", |b| b.iter(|| engine.trial_sse(&params)));
    group.bench_function("validation_test_forward", |b| {
        b.iter(|| engine.validation_test_sse(&params))
    });
    group.bench_function("epoch", |b| b.iter(|| one_epoch(&mut engine, &params)));
    group.throughput(Throughput::Elements(n * p * p));
    group.bench_function("jtj_accumulate_blocked", |b| {
        b.iter(|| blocked.accumulate(&params))
    });
    group.throughput(Throughput::Elements(1));
    group.bench_function("epoch_blocked", |b| b.iter(|| one_epoch(&mut blocked, &params)));
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

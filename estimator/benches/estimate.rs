//! ns per estimate of the golden 6-15-1 network (the paper's default size, SPEC §6.2), with each tanh, and ns per
//! decode of its blob.
//!
//! `cargo bench -p estimator --bench estimate -- --warm-up-time 1 --measurement-time 3`

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use estimator::{blob, math, Model};

const GOLDEN: &[u8] = include_bytes!("../tests/fixtures/golden-v1.blob");

/// Inputs inside the golden network's babbled range (input i at 0.25 + 0.1·i of [−(1 + i), 1 + 2i]).
const INPUTS: [f32; 6] = [-0.5, -0.5, 0.6, 2.6, 5.0, 8.3];

fn benches(c: &mut Criterion) {
    let model: Model<6, 32> = blob::decode(GOLDEN).expect("golden blob decodes");
    let net = &model.network;
    c.bench_function("estimate 6-15-1 (the network's tanh)", |b| {
        b.iter(|| net.estimate(black_box(&INPUTS)))
    });
    c.bench_function("estimate 6-15-1 libm tanhf", |b| {
        b.iter(|| net.estimate_with_tanh(black_box(&INPUTS), math::tanh_libm))
    });
    c.bench_function("estimate 6-15-1 rational tanh", |b| {
        b.iter(|| net.estimate_with_tanh(black_box(&INPUTS), math::tanh_rational))
    });
    c.bench_function("decode 6-15-1 blob into Model<6, 32>", |b| {
        b.iter(|| blob::decode::<6, 32>(black_box(GOLDEN)))
    });
}

criterion_group!(estimate, benches);
criterion_main!(estimate);

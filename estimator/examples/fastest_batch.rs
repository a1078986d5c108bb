//! Host time per 6-15-1 estimate as the fastest of many short batches: a supplement to the criterion benchmark
//! (`benches/estimate.rs`) for machines shared with other work, where preemption inflates criterion's means but
//! rarely touches the fastest batch.
//!
//! `cargo run -p estimator --release --example fastest_batch`

use std::hint::black_box;
use std::time::Instant;

use estimator::{blob, math, Model, Network};

const GOLDEN: &[u8] = include_bytes!("../tests/fixtures/golden-v1.blob");
const INPUTS: [f32; 6] = [-0.5, -0.5, 0.6, 2.6, 5.0, 8.3];

/// Fastest time per call (ns) of `f` over `batches` batches of `per_batch` calls.
fn fastest_ns(batches: usize, per_batch: usize, mut f: impl FnMut()) -> f64 {
    let mut best = f64::MAX;
    for _ in 0..batches {
        let start = Instant::now();
        for _ in 0..per_batch {
            f();
        }
        best = best.min(start.elapsed().as_secs_f64() / per_batch as f64);
    }
    best * 1e9
}

fn main() {
    let model: Model<6, 32> = blob::decode(GOLDEN).expect("golden blob decodes");
    let net: &Network = &model.network;
    let libm = fastest_ns(3000, 200, || {
        black_box(net.estimate_with_tanh(black_box(&INPUTS), math::tanh_libm).ok());
    });
    let rational = fastest_ns(3000, 200, || {
        black_box(
            net.estimate_with_tanh(black_box(&INPUTS), math::tanh_rational)
                .ok(),
        );
    });
    let decode = fastest_ns(300, 10, || {
        black_box(blob::decode::<6, 32>(black_box(GOLDEN)).ok());
    });
    println!("estimate 6-15-1, libm tanhf:    {libm:.1} ns");
    println!("estimate 6-15-1, rational tanh: {rational:.1} ns");
    println!("decode 6-15-1 blob:             {:.2} µs", decode / 1e3);
}

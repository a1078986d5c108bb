//! Speed of the two simulations the issue names, to compare with real time (target ≥ 10,000×):
//! 15 s of motor babbling (seed 0, accepted on the first attempt) and the 309 s angle-sin/stiff-step movement.
//!
//! `cargo bench -p host-sim --bench simulate -- --warm-up-time 1 --measurement-time 3`
//! Real-time factor = simulated seconds / measured seconds (15 s / t, 309.3 s / t).

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use host_sim::{babble, simulate_movement, BabblingConfig, Movement, MovementConfig};

fn babbling_15s(c: &mut Criterion) {
    let config = BabblingConfig {
        duration_s: 15.0,
        seed: 0,
        ..BabblingConfig::default()
    };
    let first = babble(&config).expect("babbling");
    assert_eq!(
        first.retries, 0,
        "benchmark seed should be accepted on the first attempt"
    );
    c.bench_function("babble_15s_1khz", |b| {
        b.iter(|| babble(black_box(&config)).expect("babbling"))
    });
}

fn babbling_15s_upsampled(c: &mut Criterion) {
    let config = BabblingConfig::upsampled(Default::default(), 15.0, 0);
    let first = babble(&config).expect("babbling");
    println!("upsampled babbling: {} retries", first.retries);
    c.bench_function("babble_15s_20us_substeps", |b| {
        b.iter(|| babble(black_box(&config)).expect("babbling"))
    });
}

fn movement_angle_sin_stiff_step(c: &mut Criterion) {
    let config = MovementConfig::main(Movement::AngleSinStiffStep, 0);
    c.bench_function("movement_angle_sin_stiff_step_309s", |b| {
        b.iter(|| simulate_movement(black_box(&config)).expect("movement"))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = babbling_15s, movement_angle_sin_stiff_step, babbling_15s_upsampled
}
criterion_main!(benches);

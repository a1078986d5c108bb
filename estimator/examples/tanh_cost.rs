//! What each tanh costs at the output of the golden 6-15-1 network: the largest and the mean deviation (degrees)
//! of the f32 estimate from an f64 evaluation of the same weights, over 100 000 inputs spread through the babbled
//! range, next to the worst-case bound ε·Σ|w2|·(t_max − t_min)/2.
//!
//! `cargo run -p estimator --release --example tanh_cost [--features micromath]`

use estimator::{blob, math, Model};

#[path = "../tests/common/mod.rs"]
mod common;

/// A tanh variant: name, function, documented max abs error.
type Variant = (&'static str, fn(f32) -> f32, f32);

fn main() {
    let bytes = std::fs::read(common::GOLDEN_PATH).expect("golden blob");
    let model: Model<6, 32> = blob::decode(&bytes).expect("decodes");
    let net = &model.network;
    let weights = common::golden_weights();
    let view = weights.view();
    let mut variants: Vec<Variant> = vec![
        ("libm::tanhf", math::tanh_libm, math::TANH_LIBM_MAX_ABS_ERROR),
        (
            "rational (the network's)",
            math::tanh_rational,
            math::TANH_RATIONAL_MAX_ABS_ERROR,
        ),
    ];
    #[cfg(feature = "micromath")]
    variants.push((
        "micromath exp",
        math::tanh_micromath,
        math::TANH_MICROMATH_MAX_ABS_ERROR,
    ));
    // A low-discrepancy (additive-recurrence) sweep through the 6-D babbled range: deterministic, no RNG needed.
    let alphas: Vec<f64> = [2.0_f64, 3.0, 5.0, 7.0, 11.0, 13.0]
        .iter()
        .map(|p| p.sqrt().fract())
        .collect();
    let n = 100_000;
    for (name, tanh, eps) in variants.drain(..) {
        let (mut worst, mut sum) = (0.0_f64, 0.0_f64);
        for k in 0..n {
            let x: Vec<f32> = (0..6)
                .map(|i| {
                    let u = (0.5 + k as f64 * alphas[i]).fract() as f32;
                    weights.input_min[i] + (weights.input_max[i] - weights.input_min[i]) * u
                })
                .collect();
            let y = net
                .estimate_with_tanh(&x, tanh)
                .expect("in range")
                .joint_angle_rad as f64;
            let d = (y - common::estimate_f64(&view, &x)).abs().to_degrees();
            worst = worst.max(d);
            sum += d;
        }
        let bound = (net.tanh_error_bound_rad(eps) as f64).to_degrees();
        println!(
            "{name:22} max {worst:.2e}°  mean {:.2e}°  (tanh bound {bound:.2e}°)",
            sum / n as f64
        );
    }
}

//! Times the LM epoch of `benches/lm_epoch.rs` without criterion and prints one machine-readable line, for the
//! numpy peer benchmark (`benches/peer_numpy.py`) to set beside its own:
//!
//! `rust_epoch_ms median=<ms> min=<ms> epochs=<n> threads=<n> train_samples=<n> params=<n>`
//!
//! `cargo run --release -p trainer --example lm_epoch_time [-- EPOCHS]` (default 300 after 30 warm-up epochs);
//! `LM_THREADS=1` runs the engine on one thread, `LM_ENGINE=blocked-jtj-1` on the previous JᵀJ engine,
//! `LM_ISA=avx2+fma` (or `avx512`, `portable-fused`, …) on other kernels than the best this CPU runs. The line
//! ends with `engine=<name> kernels=<isa>`.

#[path = "../benches/common/mod.rs"]
mod common;

use std::time::Instant;

use common::{one_epoch, synthetic, HIDDEN};
use trainer::lm::{Engine, Isa, JtjEngine};

fn main() {
    let epochs: usize = std::env::args()
        .nth(1)
        .map(|a| a.parse().expect("EPOCHS is a whole number"))
        .unwrap_or(300);
    let threads = std::env::var("LM_THREADS").ok().and_then(|v| v.parse().ok());
    let (data, net) = synthetic();
    let jtj: JtjEngine = std::env::var("LM_ENGINE")
        .map(|v| v.parse().expect("LM_ENGINE is blocked-jtj-1 or structured-jtj-2"))
        .unwrap_or_default();
    let isa = std::env::var("LM_ISA").map_or_else(
        |_| Isa::detect(),
        |v| Isa::from_name(&v).expect("LM_ISA is avx512, avx2+fma, portable-fused or portable-unfused"),
    );
    let mut engine = Engine::with_isa(&data, HIDDEN, threads, jtj, isa).expect("engine");
    let params = net.params.clone();
    engine.trial_sse(&params);
    engine.accept_trial();
    for _ in 0..30 {
        std::hint::black_box(one_epoch(&mut engine, &params));
    }
    let mut ms: Vec<f64> = (0..epochs.max(1))
        .map(|_| {
            let started = Instant::now();
            std::hint::black_box(one_epoch(&mut engine, &params));
            started.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    ms.sort_by(f64::total_cmp);
    println!(
        "rust_epoch_ms median={:.4} min={:.4} epochs={} threads={} train_samples={} params={} engine={} kernels={}",
        ms[ms.len() / 2],
        ms[0],
        ms.len(),
        threads.map_or_else(|| rayon::current_num_threads().to_string(), |t| t.to_string()),
        engine.train_len(),
        net.param_count(),
        jtj,
        engine.isa().name().replace(' ', "-"),
    );
}

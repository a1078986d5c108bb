//! What the choice of the hidden layer's tanh costs in accuracy (issue #29): trains N networks as the main job does
//! (bio-inspired set, 15 hidden units, 15 s of babbling, trainlm; training seeds 0 … N−1) and scores each on the four
//! test movements (movement seed 0) in f32 twice, the hidden layer evaluated with `libm::tanhf` and with the
//! estimator's rational tanh (`estimator::math::tanh_libm`, `estimator::math::tanh_rational`), through the blob's
//! input low-pass as a firmware runs it.
//!
//! Prints, per movement, the mean MAE over the networks with its standard error for each tanh, the mean paired
//! difference (rational − libm) with its standard error and as a share of the MAE, the share of samples whose f32
//! estimate differs and the largest difference (each network's MAEs go to stderr as it is scored). On the way it checks that the canonical tanh's MAE is the one `trainer::evaluate` reports
//! (the `insideout evaluate` path), so the table is the one users see.
//!
//! ```text
//! cargo run --release -p trainer --example activation_cost -- [--networks 10] [--epochs 10000] [--hidden 15]
//!     [--seconds 15] [--set bio]
//! ```
//!
//! The defaults train ten networks: some 15 minutes on a shared 2-core machine.

use std::process::ExitCode;

use estimator::{math, InputFilterState, SensorySet};
use host_sim::SensorPreset;
use trainer::lm::LmConfig;
use trainer::pipeline::{self, TrainRequest};

struct Options {
    set: SensorySet,
    hidden: usize,
    seconds: f64,
    epochs: usize,
    networks: u64,
}

fn parse() -> Result<Options, String> {
    let mut o = Options {
        set: SensorySet::BioInspired,
        hidden: 15,
        seconds: 15.0,
        epochs: 10_000,
        networks: 10,
    };
    let args: Vec<String> = std::env::args().skip(1).collect();
    for pair in args.chunks(2) {
        let [flag, value] = pair else {
            return Err(format!("`{}` needs a value", pair[0]));
        };
        let bad = |e: &dyn std::fmt::Display| format!("{flag} {value}: {e}");
        match flag.as_str() {
            "--set" => o.set = value.parse().map_err(|e| bad(&e))?,
            "--hidden" => o.hidden = value.parse().map_err(|e| bad(&e))?,
            "--seconds" => o.seconds = value.parse().map_err(|e| bad(&e))?,
            "--epochs" => o.epochs = value.parse().map_err(|e| bad(&e))?,
            "--networks" => o.networks = value.parse().map_err(|e| bad(&e))?,
            _ => return Err(format!("unknown option {flag}")),
        }
    }
    if o.networks < 2 {
        return Err("--networks: at least 2, for a standard error".into());
    }
    Ok(o)
}

/// One network on one movement.
struct Score {
    mae_libm_deg: f64,
    mae_rational_deg: f64,
    samples: usize,
    differing: usize,
    max_difference_deg: f64,
}

/// Mean and standard error of the mean.
fn mean_se(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

fn main() -> ExitCode {
    let options = match parse() {
        Ok(o) => o,
        Err(e) => {
            eprintln!("activation_cost: {e}");
            return ExitCode::FAILURE;
        }
    };
    let plant = TrainRequest::default().plant;
    let movements =
        pipeline::simulate_test_movements(&plant, 0, SensorPreset::Ideal).expect("test movements");
    // scores[movement][network]
    let mut scores: Vec<Vec<Score>> = movements.iter().map(|_| Vec::new()).collect();
    for seed in 0..options.networks {
        let request = TrainRequest {
            sensory_set: options.set,
            hidden: options.hidden,
            babbling_seconds: options.seconds,
            seed,
            lm: LmConfig {
                epochs: options.epochs,
                ..LmConfig::default()
            },
            ..TrainRequest::default()
        };
        let (_, trained) = pipeline::train_model(&request, &mut |_| {}).expect("training");
        let model = &trained.model;
        let reported = pipeline::evaluate_model(model, None, &movements).expect("evaluation");
        for ((m, (_, evaluation)), out) in movements.iter().zip(&reported).zip(&mut scores) {
            let columns: Vec<&[f64]> = model
                .sensory_set
                .signals()
                .iter()
                .map(|&s| m.recording.signal(s))
                .collect();
            let truth = m.recording.joint_angle_rad();
            let mut filter = InputFilterState::new(model.input_filter);
            let mut frame = vec![0.0_f32; columns.len()];
            let (mut sum_libm, mut sum_rational, mut sum_canonical) = (0.0, 0.0, 0.0);
            let (mut differing, mut max_difference) = (0, 0.0_f64);
            for (k, &x) in truth.iter().enumerate() {
                for (v, column) in frame.iter_mut().zip(&columns) {
                    *v = column[k] as f32;
                }
                filter.apply(&mut frame);
                let estimate = |tanh: fn(f32) -> f32| {
                    f64::from(
                        model
                            .network
                            .estimate_with_tanh(&frame, tanh)
                            .expect("finite inputs")
                            .joint_angle_rad,
                    )
                };
                let (libm, rational) = (estimate(math::tanh_libm), estimate(math::tanh_rational));
                sum_libm += (libm - x).abs();
                sum_rational += (rational - x).abs();
                sum_canonical += (estimate(math::tanh) - x).abs();
                differing += usize::from(libm != rational);
                max_difference = max_difference.max((libm - rational).abs());
            }
            let n = truth.len();
            let score = Score {
                mae_libm_deg: (sum_libm / n as f64).to_degrees(),
                mae_rational_deg: (sum_rational / n as f64).to_degrees(),
                samples: n,
                differing,
                max_difference_deg: max_difference.to_degrees(),
            };
            // The network's own activation (`math::tanh`), scored here sample by sample, is what `evaluate` reports.
            let canonical = (sum_canonical / n as f64).to_degrees();
            assert!(
                (evaluation.report.mae_deg - canonical).abs() <= 1e-9 * canonical,
                "seed {seed}, {}: evaluate reports {} °, this loop {canonical} °",
                m.movement.name(),
                evaluation.report.mae_deg
            );
            eprintln!(
                "seed {seed}, {}: MAE {:.6e}° (libm), {:.6e}° (rational)",
                m.movement.name(),
                score.mae_libm_deg,
                score.mae_rational_deg
            );
            out.push(score);
        }
        eprintln!(
            "network {seed} trained and scored ({} epochs)",
            trained.outcome.epochs
        );
    }
    println!(
        "{} networks ({} set, {} hidden, {} s babbling, up to {} epochs; training seeds 0–{}), movement seed 0",
        options.networks,
        options.set,
        options.hidden,
        options.seconds,
        options.epochs,
        options.networks - 1
    );
    println!(
        "| movement | MAE, libm tanhf (°) | MAE, rational tanh (°) | rational − libm (°), paired | paired, of the MAE | samples differing | max \\|difference\\| (°) |"
    );
    println!("|---|---|---|---|---|---|---|");
    for (m, per_network) in movements.iter().zip(&scores) {
        let libm: Vec<f64> = per_network.iter().map(|s| s.mae_libm_deg).collect();
        let rational: Vec<f64> = per_network.iter().map(|s| s.mae_rational_deg).collect();
        let paired: Vec<f64> = per_network
            .iter()
            .map(|s| s.mae_rational_deg - s.mae_libm_deg)
            .collect();
        let ((l, l_se), (r, r_se), (d, d_se)) = (mean_se(&libm), mean_se(&rational), mean_se(&paired));
        let samples: usize = per_network.iter().map(|s| s.samples).sum();
        let differing: usize = per_network.iter().map(|s| s.differing).sum();
        let max = per_network
            .iter()
            .map(|s| s.max_difference_deg)
            .fold(0.0, f64::max);
        println!(
            "| {} | {l:.3e} ± {l_se:.1e} | {r:.3e} ± {r_se:.1e} | {d:+.1e} ± {d_se:.1e} | {:+.3} % | {:.1} % of {samples} | {max:.1e} |",
            m.movement.name(),
            100.0 * d / l,
            100.0 * differing as f64 / samples as f64
        );
    }
    ExitCode::SUCCESS
}

//! Levenberg–Marquardt core: known minima, the μ rule, gradients, best-validation weights, bad input.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use trainer::data::TrainingData;
use trainer::init::{initialise, Initialisation};
use trainer::lm::{
    train, Damping, Engine, EpochRecord, Isa, JtjEngine, LmConfig, LmMode, StopReason, TrainError,
    BLOCK_ROWS, CHUNKS, MU_FLOOR, STRUCTURED_BLOCK_ROWS,
};
use trainer::network::Mlp;

/// `n` samples of `inputs` signals drawn from U[lo, hi] per signal, one Vec per signal.
fn random_inputs(rng: &mut ChaCha8Rng, inputs: usize, n: usize) -> Vec<Vec<f64>> {
    (0..inputs)
        .map(|i| {
            let (lo, hi) = (-2.0 + i as f64, 3.0 + 2.0 * i as f64);
            (0..n).map(|_| rng.random_range(lo..hi)).collect()
        })
        .collect()
}

fn sample(inputs: &[Vec<f64>], k: usize) -> Vec<f64> {
    inputs.iter().map(|s| s[k]).collect()
}

/// Targets (rad) of a teacher network applied to the raw inputs, plus optional uniform noise.
fn teacher_data(
    seed: u64,
    inputs: usize,
    hidden: usize,
    n: usize,
    noise_rad: f64,
) -> (Mlp, Vec<Vec<f64>>, Vec<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut teacher = Mlp::zeros(inputs, hidden).unwrap();
    initialise(&mut teacher, Initialisation::Uniform, &mut rng);
    let x = random_inputs(&mut rng, inputs, n);
    let t = (0..n)
        .map(|k| {
            let raw: Vec<f64> = sample(&x, k).iter().map(|v| v * 0.5).collect();
            1.5 + 0.4 * teacher.forward(&raw) + noise_rad * rng.random_range(-1.0..1.0)
        })
        .collect();
    (teacher, x, t)
}

fn teacher_target(teacher: &Mlp, raw: &[f64]) -> f64 {
    let scaled: Vec<f64> = raw.iter().map(|v| v * 0.5).collect();
    1.5 + 0.4 * teacher.forward(&scaled)
}

fn student(inputs: usize, hidden: usize, seed: u64) -> Mlp {
    let mut net = Mlp::zeros(inputs, hidden).unwrap();
    initialise(
        &mut net,
        Initialisation::Uniform,
        &mut ChaCha8Rng::seed_from_u64(seed),
    );
    net
}

fn predict_rad(net: &Mlp, data: &TrainingData, raw: &[f64]) -> f64 {
    let mut x = vec![0.0; raw.len()];
    data.normalise_inputs_into(raw, &mut x);
    data.target_map().reverse(net.forward(&x))
}

fn mse_of(net: &Mlp, data: &TrainingData, indices: &[usize]) -> f64 {
    let s = data.target_half_range_rad();
    indices
        .iter()
        .map(|&k| {
            let e = s * (data.targets_normalised()[k] - net.forward(data.sample(k)));
            e * e
        })
        .sum::<f64>()
        / indices.len() as f64
}

fn run(net: &mut Mlp, data: &TrainingData, config: &LmConfig) -> trainer::lm::TrainOutcome {
    train(net, data, config, &mut |_| {}).expect("training succeeds")
}

#[test]
fn trainlm_recovers_a_known_teacher_network() {
    let (teacher, x, t) = teacher_data(11, 2, 3, 300, 0.0);
    let data = TrainingData::new(&x, &t, 1).unwrap();
    let mut net = student(2, 3, 5);
    let config = LmConfig {
        epochs: 3000,
        min_gradient: 1e-14,
        threads: Some(1),
        ..LmConfig::default()
    };
    let outcome = run(&mut net, &data, &config);
    assert!(
        outcome.train_mse_rad2_at_best < 1e-16,
        "{:?} at {}",
        outcome.stop_reason,
        outcome.epochs
    );
    assert!(outcome.best_validation_mse_rad2 < 1e-16);
    // Predictions match the teacher on fresh inputs inside the babbling range.
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let fresh = random_inputs(&mut rng, 2, 50);
    for k in 0..50 {
        let raw = sample(&fresh, k);
        let err = (predict_rad(&net, &data, &raw) - teacher_target(&teacher, &raw)).abs();
        assert!(err < 1e-6, "sample {k}: error {err} rad");
    }
}

/// Data whose mapminmax is the identity on the inputs (each input spans exactly [−1, 1]), with targets from a
/// teacher in those units; returns the data and the teacher's weights expressed in normalised target units.
fn normalised_teacher(seed: u64, inputs: usize, hidden: usize, n: usize) -> (TrainingData, Vec<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut teacher = Mlp::zeros(inputs, hidden).unwrap();
    initialise(&mut teacher, Initialisation::Uniform, &mut rng);
    let mut x: Vec<Vec<f64>> = (0..inputs)
        .map(|_| (0..n).map(|_| rng.random_range(-1.0..1.0)).collect())
        .collect();
    for signal in x.iter_mut() {
        signal[0] = -1.0;
        signal[1] = 1.0;
    }
    let t: Vec<f64> = (0..n)
        .map(|k| 2.0 + 0.3 * teacher.forward(&sample(&x, k)))
        .collect();
    let data = TrainingData::new(&x, &t, seed).unwrap();
    // t̃ = g·(t − t_min) − 1 with t = 2 + 0.3·ŷ: scale the output layer accordingly.
    let map = data.target_map();
    let g = map.gain();
    let mut exact = teacher.params.clone();
    let p = exact.len();
    for w in &mut exact[hidden * (inputs + 1)..p - 1] {
        *w *= 0.3 * g;
    }
    exact[p - 1] = g * (2.0 + 0.3 * teacher.b2() - map.min) - 1.0;
    (data, exact)
}

fn recovers_teacher_from_perturbed_start(mode: LmMode) {
    let (inputs, hidden) = (3, 4);
    let (data, exact) = normalised_teacher(21, inputs, hidden, 400);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let start: Vec<f64> = exact.iter().map(|w| w + rng.random_range(-0.1..0.1)).collect();
    let mut net = Mlp::from_params(inputs, hidden, start).unwrap();
    let config = LmConfig {
        mode,
        epochs: 500,
        min_gradient: 1e-14,
        threads: Some(1),
        ..LmConfig::default()
    };
    let outcome = run(&mut net, &data, &config);
    assert!(
        outcome.train_mse_rad2_at_best < 1e-20,
        "{:?} at {}",
        outcome.stop_reason,
        outcome.epochs
    );
    for (k, (w, e)) in net.params.iter().zip(&exact).enumerate() {
        assert!((w - e).abs() < 1e-6, "parameter {k}: {w} vs teacher {e}");
    }
}

#[test]
fn trainlm_recovers_teacher_weights_from_a_perturbed_start() {
    recovers_teacher_from_perturbed_start(LmMode::TrainLm);
}

#[test]
fn fast_mode_recovers_teacher_weights_from_a_perturbed_start() {
    recovers_teacher_from_perturbed_start(LmMode::Fast);
}

#[test]
fn trainlm_mu_rule_step_by_step() {
    let config = LmConfig {
        mu_max: 1e-1,
        ..LmConfig::default()
    };
    let mut d = Damping::new(&config);
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs();
    assert!(close(d.mu(), 1e-3));
    d.accept(0.7);
    assert!(close(d.mu(), 1e-4), "accepted: ×0.1");
    d.reject();
    assert!(close(d.mu(), 1e-3), "rejected: ×10");
    d.reject();
    d.reject();
    assert!(close(d.mu(), 1e-1));
    assert!(!d.exhausted(), "μ = μ_max still retries");
    d.reject();
    assert!(close(d.mu(), 1.0));
    assert!(d.exhausted(), "μ > μ_max stops");
    // Floor 1e-20 on success (SPEC §6.8).
    let mut d = Damping::new(&LmConfig {
        mu_initial: 3e-20,
        ..LmConfig::default()
    });
    d.accept(1.0);
    assert_eq!(d.mu(), MU_FLOOR);
    d.accept(1.0);
    assert_eq!(d.mu(), MU_FLOOR);
}

#[test]
fn nielsen_mu_rule_step_by_step() {
    let config = LmConfig {
        mode: LmMode::Fast,
        mu_initial: 1.0,
        ..LmConfig::default()
    };
    let mut d = Damping::new(&config);
    d.accept(1.0); // ρ = 1: factor max(1/3, 1 − 1) = 1/3
    assert!((d.mu() - 1.0 / 3.0).abs() < 1e-15);
    d.accept(0.5); // ρ = 1/2: factor 1
    assert!((d.mu() - 1.0 / 3.0).abs() < 1e-15);
    d.accept(0.25); // factor 1 − (−1/2)³ = 1.125
    assert!((d.mu() - 1.125 / 3.0).abs() < 1e-15);
    let mu = d.mu();
    d.reject(); // ×2, ν = 4
    d.reject(); // ×4, ν = 8
    assert!((d.mu() - 8.0 * mu).abs() < 1e-12);
    d.accept(0.5); // ν back to 2
    d.reject();
    assert!((d.mu() - 16.0 * mu).abs() < 1e-12);
}

/// In the records of a `trainlm` run, each μ is the previous one × 0.1 × 10^r (r ≥ 0 rejections), or the floor.
fn assert_trainlm_mu_sequence(curve: &[EpochRecord]) {
    assert!((curve[0].mu - 1e-3).abs() < 1e-18);
    for w in curve.windows(2) {
        if w[1].mu == MU_FLOOR {
            continue;
        }
        let r = (w[1].mu / w[0].mu).log10() + 1.0;
        assert!(
            r > -1e-9 && (r - r.round()).abs() < 1e-9,
            "μ {} → {}",
            w[0].mu,
            w[1].mu
        );
    }
}

#[test]
fn trainlm_stops_on_mu_max_at_a_minimum() {
    // A small network on noisy data converges to a minimum where no step lowers the MSE any more; with the
    // gradient and validation stops off, μ then climbs by ×10 until it exceeds μ_max.
    let (_, x, t) = teacher_data(3, 1, 2, 120, 0.05);
    let data = TrainingData::new(&x, &t, 2).unwrap();
    let mut net = student(1, 2, 8);
    let config = LmConfig {
        epochs: 5000,
        min_gradient: 0.0,
        max_validation_failures: usize::MAX,
        mu_max: 1e4,
        threads: Some(1),
        ..LmConfig::default()
    };
    let outcome = run(&mut net, &data, &config);
    assert_eq!(
        outcome.stop_reason,
        StopReason::MuMax,
        "{:?}",
        outcome.curve.last()
    );
    assert!(outcome.epochs < 5000);
    assert!(outcome.curve.iter().all(|r| r.mu <= 1e4));
    assert_trainlm_mu_sequence(&outcome.curve);
    // Accepted steps never raise the training MSE.
    assert!(outcome
        .curve
        .windows(2)
        .all(|w| w[1].train_mse_rad2 < w[0].train_mse_rad2));
}

#[test]
fn best_validation_weights_are_returned() {
    // An oversized network on few noisy samples overfits, so validation stops training.
    let (_, x, t) = teacher_data(4, 2, 2, 80, 0.1);
    let data = TrainingData::new(&x, &t, 3).unwrap();
    let mut net = student(2, 12, 1);
    let config = LmConfig {
        threads: Some(1),
        ..LmConfig::default()
    };
    let mut seen = Vec::new();
    let outcome = train(&mut net, &data, &config, &mut |r| seen.push(*r)).unwrap();
    assert_eq!(outcome.stop_reason, StopReason::ValidationFail);
    assert_eq!(
        outcome.epochs,
        outcome.best_epoch + 6,
        "six failures after the best epoch"
    );
    assert_eq!(seen, outcome.curve, "the callback sees every record");
    assert_eq!(outcome.curve.len(), outcome.epochs + 1);
    let best = outcome.curve[outcome.best_epoch];
    assert_eq!(best.validation_mse_rad2, outcome.best_validation_mse_rad2);
    assert!(outcome
        .curve
        .iter()
        .all(|r| r.validation_mse_rad2 >= outcome.best_validation_mse_rad2));
    // The returned network reproduces the best epoch, not the last one.
    let split = data.split();
    let val = mse_of(&net, &data, &split.validation);
    assert!((val - outcome.best_validation_mse_rad2).abs() <= 1e-12 * val);
    assert!((mse_of(&net, &data, &split.train) - outcome.train_mse_rad2_at_best).abs() <= 1e-12 * val);
    assert!((mse_of(&net, &data, &split.test) - outcome.test_mse_rad2_at_best).abs() <= 1e-12 * val);
    assert!(outcome.curve.last().unwrap().validation_mse_rad2 > val);
    assert_trainlm_mu_sequence(&outcome.curve);
}

/// Accumulates with the engine and checks SSE, Jᵀe and the upper triangle of JᵀJ against dense rows summed
/// naively; returns the engine, the data and the network for further checks.
fn engine_matching_dense_rows(
    inputs: usize,
    hidden: usize,
    n: usize,
    seed: u64,
    jtj_engine: JtjEngine,
) -> (Engine, TrainingData, Mlp) {
    let (_, x, t) = teacher_data(seed, inputs, hidden.max(2), n, 0.02);
    let data = TrainingData::new(&x, &t, seed + 1).unwrap();
    let net = student(inputs, hidden, seed + 2);
    let p = net.param_count();
    let mut engine = Engine::with_jtj(&data, hidden, Some(2), jtj_engine).unwrap();
    engine.trial_sse(&net.params);
    engine.accept_trial();
    let sse = engine.accumulate(&net.params);
    let s = data.target_half_range_rad();
    let mut jtj = vec![0.0; p * p];
    let mut jte = vec![0.0; p];
    let mut sse_ref = 0.0;
    let mut row = vec![0.0; p];
    for &k in &data.split().train {
        let y = net.jacobian_row(data.sample(k), &mut row);
        let e = s * (data.targets_normalised()[k] - y);
        sse_ref += e * e;
        for a in 0..p {
            jte[a] += s * row[a] * e;
            for b in 0..p {
                jtj[a * p + b] += s * s * row[a] * row[b];
            }
        }
    }
    let shape = format!("{jtj_engine}, R = {inputs}, H = {hidden}, n = {n}");
    assert!(
        (sse - sse_ref).abs() < 1e-10 * sse_ref,
        "{shape}: SSE {sse} vs {sse_ref}"
    );
    let upper = engine.jtj_upper();
    for a in 0..p {
        let g = engine.jte()[a];
        assert!(
            (g - jte[a]).abs() < 1e-9 * (1.0 + jte[a].abs()),
            "{shape}: Jᵀe[{a}]"
        );
        for b in a..p {
            let v = jtj[a * p + b];
            assert!(
                (upper[(a, b)] - v).abs() < 1e-9 * (1.0 + v.abs()),
                "{shape}: JᵀJ({a}, {b}) = {} but the dense sum is {v}",
                upper[(a, b)]
            );
        }
    }
    (engine, data, net)
}

#[test]
fn engine_jtj_matches_dense_rows_for_every_shape() {
    // One input and one unit; the paper's 12-input 'all' set with H = 15 and chunks longer than one block.
    for (inputs, hidden, n, seed) in [
        (1, 1, 40, 11),
        (2, 7, 300, 12),
        (12, 15, 1_600, 13),
        (6, 15, 1_600, 14),
    ] {
        assert!(n * 7 / 10 / CHUNKS > BLOCK_ROWS.max(STRUCTURED_BLOCK_ROWS) || n < 1_000);
        for jtj_engine in JtjEngine::ALL {
            engine_matching_dense_rows(inputs, hidden, n, seed, jtj_engine);
        }
    }
}

/// The structured engine's sums, as bits, on the kernels of `isa`.
fn structured_bits(isa: Isa, inputs: usize, hidden: usize, threads: usize) -> (Vec<u64>, Vec<u64>, u64) {
    let (_, x, t) = teacher_data(21, inputs, hidden, 2_000, 0.02);
    let data = TrainingData::new(&x, &t, 22).unwrap();
    let net = student(inputs, hidden, 23);
    let mut engine = Engine::with_isa(&data, hidden, Some(threads), JtjEngine::Structured, isa).unwrap();
    engine.trial_sse(&net.params);
    engine.accept_trial();
    let sse = engine.accumulate(&net.params);
    let p = net.param_count();
    let upper = engine.jtj_upper();
    let jtj = (0..p)
        .flat_map(|q| (0..=q).map(move |a| (a, q)))
        .map(|(a, q)| upper[(a, q)].to_bits())
        .collect();
    let jte = engine.jte().iter().map(|v| v.to_bits()).collect();
    (jtj, jte, sse.to_bits())
}

#[test]
fn the_structured_engine_gives_the_same_bits_on_every_kernel_and_thread_count() {
    for (inputs, hidden) in [(6, 15), (12, 15), (2, 5)] {
        let portable = structured_bits(Isa::PortableFused, inputs, hidden, 1);
        assert_eq!(portable, structured_bits(Isa::PortableFused, inputs, hidden, 2));
        for isa in [Isa::Avx512, Isa::Avx2Fma]
            .into_iter()
            .filter(|isa| isa.runs_here())
        {
            assert_eq!(
                portable,
                structured_bits(isa, inputs, hidden, 2),
                "{}: R = {inputs}, H = {hidden}",
                isa.name()
            );
        }
    }
}

#[test]
fn engine_names_round_trip_and_old_reports_read_as_the_blocked_engine() {
    for engine in JtjEngine::ALL {
        assert_eq!(engine.name().parse::<JtjEngine>().unwrap(), engine);
        let text = serde_json::to_string(&engine).unwrap();
        assert_eq!(text, format!("\"{}\"", engine.name()));
    }
    assert!("structured".parse::<JtjEngine>().is_err());
    let mut old = serde_json::to_value(LmConfig::default()).unwrap();
    old.as_object_mut().unwrap().remove("jtj");
    let read: LmConfig = serde_json::from_value(old).unwrap();
    assert_eq!(read.jtj, JtjEngine::Blocked);
    assert_eq!(LmConfig::default().jtj, JtjEngine::Structured);
    assert_eq!(trainer::lm::ENGINE, JtjEngine::Structured.name());
}

#[test]
fn engine_gradient_and_jtj_match_finite_differences_and_dense_rows() {
    let (mut engine, _data, net) = engine_matching_dense_rows(3, 4, 700, 6, JtjEngine::Structured);
    let p = net.param_count();
    // d(SSE)/dw = −2·Jᵀe, by central differences.
    let step = 1e-6;
    for a in 0..p {
        let mut plus = net.params.clone();
        plus[a] += step;
        let mut minus = net.params.clone();
        minus[a] -= step;
        let fd = (engine.trial_sse(&plus) - engine.trial_sse(&minus)) / (2.0 * step);
        let analytic = -2.0 * engine.jte()[a];
        let rel = (fd - analytic).abs() / analytic.abs().max(1e-3);
        assert!(rel < 1e-6, "parameter {a}: {analytic} vs {fd}");
    }
}

#[test]
fn results_do_not_depend_on_thread_count() {
    let (_, x, t) = teacher_data(7, 2, 3, 400, 0.01);
    let data = TrainingData::new(&x, &t, 5).unwrap();
    for jtj in JtjEngine::ALL {
        let config = LmConfig {
            epochs: 30,
            jtj,
            ..LmConfig::default()
        };
        let mut a = student(2, 5, 3);
        let mut b = a.clone();
        let oa = run(
            &mut a,
            &data,
            &LmConfig {
                threads: Some(1),
                ..config.clone()
            },
        );
        let ob = run(
            &mut b,
            &data,
            &LmConfig {
                threads: Some(2),
                ..config
            },
        );
        assert_eq!(oa.curve, ob.curve, "{jtj}");
        assert_eq!(a, b, "{jtj}");
    }
}

#[test]
fn overflowing_data_is_a_divergence_naming_the_epoch() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let x = random_inputs(&mut rng, 1, 40);
    let t: Vec<f64> = (0..40).map(|k| if k % 2 == 0 { 1e300 } else { -1e300 }).collect();
    let data = TrainingData::new(&x, &t, 0).unwrap();
    let mut net = student(1, 2, 0);
    let err = train(&mut net, &data, &LmConfig::default(), &mut |_| {}).unwrap_err();
    assert!(matches!(err, TrainError::Diverged { epoch: 0, .. }), "{err:?}");
    assert!(err.to_string().contains("epoch 0"));
}

#[test]
fn mismatched_network_and_bad_weights_are_errors() {
    let (_, x, t) = teacher_data(1, 2, 2, 40, 0.0);
    let data = TrainingData::new(&x, &t, 0).unwrap();
    let mut net = student(3, 2, 0);
    let err = train(&mut net, &data, &LmConfig::default(), &mut |_| {}).unwrap_err();
    assert_eq!(err, TrainError::InputMismatch { network: 3, data: 2 });
    let mut net = student(2, 2, 0);
    net.params[0] = f64::NAN;
    let err = train(&mut net, &data, &LmConfig::default(), &mut |_| {}).unwrap_err();
    assert_eq!(err, TrainError::NonFiniteWeights);
    let mut net = student(2, 2, 0);
    let err = train(
        &mut net,
        &data,
        &LmConfig {
            threads: Some(0),
            ..LmConfig::default()
        },
        &mut |_| {},
    );
    assert!(matches!(err, Err(TrainError::InvalidConfig(_))));
}

#[test]
fn stop_reasons_have_stable_names() {
    let names: Vec<&str> = [
        StopReason::EpochLimit,
        StopReason::MinGradient,
        StopReason::MuMax,
        StopReason::ValidationFail,
        StopReason::Goal,
    ]
    .iter()
    .map(|s| s.name())
    .collect();
    assert_eq!(
        names,
        [
            "epoch_limit",
            "min_gradient",
            "mu_max",
            "validation_failures",
            "goal"
        ]
    );
}

#[test]
fn epoch_limit_stops_after_the_given_epochs() {
    let (_, x, t) = teacher_data(2, 2, 3, 200, 0.01);
    let data = TrainingData::new(&x, &t, 0).unwrap();
    let mut net = student(2, 3, 4);
    let config = LmConfig {
        epochs: 5,
        max_validation_failures: usize::MAX,
        threads: Some(1),
        ..LmConfig::default()
    };
    let outcome = run(&mut net, &data, &config);
    assert_eq!(outcome.stop_reason, StopReason::EpochLimit);
    assert_eq!(outcome.epochs, 5);
    assert_eq!(outcome.curve.len(), 6);
}

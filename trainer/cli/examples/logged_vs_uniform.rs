//! Issue #28's target for logs as they come: a babbling log with ±2 % timestamp jitter, float32 time and 1 % of
//! its samples dropped should train to within 1.2× of the MAE of the same data uniformly sampled.
//!
//! For each seed: babble (as `insideout simulate babble` does), write the recording as CSV (the uniform log), and a
//! copy as a logger writes it: every timestamp off by a uniform ±2 % of the period and rounded to float32, each row
//! but the first and last dropped with probability 1 %. Both go through the CSV reader and
//! `trainer::recorded::LogData` as `insideout train --data` reads them (the logged one as logged, short gaps filled,
//! and resampled as with `--resample`), train with the same request, and are scored on the four simulated test
//! movements. Prints the mean MAE over the movements of each and the ratios logged / uniform; checks on the way that
//! the reader filled exactly the samples dropped in runs of up to `MAX_INTERPOLATED_GAP` and split at the others.
//!
//! ```text
//! cargo run --release -p insideout --example logged_vs_uniform -- [--set bio] [--hidden 15] [--seconds 15]
//!     [--epochs 10000] [--seeds 3] [--drop 0.01] [--jitter 0.02]
//! ```
//!
//! The defaults take some 10 minutes per seed on 2 cores (three full trainings). Read the ratios over several
//! seeds: as logged, the network trains on exactly the uniform log's rows less the dropped ones (filled rows are
//! left out of the fit, and the time column only places the rows), so a single seed's ratio mostly shows how far
//! LM's result moves when 1 % of the samples, and with them the random split, change.

use std::path::Path;
use std::process::ExitCode;

use estimator::SensorySet;
use host_sim::{SensorPreset, SignalTable};
use trainer::pipeline::{self, DataSource, TrainRequest};
use trainer::recorded::{LogData, LogOptions, Resample, MAX_INTERPOLATED_GAP};
use trainer::seeds::mix64;

struct Options {
    set: SensorySet,
    hidden: usize,
    seconds: f64,
    epochs: usize,
    seeds: u64,
    drop: f64,
    jitter: f64,
}

fn parse() -> Result<Options, String> {
    let mut o = Options {
        set: SensorySet::BioInspired,
        hidden: 15,
        seconds: 15.0,
        epochs: 10_000,
        seeds: 3,
        drop: 0.01,
        jitter: 0.02,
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
            "--seeds" => o.seeds = value.parse().map_err(|e| bad(&e))?,
            "--drop" => o.drop = value.parse().map_err(|e| bad(&e))?,
            "--jitter" => o.jitter = value.parse().map_err(|e| bad(&e))?,
            _ => return Err(format!("unknown option {flag}")),
        }
    }
    Ok(o)
}

/// A uniform draw in [0, 1) from a seed and an index.
fn unit(seed: u64, k: usize) -> f64 {
    (mix64(seed ^ mix64(k as u64)) >> 11) as f64 / (1u64 << 53) as f64
}

/// The logger's copy of `table`: jittered float32 time, the rows `dropped` says missing.
fn as_logged(table: &SignalTable, dropped: &[bool], jitter: f64, seed: u64) -> SignalTable {
    let time = table.column("time_s").expect("a recording has time_s");
    let period = time[1] - time[0];
    let columns = table
        .names()
        .iter()
        .map(|name| {
            let v = table.column(name).expect("its own column");
            let values = (0..v.len())
                .filter(|&k| !dropped[k])
                .map(|k| {
                    if name == "time_s" {
                        let offset = jitter * period * (2.0 * unit(seed ^ 0x4a49_5454, k) - 1.0);
                        f64::from((v[k] + offset) as f32)
                    } else {
                        v[k]
                    }
                })
                .collect();
            (name.clone(), values)
        })
        .collect();
    SignalTable::from_columns(columns).expect("the recording's names, one length")
}

/// The samples in runs of up to `MAX_INTERPOLATED_GAP` dropped rows, and the number of longer runs.
fn expected_fill(dropped: &[bool]) -> (usize, usize) {
    let (mut filled, mut splits, mut run) = (0, 0, 0);
    for &d in dropped.iter().chain(std::iter::once(&false)) {
        if d {
            run += 1;
        } else if run > 0 {
            if run <= MAX_INTERPOLATED_GAP {
                filled += run;
            } else {
                splits += 1;
            }
            run = 0;
        }
    }
    (filled, splits)
}

/// Trains on `table` read as `insideout train --data` reads it and returns (mean MAE over the test movements in °,
/// the log read).
fn train_and_score(
    request: &TrainRequest,
    table: &SignalTable,
    name: &str,
    options: &LogOptions,
) -> Result<(f64, LogData), Box<dyn std::error::Error>> {
    let path = Path::new(name);
    let bytes = table.to_csv_bytes(path)?;
    let text = String::from_utf8(bytes.clone())?;
    let read = SignalTable::from_csv_text(&text, path)?;
    let log = LogData::from_table_with(path, request.sensory_set, &read, options)?;
    let source = DataSource::Log {
        crc32: estimator::crc32(&bytes),
        duration_s: log.duration_s,
    };
    let trained = pipeline::train_on_segments(
        request,
        &log.inputs,
        &log.joint_angle_rad,
        &log.segments,
        log.sample_period_s,
        source,
        &mut |_| {},
    )?;
    let movements = pipeline::simulate_test_movements(&request.plant, 0, SensorPreset::Ideal)?;
    let scores = pipeline::evaluate_model(&trained.model, None, &movements)?;
    let mae = scores.iter().map(|(_, e)| e.report.mae_deg).sum::<f64>() / scores.len() as f64;
    Ok((mae, log))
}

fn run(o: &Options) -> Result<bool, Box<dyn std::error::Error>> {
    println!(
        "set {}, H = {}, {} s babbling, ≤ {} epochs; logged: ±{} % timestamp jitter, float32 time, {} % of rows \
         dropped; MAE = mean over the 4 test movements (f32 estimator)",
        o.set,
        o.hidden,
        o.seconds,
        o.epochs,
        100.0 * o.jitter,
        100.0 * o.drop
    );
    println!(
        "seed  dropped  filled  splits  MAE uniform (°)  MAE logged (°)  ratio  MAE resampled (°)  ratio"
    );
    let (mut logged_ratios, mut resampled_ratios, mut counts_right) = (Vec::new(), Vec::new(), true);
    for seed in 0..o.seeds {
        let request = TrainRequest {
            sensory_set: o.set,
            hidden: o.hidden,
            babbling_seconds: o.seconds,
            seed,
            lm: trainer::lm::LmConfig {
                epochs: o.epochs,
                ..trainer::lm::LmConfig::default()
            },
            ..TrainRequest::default()
        };
        let babbling = pipeline::babble_for(&request)?;
        let uniform = babbling.recording.to_table();
        let n = uniform.len();
        let dropped: Vec<bool> = (0..n)
            .map(|k| k > 0 && k + 1 < n && unit(seed ^ 0x4452_4f50, k) < o.drop)
            .collect();
        let logged = as_logged(&uniform, &dropped, o.jitter, seed);
        let (mae_uniform, _) = train_and_score(&request, &uniform, "uniform.csv", &LogOptions::default())?;
        let (mae_logged, log) = train_and_score(&request, &logged, "logged.csv", &LogOptions::default())?;
        let resample = LogOptions {
            resample: Some(Resample::MedianPeriod),
        };
        let (mae_resampled, _) = train_and_score(&request, &logged, "logged.csv", &resample)?;
        let (filled, splits) = expected_fill(&dropped);
        if log.interpolated != filled || log.gaps.len() != splits {
            eprintln!(
                "seed {seed}: the reader filled {} samples and split at {} gaps; {filled} and {splits} were dropped \
                 so",
                log.interpolated,
                log.gaps.len()
            );
            counts_right = false;
        }
        let dropped_count = dropped.iter().filter(|&&d| d).count();
        println!(
            "{seed:>4}  {dropped_count:>7}  {:>6}  {:>6}  {mae_uniform:>15.3e}  {mae_logged:>14.3e}  {:>5.3}  \
             {mae_resampled:>17.3e}  {:>5.3}",
            log.interpolated,
            log.gaps.len(),
            mae_logged / mae_uniform,
            mae_resampled / mae_uniform
        );
        logged_ratios.push(mae_logged / mae_uniform);
        resampled_ratios.push(mae_resampled / mae_uniform);
    }
    let mean = |r: &[f64]| r.iter().sum::<f64>() / r.len().max(1) as f64;
    let median = |r: &[f64]| {
        let mut s = r.to_vec();
        s.sort_by(f64::total_cmp);
        match s.len() {
            0 => f64::NAN,
            n if n % 2 == 1 => s[n / 2],
            n => 0.5 * (s[n / 2 - 1] + s[n / 2]),
        }
    };
    println!(
        "ratio logged / uniform: as logged (gaps filled) mean {:.3}, median {:.3}; resampled mean {:.3}, median \
         {:.3} (target ≤ 1.2)",
        mean(&logged_ratios),
        median(&logged_ratios),
        mean(&resampled_ratios),
        median(&resampled_ratios)
    );
    Ok(counts_right)
}

fn main() -> ExitCode {
    let options = match parse() {
        Ok(o) => o,
        Err(e) => {
            eprintln!("logged_vs_uniform: {e}");
            return ExitCode::from(2);
        }
    };
    match run(&options) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("logged_vs_uniform: {e}");
            ExitCode::FAILURE
        }
    }
}

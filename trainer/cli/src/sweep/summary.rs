//! Merging trial files into the summary table: mean ± population SD of the per-trial metrics (SPEC §6.11, §9.22).

use std::collections::BTreeMap;
use std::fmt::Write as _;

use estimator::SensorySet;
use host_sim::Movement;
use serde::Serialize;

use super::plan::{Experiment, SweepValue};
use super::records::TrialResult;

/// Mean and population standard deviation (ddof 0) of a list of values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeanSd {
    /// Arithmetic mean.
    pub mean: f64,
    /// Population SD (ddof 0).
    pub sd: f64,
}

impl MeanSd {
    /// Mean ± population SD of `values` (NaN for an empty list).
    pub fn of(values: &[f64]) -> MeanSd {
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let var = values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n;
        MeanSd { mean, sd: var.sqrt() }
    }
}

/// The median of `values` (the mean of the middle two for an even count; NaN for an empty list).
pub fn median(values: &[f64]) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    match sorted.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => sorted[n / 2],
        n => 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]),
    }
}

/// One row of the summary: one experiment value × sensory set × movement.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SummaryRow {
    /// Experiment.
    pub experiment: Experiment,
    /// Parameter value.
    pub value: SweepValue,
    /// Its label.
    pub value_label: String,
    /// Sensory set.
    pub set: SensorySet,
    /// Movement.
    pub movement: Movement,
    /// Trials merged.
    pub trials: usize,
    /// MAE (degrees).
    pub mae_deg: MeanSd,
    /// Median MAE over trials (degrees): robust to the odd network that stopped early.
    pub mae_median_deg: f64,
    /// RMSE (degrees).
    pub rmse_deg: MeanSd,
    /// Max |error| (degrees).
    pub max_abs_deg: MeanSd,
    /// Epochs run.
    pub epochs: MeanSd,
    /// Best-validation epoch.
    pub best_epoch: MeanSd,
}

fn set_rank(set: SensorySet) -> usize {
    SensorySet::ALL
        .iter()
        .position(|&s| s == set)
        .unwrap_or(usize::MAX)
}

/// Groups trials by (value, set, movement), in value order (by axis value), the paper's set order and first-seen
/// movement order. Duplicate trials (same value label and trial number, e.g. from overlapping shard directories) are
/// counted once.
pub fn summarise(trials: &[TrialResult]) -> Vec<SummaryRow> {
    let mut seen = std::collections::HashSet::new();
    let mut movement_order: Vec<Movement> = Vec::new();
    // Keyed by the names, so that rows of equal rank keep the order of their names.
    type Key = (String, &'static str, &'static str);
    type Group = (Experiment, SweepValue, SensorySet, Movement, Vec<[f64; 5]>);
    let mut groups: BTreeMap<Key, Group> = BTreeMap::new();
    for trial in trials {
        if !seen.insert((trial.plan.experiment, trial.value_label.clone(), trial.trial)) {
            continue;
        }
        for network in &trial.networks {
            for score in &network.movements {
                if !movement_order.contains(&score.movement) {
                    movement_order.push(score.movement);
                }
                let key = (
                    trial.value_label.clone(),
                    network.set.cli_name(),
                    score.movement.name(),
                );
                groups
                    .entry(key)
                    .or_insert_with(|| {
                        (
                            trial.plan.experiment,
                            trial.value,
                            network.set,
                            score.movement,
                            Vec::new(),
                        )
                    })
                    .4
                    .push([
                        score.mae_deg,
                        score.rmse_deg,
                        score.max_abs_deg,
                        network.epochs as f64,
                        network.best_epoch as f64,
                    ]);
            }
        }
    }
    let mut rows: Vec<SummaryRow> = groups
        .into_iter()
        .map(
            |((value_label, _, _), (experiment, value, set, movement, metrics))| {
                let column = |i: usize| MeanSd::of(&metrics.iter().map(|m| m[i]).collect::<Vec<_>>());
                SummaryRow {
                    experiment,
                    value,
                    value_label,
                    set,
                    movement,
                    trials: metrics.len(),
                    mae_deg: column(0),
                    mae_median_deg: median(&metrics.iter().map(|m| m[0]).collect::<Vec<_>>()),
                    rmse_deg: column(1),
                    max_abs_deg: column(2),
                    epochs: column(3),
                    best_epoch: column(4),
                }
            },
        )
        .collect();
    rows.sort_by(|a, b| {
        (a.experiment as u8)
            .cmp(&(b.experiment as u8))
            .then(a.value.axis_value().total_cmp(&b.value.axis_value()))
            .then(set_rank(a.set).cmp(&set_rank(b.set)))
            .then(
                movement_order
                    .iter()
                    .position(|m| *m == a.movement)
                    .cmp(&movement_order.iter().position(|m| *m == b.movement)),
            )
    });
    rows
}

/// The summary as CSV text (one row per value × set × movement).
pub fn summary_csv(rows: &[SummaryRow]) -> String {
    let mut out = String::from(
        "experiment,value,set,movement,trials,mae_deg_mean,mae_deg_sd,rmse_deg_mean,rmse_deg_sd,\
         max_abs_deg_mean,max_abs_deg_sd,epochs_mean,best_epoch_mean\n",
    );
    for r in rows {
        let _ = writeln!(
            out,
            "{},{},{},{},{},{:e},{:e},{:e},{:e},{:e},{:e},{:.1},{:.1}",
            r.experiment,
            r.value_label,
            r.set,
            r.movement,
            r.trials,
            r.mae_deg.mean,
            r.mae_deg.sd,
            r.rmse_deg.mean,
            r.rmse_deg.sd,
            r.max_abs_deg.mean,
            r.max_abs_deg.sd,
            r.epochs.mean,
            r.best_epoch.mean
        );
    }
    out
}

/// Formats a value in degrees with 3 significant digits (scientific below 0.01).
pub fn format_deg(value: f64) -> String {
    if !value.is_finite() {
        return "—".to_string();
    }
    if value != 0.0 && value.abs() < 0.01 {
        format!("{value:.2e}")
    } else {
        format!("{value:.3}")
    }
}

/// The summary as a Markdown table per experiment: rows value × set, one column per movement, `MAE mean ± SD`.
pub fn summary_markdown(rows: &[SummaryRow]) -> String {
    let mut out = String::new();
    let mut experiments: Vec<Experiment> = rows.iter().map(|r| r.experiment).collect();
    experiments.dedup();
    for experiment in experiments {
        let rows: Vec<&SummaryRow> = rows.iter().filter(|r| r.experiment == experiment).collect();
        let mut movements: Vec<Movement> = Vec::new();
        for r in &rows {
            if !movements.contains(&r.movement) {
                movements.push(r.movement);
            }
        }
        let _ = writeln!(
            out,
            "### Experiment `{experiment}`: MAE in degrees, mean ± population SD over trials\n"
        );
        let _ = write!(out, "| value | set | trials |");
        for m in &movements {
            let _ = write!(out, " {m} |");
        }
        let _ = write!(out, "\n|---|---|---|");
        for _ in &movements {
            out.push_str("---|");
        }
        out.push('\n');
        let mut keys: Vec<(String, SensorySet)> = Vec::new();
        for r in &rows {
            let key = (r.value_label.clone(), r.set);
            if !keys.contains(&key) {
                keys.push(key);
            }
        }
        for (value, set) in keys {
            let cells: Vec<&&SummaryRow> = rows
                .iter()
                .filter(|r| r.value_label == value && r.set == set)
                .collect();
            let trials = cells.first().map_or(0, |r| r.trials);
            let _ = write!(out, "| {value} | {set} | {trials} |");
            for m in &movements {
                match cells.iter().find(|r| r.movement == *m) {
                    Some(r) => {
                        let _ = write!(
                            out,
                            " {} ± {} |",
                            format_deg(r.mae_deg.mean),
                            format_deg(r.mae_deg.sd)
                        );
                    }
                    None => out.push_str(" — |"),
                }
            }
            out.push('\n');
        }
        out.push('\n');
    }
    out
}

/// Per-trial rows as CSV text (one row per trial × set × movement), for users' own statistics.
pub fn trials_csv(trials: &[TrialResult]) -> String {
    let mut out = String::from(
        "experiment,value,trial,trial_seed,movement_seed,set,hidden,movement,mae_deg,rmse_deg,max_abs_deg,\
         extrapolating_fraction,samples,epochs,best_epoch,stop_reason,best_val_mse_rad2,train_seconds\n",
    );
    for t in trials {
        for n in &t.networks {
            for m in &n.movements {
                let _ = writeln!(
                    out,
                    "{},{},{},{},{},{},{},{},{:e},{:e},{:e},{},{},{},{},{},{:e},{:.3}",
                    t.plan.experiment,
                    t.value_label,
                    t.trial,
                    t.trial_seed,
                    t.movement_seed,
                    n.set,
                    n.hidden,
                    m.movement,
                    m.mae_deg,
                    m.rmse_deg,
                    m.max_abs_deg,
                    m.extrapolating_fraction,
                    m.samples,
                    n.epochs,
                    n.best_epoch,
                    n.stop_reason,
                    n.best_val_mse,
                    n.seconds
                );
            }
        }
    }
    out
}

pub use super::closed_loop_summary::closed_loop_markdown;

/// 15 s of babbling of the paper's plant (seed 0), the samples docs/sensors.md derives the static floors over.
fn floor_babbling() -> Option<host_sim::Recording> {
    let config = host_sim::BabblingConfig {
        duration_s: 15.0,
        seed: 0,
        ..host_sim::BabblingConfig::default()
    };
    host_sim::babble(&config).ok().map(|b| b.recording)
}

/// The static floor ([`host_sim::SensorModel::static_floor_mae_rad`]) of a sensor model over `babbling`, degrees.
fn static_floor_deg(
    babbling: &host_sim::Recording,
    preset: host_sim::SensorPreset,
    noise_scale: f64,
) -> Option<f64> {
    let floor = preset
        .model()
        .scaled(noise_scale)
        .static_floor_mae_rad(babbling, &host_sim::PlantParams::default());
    floor.is_finite().then(|| floor.to_degrees())
}

/// The real-sensors table (`sweep sensors`): per sensor model, the four sets' MAE (mean over movements and trials,
/// ± the population SD of the per-trial means), the static floor, bio ÷ floor and how far the tension sets lead the
/// motor-only ones. `None` when no trial is a sensors trial.
pub fn sensors_markdown(trials: &[TrialResult]) -> Option<String> {
    // (value order, label, preset, scale) → per set, per trial: the mean MAE over movements.
    type Key = (u8, usize, u64, String);
    let mut groups: BTreeMap<Key, (host_sim::SensorPreset, f64, [Vec<f64>; 4])> = BTreeMap::new();
    for t in trials {
        let SweepValue::Sensors {
            preset,
            noise_scale,
            input_lowpass_ms,
        } = t.value
        else {
            continue;
        };
        let preset_index = host_sim::SensorPreset::ALL
            .iter()
            .position(|&p| p == preset)
            .unwrap_or(0);
        let key = (
            u8::from(noise_scale != 1.0) + 2 * u8::from(input_lowpass_ms.is_some()),
            preset_index,
            noise_scale.to_bits(),
            t.value_label.clone(),
        );
        let entry = groups
            .entry(key)
            .or_insert_with(|| (preset, noise_scale, Default::default()));
        for n in &t.networks {
            let Some(set) = SensorySet::ALL.iter().position(|&x| x == n.set) else {
                continue;
            };
            if n.movements.is_empty() {
                continue;
            }
            let mean = n.movements.iter().map(|m| m.mae_deg).sum::<f64>() / n.movements.len() as f64;
            entry.2[set].push(mean);
        }
    }
    if groups.is_empty() {
        return None;
    }
    let mut out = String::from(
        "## Beyond the paper: real sensors\n\n`insideout sweep sensors` (docs/sensors.md): training and test data measured by the same \
         sensor model. MAE in degrees, mean over the four test movements and the trials ± the population SD of the per-trial means. \
         The static floor is what any map from one sample's signals to the angle must leave (15 s of babbling, seed 0; \
         `SensorModel::static_floor_mae_rad`); `motor-only ÷ tension` is the smaller motor-only mean over the larger tension-set mean.\n\n",
    );
    let _ = write!(out, "| sensors | N | static floor |");
    for set in SensorySet::ALL {
        let _ = write!(out, " {set} |");
    }
    out.push_str(" bio ÷ floor | motor-only ÷ tension |\n|---|---|---|---|---|---|---|---|---|\n");
    let babbling = floor_babbling();
    for ((_, _, _, label), (preset, scale, sets)) in &groups {
        let n = sets.iter().map(Vec::len).max().unwrap_or(0);
        let floor = babbling
            .as_ref()
            .and_then(|b| static_floor_deg(b, *preset, *scale));
        let means: Vec<Option<f64>> = sets
            .iter()
            .map(|v| (!v.is_empty()).then(|| MeanSd::of(v).mean))
            .collect();
        let _ = write!(
            out,
            "| {label} | {n} | {} |",
            floor.map_or("—".to_string(), |f| format!("{f:.3}°"))
        );
        for v in sets {
            if v.is_empty() {
                out.push_str(" — |");
            } else {
                let m = MeanSd::of(v);
                let _ = write!(out, " {:.3e} ± {:.1e} |", m.mean, m.sd);
            }
        }
        let pick = |set: SensorySet| {
            SensorySet::ALL
                .iter()
                .position(|&s| s == set)
                .and_then(|i| means[i])
        };
        let ratio = match (pick(SensorySet::BioInspired), floor) {
            (Some(b), Some(f)) if f > 0.0 => format!("{:.2}", b / f),
            _ => "—".to_string(),
        };
        let tension = [pick(SensorySet::AllAvailable), pick(SensorySet::BioInspired)];
        let motor = [pick(SensorySet::MotorPosVel), pick(SensorySet::AllMotor)];
        let lead = if tension.iter().chain(&motor).all(Option::is_some) {
            let worst_tension = tension.iter().flatten().fold(0.0f64, |a, &b| a.max(b));
            let best_motor = motor.iter().flatten().fold(f64::INFINITY, |a, &b| a.min(b));
            format!("{:.1}×", best_motor / worst_tension)
        } else {
            "—".to_string()
        };
        let _ = writeln!(out, " {ratio} | {lead} |");
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::super::plan::SweepPlan;
    use super::super::records::{MovementScore, NetworkResult};
    use super::*;
    use estimator::StopReason;

    #[test]
    fn median_takes_the_middle_or_the_mean_of_the_middle_two() {
        assert_eq!(median(&[3.0, 1.0, 100.0]), 3.0);
        assert_eq!(median(&[4.0, 1.0, 2.0, 100.0]), 3.0);
        assert!(median(&[]).is_nan());
    }

    fn trial(value: SweepValue, trial: usize, mae: f64) -> TrialResult {
        let plan = SweepPlan::published(Experiment::Babbling, 1);
        TrialResult {
            plan: plan.fingerprint(),
            value,
            value_label: value.label(),
            trial,
            trial_seed: trial as u64,
            movement_seed: 0,
            babbling_retries: 0,
            networks: vec![NetworkResult {
                set: SensorySet::BioInspired,
                hidden: 15,
                epochs: 100 + trial,
                best_epoch: 90,
                stop_reason: StopReason::MinGradient,
                best_val_mse: 1e-9,
                seconds: 1.0,
                movements: vec![MovementScore {
                    movement: Movement::AngleSinStiffSin,
                    mae_deg: mae,
                    rmse_deg: 2.0 * mae,
                    max_abs_deg: 10.0 * mae,
                    samples: 3000,
                    extrapolating_fraction: 0.0,
                }],
                closed_loop: Vec::new(),
            }],
            seconds: 1.0,
            version: "test".into(),
            engine: trainer::lm::ENGINE.to_string(),
            plant_effects: None,
        }
    }

    #[test]
    fn mean_and_population_sd() {
        let m = MeanSd::of(&[1.0, 3.0]);
        assert_eq!(m.mean, 2.0);
        assert_eq!(m.sd, 1.0);
    }

    #[test]
    fn summary_groups_by_value_and_counts_duplicates_once() {
        let v5 = SweepValue::BabblingSeconds(5.0);
        let v1 = SweepValue::BabblingSeconds(1.0);
        let trials = vec![
            trial(v5, 0, 1.0),
            trial(v5, 1, 3.0),
            trial(v1, 0, 10.0),
            trial(v5, 1, 3.0),
        ];
        let rows = summarise(&trials);
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0].value, v1, "values sorted by axis value");
        assert_eq!(rows[1].trials, 2);
        assert_eq!(rows[1].mae_deg.mean, 2.0);
        assert_eq!(rows[1].mae_deg.sd, 1.0);
        assert_eq!(rows[1].rmse_deg.mean, 4.0);
        let md = summary_markdown(&rows);
        assert!(md.contains("| babble-5s | bio | 2 | 2.000 ± 1.000 |"), "{md}");
        let csv = summary_csv(&rows);
        assert_eq!(csv.lines().count(), 3);
        assert_eq!(trials_csv(&trials).lines().count(), 5);
    }

    #[test]
    fn the_sensors_table_sets_each_model_beside_its_static_floor() {
        let typical = SweepValue::Sensors {
            preset: host_sim::SensorPreset::Typical,
            noise_scale: 1.0,
            input_lowpass_ms: None,
        };
        let scaled = SweepValue::Sensors {
            preset: host_sim::SensorPreset::Typical,
            noise_scale: 3.0,
            input_lowpass_ms: None,
        };
        assert!(sensors_markdown(&[trial(SweepValue::BabblingSeconds(5.0), 0, 1.0)]).is_none());
        let trials = vec![
            trial(scaled, 0, 0.5),
            trial(typical, 0, 0.1),
            trial(typical, 1, 0.3),
        ];
        let table = sensors_markdown(&trials).unwrap();
        let babbling = floor_babbling().unwrap();
        let floor = static_floor_deg(&babbling, host_sim::SensorPreset::Typical, 1.0).unwrap();
        assert!(floor > 0.0);
        let row = table
            .lines()
            .find(|l| l.starts_with("| sensors-typical |"))
            .unwrap();
        assert!(row.contains(&format!("| {floor:.3}° |")), "{row}");
        assert!(
            row.contains(&format!("| {:.2} |", 0.2 / floor)),
            "bio ÷ floor: {row}"
        );
        assert!(row.contains("| 2 |"), "N: {row}");
        // The presets come before the noise-scale axis, and the floor scales with the noise.
        let scaled_row = table
            .lines()
            .position(|l| l.starts_with("| sensors-typical-x3 |"))
            .unwrap();
        let typical_row = table
            .lines()
            .position(|l| l.starts_with("| sensors-typical |"))
            .unwrap();
        assert!(typical_row < scaled_row);
        let tripled = static_floor_deg(&babbling, host_sim::SensorPreset::Typical, 3.0).unwrap();
        assert!((tripled / floor - 3.0).abs() < 1e-9);
    }
}

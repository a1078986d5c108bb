//! `report.json` and the training-curve CSV: what a run did, with every seed and parameter needed to repeat it.
//!
//! Key names are stable (scripts read them). Angles are in degrees (`_deg`), mean squared errors in rad²
//! (`_mse`, SPEC §6.5), times in seconds.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use estimator::{SensorySet, StopReason};
use serde::{Deserialize, Serialize};
use trainer::init::Initialisation;
use trainer::lm::{EpochRecord, LmConfig, LmMode};
use trainer::metrics::MovementReport;

/// What the LM training did (SPEC §6.7–§6.8).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainingReport {
    /// Epochs run.
    pub epochs: usize,
    /// Epoch of the best validation MSE (whose weights are kept).
    pub best_epoch: usize,
    /// Why training stopped (`epoch_limit`, `min_gradient`, `mu_max`, `validation_failures`, `goal`).
    pub stop_reason: StopReason,
    /// Best validation MSE (rad²).
    pub best_val_mse: f64,
    /// Training MSE at the best epoch (rad²).
    pub train_mse_at_best: f64,
    /// Babbling test-split MSE at the best epoch (rad²; not a generalisation test, SPEC §9.16).
    pub test_mse_at_best: f64,
    /// Wall time of the LM loop (s).
    pub seconds: f64,
    /// Training samples / validation samples / test samples of the 70/15/15 split (SPEC §6.4).
    pub split: [usize; 3],
}

/// The babbling run the model was trained on (SPEC §4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BabblingReport {
    /// Seed of the babbling signal.
    pub seed: u64,
    /// Duration (s).
    pub seconds: f64,
    /// Samples (T/dt + 1).
    pub samples: usize,
    /// Rejected babbling attempts before the accepted one (SPEC §9.10).
    pub retries: u32,
    /// Integration sub-steps per 1 kHz sample (1, or 50 for 20 µs babbling).
    pub sub_steps_per_sample: u32,
}

/// The recorded log a model was trained on (`insideout train --data`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LogReport {
    /// The log file, as given.
    pub file: String,
    /// CRC-32 of the file's bytes (hex; the blob's provenance label is `log:` and this).
    pub crc32: String,
    /// Data rows in the file.
    pub rows: usize,
    /// Rows trained on (after the exclusions).
    pub rows_used: usize,
    /// Rows left out because the joint angle lay outside the hard stops.
    pub excluded_out_of_bounds: usize,
    /// Rows left out by the user's `exclude` column.
    pub excluded_flagged: usize,
    /// The sample period trained at (s): the time column's median step, or the resampling period.
    pub sample_period_s: f64,
    /// The time the rows cover, grid rows × sample period (s).
    pub duration_s: f64,
    /// Input columns the log lacked, derived by the estimator's filter (`estimator::JointStatePredictor`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub derived_columns: Vec<String>,
    /// Whether the log was resampled onto a uniform grid at `sample_period_s` (`--resample`).
    #[serde(default)]
    pub resampled: bool,
    /// The median step of the file's time column (s).
    #[serde(default)]
    pub median_step_s: f64,
    /// Rows on the time grid (gaps filled or resampled, short segments left out), before the exclusions.
    #[serde(default)]
    pub grid_rows: usize,
    /// Samples missing in gaps of up to `trainer::recorded::MAX_INTERPOLATED_GAP` samples, filled by linear
    /// interpolation for the derived rates and the input low-pass (and left out of the fit: `excluded_filled`).
    #[serde(default)]
    pub interpolated_samples: usize,
    /// Rows trained on in each segment between the longer gaps (one segment for a log without them).
    #[serde(default)]
    pub segments: Vec<usize>,
    /// The gaps the log was split at.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub gaps: Vec<trainer::recorded::Gap>,
    /// Segments left out as shorter than the rate derivation needs.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub dropped_segments: Vec<trainer::recorded::DroppedSegment>,
    /// Grid rows left out with those segments.
    #[serde(default)]
    pub excluded_short_segments: usize,
    /// Rows that fill a gap, left out of the fit (their joint angle is an interpolation, not a measurement).
    #[serde(default)]
    pub excluded_filled: usize,
    /// The column map applied (`--map`), if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub map: Option<String>,
    /// The column map's content as applied (each simulator column's source and conversion), so the report says
    /// how the log was read even when the map file changes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub map_columns: Option<trainer::recorded::ColumnMap>,
}

/// A non-ideal sensor model of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SensorsReport {
    /// The preset.
    pub preset: host_sim::SensorPreset,
    /// Its parameters.
    pub model: host_sim::SensorModel,
    /// Seed of the babbling's sensor noise (the test movements' derive from the movement seed).
    pub seed: u64,
}

/// The plant effects of a run (host_sim::effects): their preset's name (`custom` when changed from every preset)
/// and every parameter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlantEffectsReport {
    /// `friction`, `viscoelastic`, `backlash`, `drift`, `all` or `custom`.
    pub preset: String,
    /// The `--plant-effects` text that reproduces them (`all`, `ideal,backlash.play_rad=0.01`).
    pub spec: String,
    /// Every parameter.
    pub effects: host_sim::PlantEffects,
}

impl PlantEffectsReport {
    /// The report of `effects`; `None` for the ideal plant (the field is then left out of the files).
    pub fn of(effects: &host_sim::PlantEffects) -> Option<PlantEffectsReport> {
        (!effects.is_ideal()).then(|| PlantEffectsReport {
            preset: effects.label().to_string(),
            spec: effects.to_string(),
            effects: *effects,
        })
    }

    /// Pretty JSON of a simulation's provenance beside its CSV: what was simulated, with which seed, on which plant.
    pub fn provenance_json(&self, what: serde_json::Value) -> String {
        let mut text = serde_json::to_string_pretty(&serde_json::json!({
            "version": env!("CARGO_PKG_VERSION"),
            "simulated": what,
            "plant_effects": self,
        }))
        .expect("a provenance always serialises");
        text.push('\n');
        text
    }
}

/// The input low-pass of a run ([`estimator::InputLowPass`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InputLowPassReport {
    /// Time constant τ (s).
    pub time_constant_s: f32,
    /// Sample period T the filter is designed for (s).
    pub sample_period_s: f32,
    /// y ← y + α·(x − y).
    pub alpha: f32,
    /// `auto` (the sensors' recipe) or `set` (`--input-lowpass MS`).
    pub chosen: String,
}

/// The whole `report.json` of a training run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// `insideout` version that wrote this report.
    pub version: String,
    /// Sensory set (`bio`, `all`, `motor-pos-vel`, `all-motor`).
    pub sensory_set: SensorySet,
    /// Hidden units H.
    pub hidden: usize,
    /// Babbling duration (s).
    pub babbling_seconds: f64,
    /// The run's seed (babbling, split and initialisation derive from it).
    pub seed: u64,
    /// LM mode: `trainlm` or `fast`.
    pub mode: LmMode,
    /// Plant preset label (tendon preset / motor damping).
    pub plant_preset: String,
    /// Seed of the test-movement reference trajectories.
    pub movement_seed: u64,
    /// The LM configuration, every field.
    pub lm_config: LmConfig,
    /// Weight initialisation (`Uniform` or `NguyenWidrow`, SPEC §9.1).
    pub initialisation: Initialisation,
    /// Seed of the 70/15/15 split (derived from `seed`).
    pub split_seed: u64,
    /// Seed of the weight initialisation (derived from `seed`).
    pub initialisation_seed: u64,
    /// Size of the weight blob (bytes).
    pub blob_bytes: usize,
    /// The sensor model of the babbling and the test movements, with its parameters and noise seed (absent for the
    /// ideal sensors).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensors: Option<SensorsReport>,
    /// The effects of a real plant on the babbling and the test movements, with their parameters (absent for the
    /// paper's ideal plant).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plant_effects: Option<PlantEffectsReport>,
    /// The low-pass the network reads its inputs through, as stored in the blob (absent: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub input_lowpass: Option<InputLowPassReport>,
    /// The babbling run (absent when trained on a log).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub babbling: Option<BabblingReport>,
    /// The recorded log (present only when trained on one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub training_data: Option<LogReport>,
    /// Training summary.
    pub training: TrainingReport,
    /// Evaluation per movement, keyed by movement name (`angle_sin_stiff_sin`, …).
    pub movements: BTreeMap<String, MovementReport>,
    /// Files written by the run, keyed by role (`model`, `report`, `curve`, `plot_curve`, `plot_<movement>`).
    pub outputs: BTreeMap<String, String>,
}

impl Report {
    /// Pretty JSON, newline-terminated.
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).expect("a report always serialises");
        s.push('\n');
        s
    }
}

/// Header of the training-curve CSV.
pub const CURVE_CSV_HEADER: &str = "epoch,train_mse_rad2,validation_mse_rad2,test_mse_rad2,mu,gradient";

/// The training curve as CSV (header [`CURVE_CSV_HEADER`], one row per epoch, f64 in round-trip precision).
pub fn curve_csv(curve: &[EpochRecord]) -> String {
    let mut s = String::with_capacity(64 * (curve.len() + 1));
    s.push_str(CURVE_CSV_HEADER);
    s.push('\n');
    for p in curve {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{}",
            p.epoch, p.train_mse_rad2, p.validation_mse_rad2, p.test_mse_rad2, p.mu, p.gradient
        );
    }
    s
}

/// A fixed-width summary table (movement, MAE°, RMSE°, max°, extrapolating %, f32 − f64 MAE°).
pub fn summary_table(movements: &BTreeMap<String, MovementReport>) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<24} {:>8} {:>11} {:>11} {:>11} {:>8} {:>12}",
        "movement", "samples", "MAE °", "RMSE °", "max °", "extrap %", "f32-f64 °"
    );
    for (name, m) in movements {
        let diff = m
            .f32_minus_f64_mae_deg
            .map_or_else(|| "-".to_string(), |d| format!("{d:.2e}"));
        let _ = writeln!(
            s,
            "{:<24} {:>8} {:>11.3e} {:>11.3e} {:>11.3e} {:>8.2} {:>12}",
            name,
            m.samples,
            m.mae_deg,
            m.rmse_deg,
            m.max_abs_deg,
            100.0 * m.extrapolating_fraction,
            diff
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curve_csv_round_trips_values() {
        let curve = [
            EpochRecord {
                epoch: 1,
                train_mse_rad2: 0.1,
                validation_mse_rad2: 0.2,
                test_mse_rad2: 0.3,
                mu: 1e-3,
                gradient: 1.5e-7,
            },
            EpochRecord {
                epoch: 2,
                train_mse_rad2: 1.0 / 3.0,
                validation_mse_rad2: 2e-10,
                test_mse_rad2: 3e-10,
                mu: 1e-4,
                gradient: 0.0,
            },
        ];
        let csv = curve_csv(&curve);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 3);
        assert_eq!(lines[0], CURVE_CSV_HEADER);
        let fields: Vec<f64> = lines[2].split(',').map(|f| f.parse().unwrap()).collect();
        assert_eq!(fields, vec![2.0, 1.0 / 3.0, 2e-10, 3e-10, 1e-4, 0.0]);
    }

    #[test]
    fn summary_table_lists_each_movement() {
        let mut movements = BTreeMap::new();
        let m = MovementReport {
            samples: 3000,
            excluded_out_of_bounds: 0,
            mae_deg: 4.5e-4,
            rmse_deg: 6e-4,
            max_abs_deg: 2e-3,
            extrapolating_fraction: 0.25,
            f64: None,
            f32_minus_f64_mae_deg: Some(1e-6),
            max_abs_f32_f64_difference_deg: None,
        };
        movements.insert("angle_sin_stiff_sin".to_string(), m.clone());
        movements.insert("angle_step_stiff_step".to_string(), m);
        let table = summary_table(&movements);
        assert_eq!(table.lines().count(), 3);
        assert!(table.contains("angle_sin_stiff_sin"));
        assert!(table.contains("4.500e-4"));
        assert!(table.contains("25.00"));
    }
}

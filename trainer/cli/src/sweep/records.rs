//! The files a sweep leaves: one JSON record per finished trial under `<dir>/trials/<value>/trial-NNNN.json`,
//! typed (sets, movements, stop reasons and plant presets as the workspace's own types, spelled as in the files).

use std::path::{Path, PathBuf};

use estimator::{SensorySet, StopReason};
use host_sim::Movement;
use serde::{Deserialize, Serialize};

use super::error::SweepError;
use super::plan::{PlanFingerprint, SweepPlan, SweepValue, Task};

/// Scores of one network on one movement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MovementScore {
    /// The movement (`angle_sin_stiff_sin`, …).
    pub movement: Movement,
    /// Mean absolute error (degrees).
    pub mae_deg: f64,
    /// Root-mean-square error (degrees).
    pub rmse_deg: f64,
    /// Largest absolute error (degrees).
    pub max_abs_deg: f64,
    /// Samples scored.
    pub samples: usize,
    /// Fraction of samples flagged extrapolating.
    pub extrapolating_fraction: f64,
}

/// Training and scores of one sensory-set network in a trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NetworkResult {
    /// Sensory set.
    pub set: SensorySet,
    /// Hidden units.
    pub hidden: usize,
    /// Epochs run.
    pub epochs: usize,
    /// Best-validation epoch.
    pub best_epoch: usize,
    /// Why training stopped.
    pub stop_reason: StopReason,
    /// Best validation MSE (rad²).
    pub best_val_mse: f64,
    /// Training wall time (s).
    pub seconds: f64,
    /// Scores per movement.
    pub movements: Vec<MovementScore>,
    /// Closed-loop tracking per movement (`sweep closed-loop` only; absent elsewhere).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub closed_loop: Vec<ClosedLoopScore>,
}

/// One movement controlled on the network's estimate, beside true-state feedback.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClosedLoopScore {
    /// The movement.
    pub movement: Movement,
    /// How the controller was fed ([`host_sim::LoopFeedback::recipe_label`]); trials from before it was
    /// recorded ran the predictor on model tensions.
    #[serde(default = "estimate_only_recipe")]
    pub feedback: String,
    /// RMS of |x1 − x1d| over the scored window under estimate feedback (degrees); `None` if the run ended first.
    pub rms_deg: Option<f64>,
    /// Max of |x1 − x1d| there (degrees).
    pub max_deg: Option<f64>,
    /// The same RMS under true-state feedback (degrees).
    pub true_state_rms_deg: Option<f64>,
    /// The same RMS with this feedback's controller fed the true joint angle and velocity (degrees); `None` for the
    /// paper's controller (model tensions), whose baseline is `true_state_rms_deg`, and in older trials.
    #[serde(default)]
    pub same_controller_rms_deg: Option<f64>,
    /// Why and when the run under estimate feedback ended early, if it did.
    pub ended_early: Option<String>,
}

fn estimate_only_recipe() -> String {
    host_sim::LoopFeedback::estimate_only(1).recipe_label()
}

/// Everything one finished trial produced; one JSON file per trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialResult {
    /// The plan settings this trial ran under.
    pub plan: PlanFingerprint,
    /// The parameter value.
    pub value: SweepValue,
    /// Its label.
    pub value_label: String,
    /// Trial number within the value.
    pub trial: usize,
    /// The trial's seed.
    pub trial_seed: u64,
    /// The seed of the movement realisation.
    pub movement_seed: u64,
    /// Babbling retries before an accepted run.
    pub babbling_retries: u32,
    /// One entry per trained set.
    pub networks: Vec<NetworkResult>,
    /// Wall time of the whole trial (s).
    pub seconds: f64,
    /// insideout version that produced it.
    pub version: String,
    /// The numerical engine that trained its networks ([`trainer::lm::ENGINE`]); `unrecorded` in files from before
    /// the field.
    #[serde(default = "unrecorded_engine", skip_serializing_if = "is_unrecorded")]
    pub engine: String,
    /// The plant effects' parameters of a plant-effects trial (absent elsewhere, and in its files from before the
    /// field, whose preset's values were those of docs/plant-effects.md at the trial's version).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plant_effects: Option<host_sim::PlantEffects>,
}

fn unrecorded_engine() -> String {
    trainer::lm::ENGINE_UNRECORDED.to_string()
}

/// An old file's missing engine is not written back, so that rewriting a record leaves its JSON unchanged.
fn is_unrecorded(engine: &str) -> bool {
    engine == trainer::lm::ENGINE_UNRECORDED
}

/// Trials per engine, in name order; `known` says whether this build knows the engine ([`trainer::lm::KNOWN_ENGINES`]).
pub fn engine_counts(trials: &[TrialResult]) -> Vec<(String, usize, bool)> {
    let mut counts: std::collections::BTreeMap<&str, usize> = Default::default();
    for t in trials {
        *counts.entry(t.engine.as_str()).or_default() += 1;
    }
    counts
        .into_iter()
        .map(|(engine, n)| {
            (
                engine.to_string(),
                n,
                trainer::lm::KNOWN_ENGINES.contains(&engine),
            )
        })
        .collect()
}

/// What to do with one task on a (re)run.
#[derive(Debug, Clone, PartialEq)]
pub enum TaskState {
    /// Its result file exists and matches the plan: skip it.
    Finished(Box<TrialResult>),
    /// No result yet: run it.
    Pending,
}

/// Reads a trial file.
pub fn read_trial(path: &Path) -> Result<TrialResult, SweepError> {
    let text = std::fs::read_to_string(path).map_err(|source| SweepError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|e| SweepError::BadResultFile {
        path: path.to_path_buf(),
        detail: e.to_string(),
    })
}

/// Whether `task` is already finished in `sweep_dir` under `plan`. A file of another plan is an error, never
/// silently overwritten.
pub fn task_state(plan: &SweepPlan, task: &Task, sweep_dir: &Path) -> Result<TaskState, SweepError> {
    let path = task.result_path(sweep_dir);
    if !path.exists() {
        return Ok(TaskState::Pending);
    }
    let result = read_trial(&path)?;
    let fingerprint = plan.fingerprint();
    if result.plan != fingerprint {
        return Err(SweepError::PlanMismatch {
            path,
            detail: format!("file: {:?}; this run: {:?}", result.plan, fingerprint),
        });
    }
    if result.trial_seed != task.trial_seed || result.value != task.value {
        return Err(SweepError::PlanMismatch {
            path,
            detail: "trial seed or parameter value differ".into(),
        });
    }
    Ok(TaskState::Finished(Box::new(result)))
}

/// Writes a finished trial atomically to its file.
pub fn write_trial(result: &TrialResult, task: &Task, sweep_dir: &Path) -> Result<PathBuf, SweepError> {
    let path = task.result_path(sweep_dir);
    let json = serde_json::to_vec_pretty(result).map_err(|e| SweepError::BadResultFile {
        path: path.clone(),
        detail: e.to_string(),
    })?;
    if let Some(dir) = path.parent() {
        crate::output::prepare_output_dir(dir).map_err(SweepError::Output)?;
    }
    crate::output::write_atomic(&path, &json).map_err(SweepError::Output)?;
    Ok(path)
}

/// Every trial result file below `dir` (recursively), sorted by path.
pub fn find_trial_files(dir: &Path) -> Result<Vec<PathBuf>, SweepError> {
    let mut found = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let entries = std::fs::read_dir(&d).map_err(|source| SweepError::Io {
            path: d.clone(),
            source,
        })?;
        for entry in entries {
            let entry = entry.map_err(|source| SweepError::Io {
                path: d.clone(),
                source,
            })?;
            let path = entry.path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == "json")
                && path
                    .file_name()
                    .is_some_and(|n| n.to_string_lossy().starts_with("trial-"))
            {
                found.push(path);
            }
        }
    }
    found.sort();
    Ok(found)
}

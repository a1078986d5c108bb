//! The paper's five experiments (SPEC §7.1, decisions §9.2–§9.4): plans, trial seeds, sharding, resumable
//! per-trial result files.
//!
//! A sweep is a list of *tasks*, one per (parameter value, trial). Each finished task is written at once, atomically,
//! to its own JSON file under `<out>/trials/`; running the same command again skips the tasks whose file exists, so
//! an interrupted sweep loses at most the trials in flight. `--shard i/n` keeps the tasks whose global index k
//! satisfies `k mod n = i − 1`, so n machines can share one sweep and `insideout report` merges their directories.

use std::fmt;
use std::path::{Path, PathBuf};

use estimator::SensorySet;
use host_sim::{MotorDampingPreset, TendonPreset};
use serde::{Deserialize, Serialize};

/// One of the paper's five experiments (SPEC §7.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Experiment {
    /// Exp 1: babbling duration T_b ∈ {1, 2.5, 5, 7.5, 10, 15, 20, 25} s, H = 15, N = 25.
    Babbling,
    /// Exp 2: hidden units H ∈ {1, 3, …, 19}, T_b = 15 s, N = 10 (§9.3, §9.4).
    Hidden,
    /// Exp 3: movement frequency f ∈ {0.5, 1, 2, 4} Hz on the two sinusoidal-angle movements, N = 50.
    Frequency,
    /// Exp 4: 3 tendon × 3 motor-damping presets, babbling at 20 µs, N = 50.
    Plant,
    /// Exp 5: very-high tendon stiffness (k_T = 2 N, b_T = 1000 /m), stiffness range [150, 650] N·m/rad, N = 50.
    HighStiffness,
}

impl Experiment {
    /// All five, in the paper's order.
    pub const ALL: [Experiment; 5] = [
        Experiment::Babbling,
        Experiment::Hidden,
        Experiment::Frequency,
        Experiment::Plant,
        Experiment::HighStiffness,
    ];

    /// The command-line and file name (`babbling`, `hidden`, `frequency`, `plant`, `high-stiffness`).
    pub const fn name(self) -> &'static str {
        match self {
            Experiment::Babbling => "babbling",
            Experiment::Hidden => "hidden",
            Experiment::Frequency => "frequency",
            Experiment::Plant => "plant",
            Experiment::HighStiffness => "high-stiffness",
        }
    }

    /// The experiment named `name`.
    pub fn from_name(name: &str) -> Option<Experiment> {
        Experiment::ALL.into_iter().find(|e| e.name() == name)
    }

    /// Trials per parameter value (SPEC §9.4).
    pub const fn default_trials(self) -> usize {
        match self {
            Experiment::Babbling => 25,
            Experiment::Hidden => 10,
            Experiment::Frequency | Experiment::Plant | Experiment::HighStiffness => 50,
        }
    }

    /// The parameter values of the published experiment (SPEC §7.1, §9.2–§9.3).
    pub fn default_values(self) -> Vec<SweepValue> {
        match self {
            Experiment::Babbling => [1.0, 2.5, 5.0, 7.5, 10.0, 15.0, 20.0, 25.0]
                .into_iter()
                .map(SweepValue::BabblingSeconds)
                .collect(),
            Experiment::Hidden => (1..=19).step_by(2).map(SweepValue::Hidden).collect(),
            Experiment::Frequency => [0.5, 1.0, 2.0, 4.0]
                .into_iter()
                .map(SweepValue::FrequencyHz)
                .collect(),
            Experiment::Plant => {
                let mut values = Vec::with_capacity(9);
                for tendon in PLANT_SWEEP_TENDONS {
                    for damping in MotorDampingPreset::ALL {
                        values.push(SweepValue::Plant { tendon, damping });
                    }
                }
                values
            }
            Experiment::HighStiffness => vec![SweepValue::VeryHighStiffness],
        }
    }

    /// A stable small code used when deriving trial seeds.
    const fn code(self) -> u64 {
        match self {
            Experiment::Babbling => 1,
            Experiment::Hidden => 2,
            Experiment::Frequency => 3,
            Experiment::Plant => 4,
            Experiment::HighStiffness => 5,
        }
    }
}

impl fmt::Display for Experiment {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The tendons of the plant sweep, Exp 4 (SPEC §1.7; the very-high plant is Exp 5).
pub const PLANT_SWEEP_TENDONS: [TendonPreset; 3] =
    [TendonPreset::Low, TendonPreset::Medium, TendonPreset::High];

/// The value an experiment varies, for one group of trials.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind", content = "value")]
pub enum SweepValue {
    /// Babbling duration in seconds (Exp 1).
    BabblingSeconds(f64),
    /// Hidden units (Exp 2).
    Hidden(usize),
    /// Movement frequency in Hz (Exp 3).
    FrequencyHz(f64),
    /// Plant preset (Exp 4).
    Plant {
        /// Tendon preset (Low, Medium or High in the paper's sweep).
        tendon: TendonPreset,
        /// Motor-damping preset.
        damping: MotorDampingPreset,
    },
    /// The very-high-stiffness plant (Exp 5).
    VeryHighStiffness,
}

impl SweepValue {
    /// A label usable as a directory name and a table key: `babble-2.5s`, `hidden-15`, `freq-0.5hz`,
    /// `plant-low-1x`, `very-high`.
    pub fn label(&self) -> String {
        match self {
            SweepValue::BabblingSeconds(s) => format!("babble-{s}s"),
            SweepValue::Hidden(h) => format!("hidden-{h}"),
            SweepValue::FrequencyHz(f) => format!("freq-{f}hz"),
            SweepValue::Plant { tendon, damping } => format!("plant-{}-{}", tendon.name(), damping.name()),
            SweepValue::VeryHighStiffness => "very-high".to_string(),
        }
    }

    /// The value on a plot's x axis (plants are numbered 0..9 in sweep order; very-high is 0).
    pub fn axis_value(&self) -> f64 {
        match *self {
            SweepValue::BabblingSeconds(s) => s,
            SweepValue::Hidden(h) => h as f64,
            SweepValue::FrequencyHz(f) => f,
            SweepValue::Plant { tendon, damping } => {
                let t = TendonPreset::ALL.iter().position(|&x| x == tendon).unwrap_or(0);
                let d = MotorDampingPreset::ALL
                    .iter()
                    .position(|&x| x == damping)
                    .unwrap_or(0);
                (3 * t + d) as f64
            }
            SweepValue::VeryHighStiffness => 0.0,
        }
    }

    /// Whether this value may be used in `experiment`.
    pub fn belongs_to(&self, experiment: Experiment) -> bool {
        matches!(
            (experiment, self),
            (Experiment::Babbling, SweepValue::BabblingSeconds(_))
                | (Experiment::Hidden, SweepValue::Hidden(_))
                | (Experiment::Frequency, SweepValue::FrequencyHz(_))
                | (Experiment::Plant, SweepValue::Plant { .. })
                | (Experiment::HighStiffness, SweepValue::VeryHighStiffness)
        )
    }
}

/// Which part of a sweep this process runs: `index` of `count` (1-based, as on the command line `--shard 2/4`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// 1-based shard number.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl Shard {
    /// The whole sweep.
    pub const WHOLE: Shard = Shard { index: 1, count: 1 };

    /// Whether the task with global index `task` belongs to this shard.
    pub fn owns(&self, task: usize) -> bool {
        task % self.count == self.index - 1
    }
}

impl std::str::FromStr for Shard {
    type Err = SweepError;

    fn from_str(text: &str) -> Result<Shard, SweepError> {
        let bad = || SweepError::BadShard(text.to_string());
        let (i, n) = text.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index == 0 || index > count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// What a sweep runs. Everything that changes a trial's numbers is here and is recorded in every result file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepPlan {
    /// The experiment.
    pub experiment: Experiment,
    /// Parameter values, in order.
    pub values: Vec<SweepValue>,
    /// Trials per value.
    pub trials: usize,
    /// The experiment seed: trial seeds and the movement realisation derive from it (SPEC §9.4, §9.23).
    pub seed: u64,
    /// LM epoch limit (10 000 in the paper, SPEC §6.7).
    pub epochs: usize,
    /// LM mode name (`trainlm` or `fast`).
    pub mode: String,
    /// Hidden units where the experiment does not vary them (15, SPEC §7.1).
    pub hidden: usize,
    /// Babbling seconds where the experiment does not vary them (15, SPEC §7.1).
    pub babbling_seconds: f64,
    /// The sensory sets trained in each trial, in order (all four, SPEC §6.1).
    pub sets: Vec<SensorySet>,
}

impl SweepPlan {
    /// The published plan of `experiment` with experiment seed `seed`.
    pub fn published(experiment: Experiment, seed: u64) -> SweepPlan {
        SweepPlan {
            experiment,
            values: experiment.default_values(),
            trials: experiment.default_trials(),
            seed,
            epochs: 10_000,
            mode: "trainlm".to_string(),
            hidden: 15,
            babbling_seconds: 15.0,
            sets: SensorySet::ALL.to_vec(),
        }
    }

    /// Checks the plan, naming what is wrong.
    pub fn validate(&self) -> Result<(), SweepError> {
        if self.trials == 0 {
            return Err(SweepError::InvalidPlan("--trials must be at least 1".into()));
        }
        if self.values.is_empty() {
            return Err(SweepError::InvalidPlan("the parameter list is empty".into()));
        }
        if self.sets.is_empty() {
            return Err(SweepError::InvalidPlan("no sensory set to train".into()));
        }
        if self.epochs == 0 {
            return Err(SweepError::InvalidPlan("--epochs must be at least 1".into()));
        }
        for value in &self.values {
            if !value.belongs_to(self.experiment) {
                return Err(SweepError::InvalidPlan(format!(
                    "value {} does not belong to experiment {}",
                    value.label(),
                    self.experiment
                )));
            }
            let ok = match *value {
                SweepValue::BabblingSeconds(s) => s.is_finite() && s > 0.0,
                SweepValue::Hidden(h) => h >= 1,
                SweepValue::FrequencyHz(f) => f.is_finite() && f > 0.0,
                _ => true,
            };
            if !ok {
                return Err(SweepError::InvalidPlan(format!(
                    "invalid parameter value {}",
                    value.label()
                )));
            }
        }
        Ok(())
    }

    /// Every task of the sweep in global order: values outer, trials inner.
    pub fn tasks(&self) -> Vec<Task> {
        let mut tasks = Vec::with_capacity(self.values.len() * self.trials);
        for (value_index, value) in self.values.iter().enumerate() {
            for trial in 0..self.trials {
                tasks.push(Task {
                    index: tasks.len(),
                    value_index,
                    value: *value,
                    trial,
                    trial_seed: trial_seed(self.seed, self.experiment, value, trial),
                });
            }
        }
        tasks
    }

    /// The part of a result file that must agree for a finished trial to be reused.
    pub fn fingerprint(&self) -> PlanFingerprint {
        PlanFingerprint {
            experiment: self.experiment,
            seed: self.seed,
            epochs: self.epochs,
            mode: self.mode.clone(),
            hidden: self.hidden,
            babbling_seconds: self.babbling_seconds,
            sets: self.sets.iter().map(|s| s.cli_name().to_string()).collect(),
        }
    }
}

/// The plan settings recorded in every trial file; a rerun reuses a file only when they match.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanFingerprint {
    /// Experiment.
    pub experiment: Experiment,
    /// Experiment seed.
    pub seed: u64,
    /// LM epoch limit.
    pub epochs: usize,
    /// LM mode.
    pub mode: String,
    /// Hidden units where not varied.
    pub hidden: usize,
    /// Babbling seconds where not varied.
    pub babbling_seconds: f64,
    /// Trained sets (cli names).
    pub sets: Vec<String>,
}

/// One trial of one parameter value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Task {
    /// Global index in the sweep (what `--shard` divides).
    pub index: usize,
    /// Index of the value in the plan.
    pub value_index: usize,
    /// The parameter value.
    pub value: SweepValue,
    /// Trial number within the value, from 0.
    pub trial: usize,
    /// The trial's own seed (babbling, split and initialisation derive from it).
    pub trial_seed: u64,
}

impl Task {
    /// Where this task's result lives under a sweep directory.
    pub fn result_path(&self, sweep_dir: &Path) -> PathBuf {
        sweep_dir
            .join("trials")
            .join(self.value.label())
            .join(format!("trial-{:04}.json", self.trial))
    }
}

/// SplitMix64's finaliser: a well-mixed, portable 64-bit hash step.
fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// FNV-1a of a string: the value label enters the seed, so a custom list reproduces the same trials per value.
fn fnv1a(text: &str) -> u64 {
    text.bytes().fold(0xCBF2_9CE4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01B3)
    })
}

/// The seed of trial `trial` of `value` in `experiment` under experiment seed `seed` (SPEC §9.4).
pub fn trial_seed(seed: u64, experiment: Experiment, value: &SweepValue, trial: usize) -> u64 {
    let mut h = mix64(seed);
    h = mix64(h ^ experiment.code());
    h = mix64(h ^ fnv1a(&value.label()));
    mix64(h ^ trial as u64)
}

/// The seed of the movement realisation shared by all trials of an experiment (SPEC §3.1: one realisation).
pub fn movement_seed(seed: u64, experiment: Experiment) -> u64 {
    mix64(mix64(seed ^ 0x4D4F_5645) ^ experiment.code())
}

/// Errors of sweep planning, running and reporting.
#[derive(Debug)]
#[non_exhaustive]
pub enum SweepError {
    /// `--shard` is not `i/n` with 1 ≤ i ≤ n.
    BadShard(String),
    /// The plan is unusable.
    InvalidPlan(String),
    /// A result file exists but belongs to another plan.
    PlanMismatch {
        /// The file.
        path: PathBuf,
        /// What differs.
        detail: String,
    },
    /// A result file could not be read or parsed.
    BadResultFile {
        /// The file.
        path: PathBuf,
        /// Why.
        detail: String,
    },
    /// Reading or writing a file failed.
    Io {
        /// The path.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// An output file could not be written.
    Output(crate::output::OutputError),
    /// A trial failed.
    Trial {
        /// The task's value label.
        value: String,
        /// The trial number.
        trial: usize,
        /// What went wrong.
        detail: String,
    },
    /// An interrupt stopped the sweep after its trials in flight had finished.
    Interrupted {
        /// Trials left for a rerun.
        not_started: usize,
    },
}

impl fmt::Display for SweepError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SweepError::BadShard(text) => {
                write!(
                    f,
                    "--shard {text:?} is not of the form i/n with 1 <= i <= n (e.g. --shard 2/4)"
                )
            }
            SweepError::InvalidPlan(why) => write!(f, "invalid sweep: {why}"),
            SweepError::PlanMismatch { path, detail } => write!(
                f,
                "{} holds a trial of a different sweep ({detail}); use another --out directory or remove it",
                path.display()
            ),
            SweepError::BadResultFile { path, detail } => {
                write!(f, "cannot read trial result {}: {detail}", path.display())
            }
            SweepError::Io { path, source } => write!(f, "{}: {source}", path.display()),
            SweepError::Output(e) => e.fmt(f),
            SweepError::Trial { value, trial, detail } => {
                write!(f, "trial {trial} of {value} failed: {detail}")
            }
            SweepError::Interrupted { not_started } => write!(
                f,
                "interrupted: {not_started} trials not started; rerun the same command to run them"
            ),
        }
    }
}

impl std::error::Error for SweepError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            SweepError::Io { source, .. } => Some(source),
            SweepError::Output(e) => Some(e),
            _ => None,
        }
    }
}

/// Scores of one network on one movement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MovementScore {
    /// Movement name (`angle_sin_stiff_sin`, …).
    pub movement: String,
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
    /// Sensory set (cli name).
    pub set: String,
    /// Hidden units.
    pub hidden: usize,
    /// Epochs run.
    pub epochs: usize,
    /// Best-validation epoch.
    pub best_epoch: usize,
    /// Why training stopped.
    pub stop_reason: String,
    /// Best validation MSE (rad²).
    pub best_val_mse: f64,
    /// Training wall time (s).
    pub seconds: f64,
    /// Scores per movement.
    pub movements: Vec<MovementScore>,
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn published_plans_match_spec_7_1() {
        let babbling = SweepPlan::published(Experiment::Babbling, 0);
        assert_eq!(babbling.values.len(), 8);
        assert_eq!(babbling.values[1], SweepValue::BabblingSeconds(2.5));
        assert_eq!(babbling.trials, 25);
        let hidden = SweepPlan::published(Experiment::Hidden, 0);
        let hs: Vec<f64> = hidden.values.iter().map(|v| v.axis_value()).collect();
        assert_eq!(hs, vec![1.0, 3.0, 5.0, 7.0, 9.0, 11.0, 13.0, 15.0, 17.0, 19.0]);
        assert_eq!(hidden.trials, 10);
        assert_eq!(SweepPlan::published(Experiment::Plant, 0).values.len(), 9);
        assert_eq!(
            SweepPlan::published(Experiment::HighStiffness, 0).tasks().len(),
            50
        );
        for e in Experiment::ALL {
            SweepPlan::published(e, 0).validate().unwrap();
            assert_eq!(Experiment::from_name(e.name()), Some(e));
        }
    }

    #[test]
    fn trial_seeds_are_distinct_and_depend_on_value_label_not_position() {
        let plan = SweepPlan::published(Experiment::Babbling, 7);
        let tasks = plan.tasks();
        let mut seeds: Vec<u64> = tasks.iter().map(|t| t.trial_seed).collect();
        seeds.sort_unstable();
        seeds.dedup();
        assert_eq!(seeds.len(), tasks.len());
        let mut reordered = plan.clone();
        reordered.values.reverse();
        let moved = reordered
            .tasks()
            .into_iter()
            .find(|t| t.value == tasks[0].value && t.trial == 0)
            .unwrap();
        assert_eq!(moved.trial_seed, tasks[0].trial_seed);
        assert_ne!(
            trial_seed(8, Experiment::Babbling, &tasks[0].value, 0),
            tasks[0].trial_seed
        );
    }

    #[test]
    fn shards_partition_the_tasks() {
        let tasks = SweepPlan::published(Experiment::Hidden, 0).tasks();
        let shards: Vec<Shard> = (1..=3).map(|i| Shard { index: i, count: 3 }).collect();
        for task in &tasks {
            assert_eq!(shards.iter().filter(|s| s.owns(task.index)).count(), 1);
        }
        assert_eq!("2/3".parse::<Shard>().unwrap(), shards[1]);
        for bad in ["0/3", "4/3", "1/0", "x", "1-2"] {
            assert!(
                matches!(bad.parse::<Shard>(), Err(SweepError::BadShard(_))),
                "{bad}"
            );
        }
    }

    #[test]
    fn invalid_plans_are_refused_with_the_reason() {
        let mut plan = SweepPlan::published(Experiment::Babbling, 0);
        plan.values.push(SweepValue::Hidden(3));
        let err = plan.validate().unwrap_err().to_string();
        assert!(err.contains("hidden-3"), "{err}");
        plan.values = vec![SweepValue::BabblingSeconds(-1.0)];
        assert!(plan.validate().is_err());
        plan.values = vec![SweepValue::BabblingSeconds(1.0)];
        plan.trials = 0;
        assert!(plan.validate().unwrap_err().to_string().contains("--trials"));
    }
}

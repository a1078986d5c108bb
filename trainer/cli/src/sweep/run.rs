//! Running a sweep: one babbling run per trial, the four sensory-set networks trained on it, each scored on the
//! experiment's movements (SPEC §6.1, §7.1). Trials run in parallel (rayon), each finished one written at once.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use std::fmt;

use estimator::SensorySet;
use host_sim::{
    simulate_closed_loop, BabblingConfig, ClosedLoopConfig, ClosedLoopRun, Feedback, MotorDampingPreset,
    Movement, MovementConfig, PlantParams, SimError, TendonPreset,
};
use rayon::prelude::*;
use trainer::init::Initialisation;
use trainer::lm::LmConfig;
use trainer::pipeline::{evaluate_model, train_on_recording, PipelineError, TestMovement, TrainRequest};

use super::claims;
use super::plan::{movement_seed, Experiment, Shard, SweepError, SweepPlan, SweepValue, Task, TrialLayout};
use super::records::{
    find_trial_files, read_trial, task_state, write_trial, ClosedLoopScore, MovementScore, NetworkResult,
    TaskState, TrialResult,
};

/// How to run a sweep.
#[derive(Debug, Clone)]
pub struct SweepRun {
    /// What to run.
    pub plan: SweepPlan,
    /// Where trial files go (`<dir>/trials/<value>/trial-NNNN.json`).
    pub out_dir: PathBuf,
    /// Which share of the tasks this process runs.
    pub shard: Shard,
    /// Trials run at once (default: the number of cores). Each trial's LM runs single-threaded when > 1.
    pub jobs: usize,
    /// Stop starting new trials after this many have finished (None: run all). For tests of interruption.
    pub stop_after: Option<usize>,
    /// Stop starting new trials once this much wall time has passed; the trials in flight still finish and are
    /// written (None: no limit). For batch jobs with a wall-time limit: the rest runs on a rerun.
    pub time_limit: Option<std::time::Duration>,
    /// Set from outside (e.g. by a Ctrl-C handler) to start no new trial; the trials in flight still finish and
    /// are written (None: no such flag).
    pub cancel: Option<std::sync::Arc<AtomicBool>>,
}

/// What a sweep run did.
#[derive(Debug, Clone, Default)]
pub struct SweepOutcome {
    /// Tasks of this shard.
    pub tasks_in_shard: usize,
    /// Trials found finished and skipped.
    pub skipped: usize,
    /// Trials run and written now.
    pub ran: usize,
    /// Files written.
    pub written: Vec<PathBuf>,
    /// Trials that failed (each with its error); their files were not written.
    pub failed: Vec<String>,
    /// Pending trials not started because the run stopped early (time limit, cancel flag or `stop_after`).
    pub not_started: usize,
    /// Whether the cancel flag stopped the run (rather than the time limit or `stop_after`).
    pub cancelled: bool,
    /// Pending trials that another worker on the same directory claimed or finished first (not run here).
    pub taken_elsewhere: usize,
    /// Wall time (s).
    pub seconds: f64,
}

/// Progress events, for a progress bar.
#[derive(Debug, Clone)]
pub enum SweepProgress {
    /// The run starts `pending` trials (after skipping the finished ones).
    Start {
        /// Trials to run.
        pending: usize,
        /// Trials skipped as finished.
        skipped: usize,
    },
    /// One trial finished (or failed).
    TrialDone {
        /// Its value label.
        value: String,
        /// Its trial number.
        trial: usize,
        /// Whether it failed.
        failed: bool,
        /// Wall time since the run started (s).
        elapsed_s: f64,
    },
    /// Another worker on the same directory holds or finished a trial of this run's list.
    TakenElsewhere {
        /// Its value label.
        value: String,
        /// Its trial number.
        trial: usize,
    },
}

/// The babbling of one task (SPEC §7.1: duration, plant and 20 µs upsampling by experiment).
pub fn babbling_config(plan: &SweepPlan, task: &Task) -> BabblingConfig {
    let duration_s = match task.value {
        SweepValue::BabblingSeconds(s) => s,
        _ => plan.settings.babbling_seconds,
    };
    match task.value {
        SweepValue::Plant(preset) => BabblingConfig::upsampled(preset.params(), duration_s, task.trial_seed),
        SweepValue::VeryHighStiffness => BabblingConfig::upsampled(
            PlantParams::with_presets(TendonPreset::VeryHigh, MotorDampingPreset::Nominal),
            duration_s,
            task.trial_seed,
        ),
        SweepValue::PlantEffects(preset) => BabblingConfig {
            duration_s,
            seed: task.trial_seed,
            plant: PlantParams {
                effects: preset.effects(),
                ..PlantParams::default()
            },
            ..BabblingConfig::default()
        },
        _ => BabblingConfig {
            duration_s,
            seed: task.trial_seed,
            ..BabblingConfig::default()
        },
    }
}

/// The test movements of one experiment value (SPEC §3.5–§3.7), all from the experiment's one realisation.
pub fn movement_configs(
    experiment: Experiment,
    value: &SweepValue,
    seed: u64,
) -> Result<Vec<MovementConfig>, SweepError> {
    let seed = movement_seed(seed, experiment);
    let err = |e: host_sim::SimError| SweepError::InvalidPlan(format!("{}: {e}", value.label()));
    Ok(match *value {
        SweepValue::BabblingSeconds(_)
        | SweepValue::Hidden(_)
        | SweepValue::Sensors { .. }
        | SweepValue::ClosedLoop { .. } => Movement::ALL
            .iter()
            .map(|&m| MovementConfig::main(m, seed))
            .collect(),
        SweepValue::FrequencyHz(f) => [Movement::AngleSinStiffSin, Movement::AngleSinStiffStep]
            .into_iter()
            .map(|m| MovementConfig::frequency_variant(m, f, seed).map_err(err))
            .collect::<Result<_, _>>()?,
        SweepValue::Plant(p) => Movement::ALL
            .iter()
            .map(|&m| MovementConfig::plant_variant(m, p.tendon, p.damping, seed))
            .collect(),
        SweepValue::VeryHighStiffness => Movement::ALL
            .iter()
            .map(|&m| MovementConfig::very_high_stiffness(m, seed))
            .collect(),
        SweepValue::PlantEffects(preset) => Movement::ALL
            .iter()
            .map(|&m| MovementConfig {
                plant: PlantParams {
                    effects: preset.effects(),
                    ..PlantParams::default()
                },
                ..MovementConfig::main(m, seed)
            })
            .collect(),
    })
}

/// A key under which values share their movements (Exps 1–2 all use the main movements).
fn movement_key(value: &SweepValue) -> String {
    match value {
        SweepValue::BabblingSeconds(_) | SweepValue::Hidden(_) => "main".to_string(),
        other => other.label(),
    }
}

/// The test movements as the sensors of `value` measure them (unchanged for the paper's experiments); the noise of
/// movement i is seeded from the experiment's movement seed, the value's label and i.
fn measure_movements(
    value: &SweepValue,
    mut movements: Vec<TestMovement>,
    movement_seed: u64,
) -> Result<Vec<TestMovement>, host_sim::TableError> {
    if let Some(model) = value.sensor_model() {
        let label = trainer::seeds::mix64(
            value
                .seed_label()
                .bytes()
                .fold(0, |h, b| h.rotate_left(5) ^ u64::from(b)),
        );
        for (i, m) in movements.iter_mut().enumerate() {
            let seed = trainer::seeds::mix64(movement_seed ^ label ^ i as u64);
            m.recording = model.apply(&m.recording, seed)?;
        }
    }
    Ok(movements)
}

fn simulate(configs: &[MovementConfig]) -> Result<Vec<TestMovement>, SimError> {
    configs.iter().map(TestMovement::simulate).collect()
}

fn lm_config(plan: &SweepPlan, jobs: usize) -> LmConfig {
    LmConfig {
        mode: plan.settings.mode,
        epochs: plan.settings.epochs,
        threads: (jobs > 1).then_some(1),
        ..LmConfig::default()
    }
}

/// What stopped one trial.
#[derive(Debug)]
#[non_exhaustive]
pub enum TrialError {
    /// The babbling failed.
    Babbling(SimError),
    /// Training or scoring one set's network failed.
    Network {
        /// The set.
        set: SensorySet,
        /// Why.
        source: PipelineError,
    },
    /// The trial file could not be written.
    Write(SweepError),
    /// The sensor model could not be applied to the babbling.
    Sensors(host_sim::TableError),
    /// The closed-loop movements could not be set up.
    ClosedLoop(String),
}

impl fmt::Display for TrialError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TrialError::Babbling(e) => write!(f, "babbling failed: {e}"),
            TrialError::Network { set, source } => write!(f, "{set} network: {source}"),
            TrialError::Write(e) => e.fmt(f),
            TrialError::Sensors(e) => write!(f, "sensor model: {e}"),
            TrialError::ClosedLoop(e) => write!(f, "closed loop: {e}"),
        }
    }
}

impl std::error::Error for TrialError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            TrialError::Babbling(e) => Some(e),
            TrialError::Network { source, .. } => Some(source),
            TrialError::Write(e) => Some(e),
            TrialError::Sensors(e) => Some(e),
            TrialError::ClosedLoop(_) => None,
        }
    }
}

/// Runs one trial: babble, train every set of the plan, score each on `movements`.
pub fn run_trial(
    plan: &SweepPlan,
    task: &Task,
    lm: &LmConfig,
    movements: &[TestMovement],
) -> Result<TrialResult, TrialError> {
    let mut results = run_trial_group(plan, std::slice::from_ref(task), lm, &[movements])?;
    Ok(results.remove(0))
}

/// Runs the tasks of one trial together: babble once (from the first task's value and seed), train every set of the
/// plan once, and score each network on every task's movements (`movements[i]` for `tasks[i]`). One task for a
/// per-value plan; the pending values of one trial for a paired one (SPEC §9.24). Each result records the group's
/// wall time shared equally among its tasks.
pub fn run_trial_group(
    plan: &SweepPlan,
    tasks: &[Task],
    lm: &LmConfig,
    movements: &[&[TestMovement]],
) -> Result<Vec<TrialResult>, TrialError> {
    let started = Instant::now();
    let first = tasks.first().expect("a trial group has a task");
    debug_assert_eq!(tasks.len(), movements.len());
    debug_assert!(tasks.iter().all(|t| t.trial_seed == first.trial_seed));
    let babbling_config = babbling_config(plan, first);
    let babbling = host_sim::babble(&babbling_config).map_err(TrialError::Babbling)?;
    // Beyond the paper: the babbling as the value's sensors measure it (noise seeded from the trial).
    let recording: std::borrow::Cow<'_, host_sim::Recording> = match first.value.sensor_model() {
        Some(model) => std::borrow::Cow::Owned(
            model
                .apply(
                    &babbling.recording,
                    trainer::seeds::Seeds::derive(first.trial_seed).sensors,
                )
                .map_err(TrialError::Sensors)?,
        ),
        None => std::borrow::Cow::Borrowed(&babbling.recording),
    };
    let hidden = match first.value {
        SweepValue::Hidden(h) => h,
        _ => plan.settings.hidden,
    };
    // Closed loop (beyond the paper): the movements under true-state feedback, once per task.
    type LoopSetup = Option<(
        u16,
        host_sim::SensorPreset,
        Vec<ClosedLoopConfig>,
        Vec<ClosedLoopRun>,
    )>;
    let closed_loop: Vec<LoopSetup> = tasks
        .iter()
        .map(|task| match task.value {
            SweepValue::ClosedLoop {
                delay_samples,
                sensors,
            } => {
                // The sensors' noise in the loop: a stream of its own, from the trial's seed.
                let sensor_seed = trainer::seeds::mix64(
                    trainer::seeds::Seeds::derive(task.trial_seed).sensors ^ 0x636c_6f73_6564,
                );
                let configs: Vec<ClosedLoopConfig> =
                    movement_configs(plan.settings.experiment, &task.value, plan.settings.seed)
                        .map_err(|e| TrialError::ClosedLoop(e.to_string()))?
                        .into_iter()
                        .map(|movement| ClosedLoopConfig {
                            sensors: sensors.model(),
                            sensor_seed,
                            ..ClosedLoopConfig::new(movement)
                        })
                        .collect();
                let truth = configs
                    .iter()
                    .map(|c| simulate_closed_loop(c, Feedback::TrueState))
                    .collect::<Result<Vec<_>, _>>()
                    .map_err(TrialError::Babbling)?;
                Ok(Some((delay_samples, sensors, configs, truth)))
            }
            _ => Ok(None),
        })
        .collect::<Result<_, TrialError>>()?;
    let mut networks: Vec<Vec<NetworkResult>> =
        vec![Vec::with_capacity(plan.settings.sets.len()); tasks.len()];
    for &set in &plan.settings.sets {
        let request = TrainRequest {
            sensory_set: set,
            hidden,
            babbling_seconds: babbling_config.duration_s,
            seed: first.trial_seed,
            plant: babbling_config.plant,
            babbling_sub_steps: babbling_config.sub_steps_per_sample,
            lm: lm.clone(),
            initialisation: Initialisation::Uniform,
            // The sweep measures the recording through its value's sensor model itself, and filters the inputs
            // only where the value says so.
            sensors: host_sim::SensorPreset::Ideal,
            input_filter: first.value.input_lowpass_s().map_or(
                trainer::pipeline::InputFilterChoice::Off,
                trainer::pipeline::InputFilterChoice::TimeConstant,
            ),
        };
        let network_error = |source| TrialError::Network { set, source };
        let trained = train_on_recording(&request, &recording, &mut |_| {}).map_err(network_error)?;
        for ((per_task, task_movements), loop_setup) in networks.iter_mut().zip(movements).zip(&closed_loop) {
            let scores = evaluate_model(&trained.model, None, task_movements).map_err(network_error)?;
            let mut loop_scores = Vec::new();
            if let Some((delay_samples, sensors, configs, truth)) = loop_setup {
                loop_scores =
                    closed_loop_scores(&trained.model, set, *sensors, *delay_samples, configs, truth)
                        .map_err(TrialError::Babbling)?;
            }
            per_task.push(NetworkResult {
                set,
                hidden,
                epochs: trained.outcome.epochs,
                best_epoch: trained.outcome.best_epoch,
                stop_reason: trained.outcome.stop_reason,
                best_val_mse: trained.outcome.best_validation_mse_rad2,
                seconds: trained.outcome.seconds,
                movements: scores
                    .iter()
                    .map(|(movement, e)| MovementScore {
                        movement: *movement,
                        mae_deg: e.report.mae_deg,
                        rmse_deg: e.report.rmse_deg,
                        max_abs_deg: e.report.max_abs_deg,
                        samples: e.report.samples,
                        extrapolating_fraction: e.report.extrapolating_fraction,
                    })
                    .collect(),
                closed_loop: loop_scores,
            });
        }
    }
    let seconds = started.elapsed().as_secs_f64() / tasks.len() as f64;
    Ok(tasks
        .iter()
        .zip(networks)
        .map(|(task, networks)| TrialResult {
            plan: plan.fingerprint(),
            value: task.value,
            value_label: task.value.label(),
            trial: task.trial,
            trial_seed: task.trial_seed,
            movement_seed: movement_seed(plan.settings.seed, plan.settings.experiment),
            babbling_retries: babbling.retries,
            networks,
            seconds,
            version: env!("CARGO_PKG_VERSION").to_string(),
            engine: trainer::lm::ENGINE.to_string(),
            plant_effects: match task.value {
                SweepValue::PlantEffects(preset) => Some(preset.effects()),
                _ => None,
            },
        })
        .collect())
}

/// A network's closed-loop scores on each movement of `configs` (`truth`: their true-state runs): the paper's
/// controller on each feedback of [`host_sim::LoopFeedback::studied`], then each portable controller
/// (`insideout-control`, f32) on [`host_sim::LoopFeedback::portable`], each beside itself on the true joint angle
/// and velocity.
fn closed_loop_scores(
    model: &trainer::HostModel,
    set: estimator::SensorySet,
    sensors: host_sim::SensorPreset,
    delay_samples: u16,
    configs: &[ClosedLoopConfig],
    truth: &[ClosedLoopRun],
) -> Result<Vec<ClosedLoopScore>, SimError> {
    type Controller = Option<host_sim::PortableController>;
    let mut runs: Vec<(Controller, host_sim::LoopFeedback, String)> =
        host_sim::LoopFeedback::studied(set, delay_samples)
            .into_iter()
            .map(|feedback| (None, feedback, feedback.recipe_label()))
            .collect();
    for kind in host_sim::control::ControllerKind::ALL {
        let feedback = host_sim::LoopFeedback::portable(set, sensors, delay_samples);
        let controller = host_sim::PortableController {
            settings: host_sim::control::ControlSettings::recommended(kind),
            precision: host_sim::Precision::F32,
        };
        let label = format!("{} (f32): {}", kind.name(), feedback.recipe_label());
        runs.push((Some(controller), feedback, label));
    }
    let mut scores = Vec::new();
    for (controller, feedback, label) in runs {
        let simulate = |config: &ClosedLoopConfig, fed: Feedback<'_>| match &controller {
            None => simulate_closed_loop(config, fed),
            Some(c) => host_sim::simulate_with_controller(config, c, fed),
        };
        for (config, true_run) in configs.iter().zip(truth) {
            let same = match (controller, feedback.tensions) {
                (None, host_sim::ControllerTensions::Model) => None,
                (_, tensions) => simulate(config, Feedback::TrueJointState { tensions })?
                    .tracking_error_deg()
                    .map(|t| t.0),
            };
            let mut estimator = trainer::closed_loop::ModelEstimator::new(model);
            let run = simulate(
                config,
                Feedback::Estimated {
                    estimator: &mut estimator,
                    delay_samples: feedback.delay_samples,
                    filter: feedback.filter,
                    tensions: feedback.tensions,
                },
            )?;
            let tracking = run.tracking_error_deg();
            scores.push(ClosedLoopScore {
                movement: config.movement.movement,
                feedback: label.clone(),
                rms_deg: tracking.map(|t| t.0),
                max_deg: tracking.map(|t| t.1),
                true_state_rms_deg: true_run.tracking_error_deg().map(|t| t.0),
                same_controller_rms_deg: same,
                ended_early: run
                    .ended_early
                    .map(|e| format!("{} at {:.3} s", e.reason, e.time_s)),
            });
        }
    }
    Ok(scores)
}

/// Runs the pending trials of `run.shard`, skipping finished ones; each finished trial is written at once.
///
/// A failed trial does not stop the others; it is listed in [`SweepOutcome::failed`] and has no file, so a rerun
/// tries it again.
pub fn run_sweep(
    run: &SweepRun,
    on_progress: &(dyn Fn(&SweepProgress) + Sync),
) -> Result<SweepOutcome, SweepError> {
    let started = Instant::now();
    let plan = &run.plan;
    plan.validate()?;
    crate::output::prepare_output_dir(&run.out_dir).map_err(SweepError::Output)?;
    let lm = lm_config(plan, run.jobs);

    let mine: Vec<Task> = plan
        .tasks()
        .into_iter()
        .filter(|t| run.shard.owns(t.index))
        .collect();
    let mut outcome = SweepOutcome {
        tasks_in_shard: mine.len(),
        ..SweepOutcome::default()
    };
    let mut pending = Vec::new();
    for task in mine {
        match task_state(plan, &task, &run.out_dir)? {
            TaskState::Finished(_) => outcome.skipped += 1,
            TaskState::Pending => pending.push(task),
        }
    }
    on_progress(&SweepProgress::Start {
        pending: pending.len(),
        skipped: outcome.skipped,
    });

    // One realisation of the movements per experiment value, simulated once and shared by its trials.
    let mut configs: HashMap<String, (SweepValue, Vec<MovementConfig>)> = HashMap::new();
    for task in &pending {
        let key = movement_key(&task.value);
        if let std::collections::hash_map::Entry::Vacant(slot) = configs.entry(key) {
            slot.insert((
                task.value,
                movement_configs(plan.settings.experiment, &task.value, plan.settings.seed)?,
            ));
        }
    }
    let movement_seed = movement_seed(plan.settings.seed, plan.settings.experiment);
    let simulated: Vec<(String, Result<Vec<TestMovement>, String>)> = configs
        .into_par_iter()
        .map(|(key, (value, c))| {
            let m = simulate(&c)
                .map_err(|e| e.to_string())
                .and_then(|m| measure_movements(&value, m, movement_seed).map_err(|e| e.to_string()));
            (key, m)
        })
        .collect();
    let mut movements: HashMap<String, Vec<TestMovement>> = HashMap::new();
    for (key, result) in simulated {
        let m = result
            .map_err(|detail| SweepError::InvalidPlan(format!("the test movements of {key}: {detail}")))?;
        movements.insert(key, m);
    }

    // Jobs: one task each, or, in a paired plan, the pending values of one trial together.
    let mut jobs: Vec<Vec<Task>> = if plan.settings.layout == TrialLayout::Paired {
        let mut by_trial: std::collections::BTreeMap<usize, Vec<Task>> = Default::default();
        for task in &pending {
            by_trial.entry(task.trial).or_default().push(*task);
        }
        by_trial.into_values().collect()
    } else {
        pending.iter().map(|t| vec![*t]).collect()
    };
    // Round by round: trial 0 of every value, then trial 1, …, each worker taking the next job as it frees up.
    // A stopped sweep then leaves every value with N or N + 1 trials, and no core idles at the end of a round.
    jobs.sort_by_key(|job| (job[0].trial, job[0].value_index));
    let next = AtomicUsize::new(0);
    let finished = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    let cancelled = AtomicBool::new(false);
    let taken_elsewhere = AtomicUsize::new(0);
    // Keyed by (job position, task within the job), to list the outcomes in job order.
    type Outcomes = Vec<((usize, usize), Result<PathBuf, String>)>;
    let results: Mutex<Outcomes> = Mutex::new(Vec::new());
    let push_result = |key: (usize, usize), result: Result<PathBuf, String>| {
        results
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
            .push((key, result));
    };
    let workers = run.jobs.max(1).min(jobs.len().max(1));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(workers)
        .build()
        .map_err(|e| SweepError::InvalidPlan(format!("cannot start {} worker threads: {e}", run.jobs)))?;
    pool.scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|_| loop {
                if run.time_limit.is_some_and(|limit| started.elapsed() >= limit) {
                    stop.store(true, Ordering::SeqCst);
                }
                if run.cancel.as_ref().is_some_and(|c| c.load(Ordering::SeqCst)) {
                    cancelled.store(true, Ordering::SeqCst);
                    stop.store(true, Ordering::SeqCst);
                }
                if stop.load(Ordering::SeqCst) {
                    break;
                }
                let position = next.fetch_add(1, Ordering::SeqCst);
                let Some(job) = jobs.get(position) else {
                    break;
                };
                // Another worker (process or host) on the same directory may have finished or claimed some of it
                // since the scan above: run only under this worker's claims.
                let elsewhere = |task: &Task| {
                    taken_elsewhere.fetch_add(1, Ordering::SeqCst);
                    on_progress(&SweepProgress::TakenElsewhere {
                        value: task.value.label(),
                        trial: task.trial,
                    });
                };
                let mut claimed: Vec<(usize, Task, claims::Claim)> = Vec::with_capacity(job.len());
                let mut held_elsewhere = false;
                for (k, task) in job.iter().enumerate() {
                    match claim_task(&task.result_path(&run.out_dir)) {
                        Ok(Some(claim)) => claimed.push((k, *task, claim)),
                        Ok(None) if task.result_path(&run.out_dir).exists() => elsewhere(task),
                        Ok(None) => {
                            held_elsewhere = true;
                            elsewhere(task);
                        }
                        Err(e) => push_result(
                            (position, k),
                            Err(format!("trial {} of {}: {e}", task.trial, task.value.label())),
                        ),
                    }
                }
                if held_elsewhere {
                    // Another worker runs this trial: leave all of it to that worker.
                    for (_, task, claim) in claimed.drain(..) {
                        drop(claim);
                        elsewhere(&task);
                    }
                }
                if claimed.is_empty() {
                    continue;
                }
                let tasks: Vec<Task> = claimed.iter().map(|(_, task, _)| *task).collect();
                let task_movements: Vec<&[TestMovement]> = tasks
                    .iter()
                    .map(|t| movements[&movement_key(&t.value)].as_slice())
                    .collect();
                let group = run_trial_group(plan, &tasks, &lm, &task_movements);
                let done = finished.fetch_add(tasks.len(), Ordering::SeqCst) + tasks.len();
                if run.stop_after.is_some_and(|n| done >= n) {
                    stop.store(true, Ordering::SeqCst);
                }
                for (i, (k, task, claim)) in claimed.into_iter().enumerate() {
                    let result = match &group {
                        Ok(trials) => write_trial(&trials[i], &task, &run.out_dir)
                            .map_err(|e| TrialError::Write(e).to_string()),
                        Err(e) => Err(e.to_string()),
                    };
                    drop(claim);
                    on_progress(&SweepProgress::TrialDone {
                        value: task.value.label(),
                        trial: task.trial,
                        failed: result.is_err(),
                        elapsed_s: started.elapsed().as_secs_f64(),
                    });
                    push_result(
                        (position, k),
                        result.map_err(|e| format!("trial {} of {}: {e}", task.trial, task.value.label())),
                    );
                }
            });
        }
    });
    let mut results = results
        .into_inner()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    results.sort_by_key(|(key, _)| *key);
    outcome.taken_elsewhere = taken_elsewhere.into_inner();
    outcome.not_started = pending.len() - results.len() - outcome.taken_elsewhere;
    outcome.cancelled = outcome.not_started > 0 && cancelled.load(Ordering::SeqCst);
    let results = results.into_iter().map(|(_, result)| result);
    for result in results {
        match result {
            Ok(path) => {
                outcome.ran += 1;
                outcome.written.push(path);
            }
            Err(e) => outcome.failed.push(e),
        }
    }
    outcome.seconds = started.elapsed().as_secs_f64();
    Ok(outcome)
}

/// Claims the task whose result goes to `result_path` ([`claims::try_claim`]); `None` when another worker holds it or
/// its result file exists (checked again under the claim).
fn claim_task(result_path: &Path) -> Result<Option<claims::Claim>, SweepError> {
    if result_path.exists() {
        return Ok(None);
    }
    if let Some(dir) = result_path.parent() {
        crate::output::prepare_output_dir(dir).map_err(SweepError::Output)?;
    }
    let claim = claims::try_claim(result_path)?;
    Ok(claim.filter(|_| !result_path.exists()))
}

/// Reads every trial file below each of `dirs`.
pub fn collect_trials(dirs: &[&Path]) -> Result<Vec<TrialResult>, SweepError> {
    let mut trials = Vec::new();
    for dir in dirs {
        for path in find_trial_files(dir)? {
            trials.push(read_trial(&path)?);
        }
    }
    Ok(trials)
}

/// Parses a wall time such as `90m`, `2h30m`, `45s` or `1h` (units h, m, s; whole numbers) for `--time-limit`.
pub fn parse_duration(text: &str) -> Result<std::time::Duration, SweepError> {
    let bad = || SweepError::BadDuration(text.to_string());
    let mut seconds: u64 = 0;
    let mut number = String::new();
    for c in text.trim().chars() {
        if c.is_ascii_digit() {
            number.push(c);
            continue;
        }
        let unit = match c {
            'h' => 3600,
            'm' => 60,
            's' => 1,
            _ => return Err(bad()),
        };
        let value: u64 = number.parse().map_err(|_| bad())?;
        seconds = value
            .checked_mul(unit)
            .and_then(|v| seconds.checked_add(v))
            .ok_or_else(bad)?;
        number.clear();
    }
    if !number.is_empty() || seconds == 0 {
        return Err(bad());
    }
    Ok(std::time::Duration::from_secs(seconds))
}

//! The main job (what `insideout` and `insideout train` run): train one network with the trainer library, score it
//! on the four test movements, and write the blob, `report.json`, the training curve and the plots.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use host_sim::Babbling;
use trainer::evaluate::Evaluation;
use trainer::lm::EpochRecord;
use trainer::metrics::MovementReport;
use trainer::pipeline::{self, PipelineError, RequestError, TrainRequest, TrainedModel};

use crate::job_report::{curve_csv, BabblingReport, Report, TrainingReport};
use crate::output::{prepare_output_dir, write_atomic, OutputError};
use crate::plots::{plot_movement, plot_training_curve, PlotError};

/// The main job: what `insideout` and `insideout train` run.
#[derive(Debug, Clone)]
pub struct JobRequest {
    /// What to train.
    pub train: TrainRequest,
    /// Seed of the test movements' reference trajectories.
    pub movement_seed: u64,
    /// Output directory (created if missing).
    pub out_dir: PathBuf,
    /// Whether to draw the PNG plots.
    pub plots: bool,
}

impl Default for JobRequest {
    fn default() -> Self {
        JobRequest {
            train: TrainRequest::default(),
            movement_seed: 0,
            out_dir: PathBuf::from("out"),
            plots: true,
        }
    }
}

/// File names inside the output directory.
pub mod files {
    /// The weight blob.
    pub const MODEL: &str = "model.postcard";
    /// The report.
    pub const REPORT: &str = "report.json";
    /// The per-epoch training curve.
    pub const CURVE_CSV: &str = "training_curve.csv";
    /// The training-curve plot.
    pub const CURVE_PNG: &str = "training_curve.png";

    /// The plot of one movement.
    pub fn movement_png(name: &str) -> String {
        format!("movement_{name}.png")
    }
}

/// What stopped the main job.
#[derive(Debug)]
#[non_exhaustive]
pub enum JobError {
    /// The request was refused before any work; the message names the command-line flag.
    Request(RequestError),
    /// Babbling, training or scoring failed.
    Pipeline(PipelineError),
    /// An output could not be written.
    Output(OutputError),
    /// A plot could not be drawn.
    Plot(PlotError),
}

impl fmt::Display for JobError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            JobError::Request(RequestError::Hidden(h)) => write!(
                f,
                "--hidden {h} is out of range: use 1 to {} hidden units",
                trainer::HOST_MAX_HIDDEN
            ),
            JobError::Request(RequestError::BabblingSeconds(s)) => {
                write!(f, "--babble-seconds {s} must be a positive number of seconds")
            }
            JobError::Request(RequestError::NoEpochs) => f.write_str("--epochs must be at least 1"),
            JobError::Request(e) => e.fmt(f),
            JobError::Pipeline(e) => e.fmt(f),
            JobError::Output(e) => e.fmt(f),
            JobError::Plot(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for JobError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            JobError::Request(e) => Some(e),
            JobError::Pipeline(e) => Some(e),
            JobError::Output(e) => Some(e),
            JobError::Plot(e) => Some(e),
        }
    }
}

impl From<PipelineError> for JobError {
    fn from(e: PipelineError) -> Self {
        match e {
            PipelineError::InvalidRequest(r) => JobError::Request(r),
            other => JobError::Pipeline(other),
        }
    }
}

impl From<OutputError> for JobError {
    fn from(e: OutputError) -> Self {
        JobError::Output(e)
    }
}

impl From<PlotError> for JobError {
    fn from(e: PlotError) -> Self {
        JobError::Plot(e)
    }
}

/// What the main job produced.
#[derive(Debug, Clone)]
pub struct JobResult {
    /// The report (also written to `report.json`).
    pub report: Report,
    /// The trained model.
    pub trained: TrainedModel,
    /// Every file written, in order.
    pub written: Vec<PathBuf>,
}

/// Runs the main job: checks the request and the output directory first, babbles, trains, simulates and scores the
/// four movements, then writes the curve CSV, the plots, the blob and `report.json` (each atomically; nothing is
/// written before all the computing succeeded).
pub fn run_job(job: &JobRequest, on_epoch: &mut dyn FnMut(&EpochRecord)) -> Result<JobResult, JobError> {
    job.train.validate().map_err(JobError::Request)?;
    prepare_output_dir(&job.out_dir)?;
    let (babbling, trained) = pipeline::train_model(&job.train, on_epoch)?;
    let movements = pipeline::simulate_test_movements(&job.train.plant, job.movement_seed)?;
    let evaluations = pipeline::evaluate_model(&trained.model, Some(&trained.f64_network), &movements)?;

    let dir = &job.out_dir;
    let path = |name: &str| dir.join(name);
    let mut outputs = BTreeMap::new();
    let mut written = Vec::new();
    write_atomic(
        &path(files::CURVE_CSV),
        curve_csv(&trained.outcome.curve).as_bytes(),
    )?;
    outputs.insert("curve".to_string(), files::CURVE_CSV.to_string());
    written.push(path(files::CURVE_CSV));
    if job.plots {
        let t = &job.train;
        let run_label = format!(
            "{}, H = {}, {} s babbling, seed {}, {}",
            t.sensory_set, t.hidden, t.babbling_seconds, t.seed, t.lm.mode
        );
        let title = format!("LM training curve: {run_label}");
        plot_training_curve(
            &path(files::CURVE_PNG),
            &title,
            &trained.outcome.curve,
            trained.outcome.best_epoch,
        )?;
        outputs.insert("plot_curve".to_string(), files::CURVE_PNG.to_string());
        written.push(path(files::CURVE_PNG));
        for (movement, e) in &evaluations {
            let file = files::movement_png(movement.name());
            let title = format!("{movement} (seed {}): {run_label}, f32", job.movement_seed);
            plot_movement(&path(&file), &title, &e.time_s, &e.truth_rad, &e.estimate_rad)?;
            outputs.insert(format!("plot_{movement}"), file.clone());
            written.push(path(&file));
        }
    }
    write_atomic(&path(files::MODEL), &trained.blob)?;
    outputs.insert("model".to_string(), files::MODEL.to_string());
    written.push(path(files::MODEL));
    outputs.insert("report".to_string(), files::REPORT.to_string());

    let report = build_report(job, &babbling, &trained, &evaluations, outputs);
    write_atomic(&path(files::REPORT), report.to_json().as_bytes())?;
    written.push(path(files::REPORT));
    Ok(JobResult {
        report,
        trained,
        written,
    })
}

/// Assembles `report.json` for a job.
pub fn build_report(
    job: &JobRequest,
    babbling: &Babbling,
    trained: &TrainedModel,
    evaluations: &[(host_sim::Movement, Evaluation)],
    outputs: BTreeMap<String, String>,
) -> Report {
    let t = &job.train;
    let o = &trained.outcome;
    let movements: BTreeMap<String, MovementReport> = evaluations
        .iter()
        .map(|(m, e)| (m.name().to_string(), e.report.clone()))
        .collect();
    Report {
        version: env!("CARGO_PKG_VERSION").to_string(),
        sensory_set: t.sensory_set,
        hidden: t.hidden,
        babbling_seconds: t.babbling_seconds,
        seed: t.seed,
        mode: t.lm.mode,
        plant_preset: t.plant.preset_name(),
        movement_seed: job.movement_seed,
        lm_config: t.lm.clone(),
        babbling: BabblingReport {
            seed: trained.seeds.babbling,
            seconds: t.babbling_seconds,
            samples: babbling.recording.len(),
            retries: babbling.retries,
            sub_steps_per_sample: t.babbling_sub_steps,
        },
        training: TrainingReport {
            epochs: o.epochs,
            best_epoch: o.best_epoch,
            stop_reason: o.stop_reason,
            best_val_mse: o.best_validation_mse_rad2,
            train_mse_at_best: o.train_mse_rad2_at_best,
            test_mse_at_best: o.test_mse_rad2_at_best,
            seconds: o.seconds,
            split: trained.split,
        },
        initialisation: t.initialisation,
        split_seed: trained.seeds.split,
        initialisation_seed: trained.seeds.initialisation,
        blob_bytes: trained.blob.len(),
        movements,
        outputs,
    }
}

/// The check every output path gets before work starts: its directory exists (or is created) and is writable.
pub fn check_output_file_dir(path: &Path) -> Result<(), OutputError> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    prepare_output_dir(dir)
}

//! The main job (what `insideout` and `insideout train` run): train one network with the trainer library, score it
//! on the four test movements, and write the blob, `report.json`, the training curve and the plots.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use host_sim::{Babbling, SignalTable, TableError};
use trainer::evaluate::Evaluation;
use trainer::lm::EpochRecord;
use trainer::metrics::MovementReport;
use trainer::pipeline::DataSource;
use trainer::pipeline::{self, PipelineError, RequestError, TrainRequest, TrainedModel};
use trainer::recorded::{ColumnMap, LogData, LogError, LogOptions, MapError};

use crate::job_report::{curve_csv, BabblingReport, LogReport, Report, TrainingReport};
use crate::output::{prepare_new_output_dir, prepare_output_dir, write_atomic, OutputError};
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
    /// Train on this recorded log (a CSV with the simulator's column names) instead of simulated babbling; the
    /// test movements are then not simulated (score the model with `insideout evaluate --data`).
    pub data: Option<PathBuf>,
    /// With `data`: a JSON map from the simulator's column names to the log's columns and their unit conversions
    /// ([`trainer::recorded::ColumnMap`]).
    pub map: Option<PathBuf>,
    /// With `data`: resample the log onto a uniform grid (`--resample`).
    pub resample: Option<trainer::recorded::Resample>,
}

impl Default for JobRequest {
    fn default() -> Self {
        JobRequest {
            train: TrainRequest::default(),
            movement_seed: 0,
            out_dir: PathBuf::from("out"),
            plots: true,
            data: None,
            map: None,
            resample: None,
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
    /// The log given with `--data` could not be read.
    ReadLog {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// The log given with `--data` is not a readable CSV table.
    Table(TableError),
    /// The log cannot be trained on.
    Log(LogError),
    /// The column map given with `--map` could not be read, or does not fit the log.
    Map(MapError),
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
            JobError::ReadLog { path, source } => {
                write!(
                    f,
                    "cannot read the log {} ({source}; check the --data path)",
                    path.display()
                )
            }
            JobError::Table(e) => write!(f, "--data: {e}"),
            JobError::Log(e) => write!(f, "--data: {e}"),
            JobError::Map(e) => write!(f, "--map: {e}"),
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
            JobError::ReadLog { source, .. } => Some(source),
            JobError::Table(e) => Some(e),
            JobError::Log(e) => Some(e),
            JobError::Map(e) => Some(e),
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
///
/// A run that fails leaves nothing behind: the files it wrote before the failure (a plot that could not be drawn
/// comes after the training curve) are removed, and so is the output directory (and its parents) if the run
/// created it and it is empty again.
pub fn run_job(job: &JobRequest, on_epoch: &mut dyn FnMut(&EpochRecord)) -> Result<JobResult, JobError> {
    job.train.validate().map_err(JobError::Request)?;
    let created = prepare_new_output_dir(&job.out_dir)?;
    let mut written = Vec::new();
    let result = run_job_in_dir(job, on_epoch, &mut written);
    if result.is_err() {
        for file in &written {
            let _ = std::fs::remove_file(file);
        }
        created.remove_if_empty();
    }
    result
}

/// [`run_job`] after its checks, into the prepared output directory; every file written is pushed to `written`.
fn run_job_in_dir(
    job: &JobRequest,
    on_epoch: &mut dyn FnMut(&EpochRecord),
    written: &mut Vec<PathBuf>,
) -> Result<JobResult, JobError> {
    let (source, trained) = match &job.data {
        None => {
            let (babbling, trained) = pipeline::train_model(&job.train, on_epoch)?;
            (TrainedOn::Babbling(Box::new(babbling)), trained)
        }
        Some(path) => {
            let (log, trained) = train_on_log(job, path, on_epoch)?;
            (TrainedOn::Log(Box::new(log)), trained)
        }
    };
    let evaluations = match source {
        TrainedOn::Babbling(_) => {
            let movements =
                pipeline::simulate_test_movements(&job.train.plant, job.movement_seed, job.train.sensors)?;
            pipeline::evaluate_model(&trained.model, Some(&trained.f64_network), &movements)?
        }
        TrainedOn::Log(_) => Vec::new(),
    };

    let dir = &job.out_dir;
    let path = |name: &str| dir.join(name);
    let mut outputs = BTreeMap::new();
    write_atomic(
        &path(files::CURVE_CSV),
        curve_csv(&trained.outcome.curve).as_bytes(),
    )?;
    outputs.insert("curve".to_string(), files::CURVE_CSV.to_string());
    written.push(path(files::CURVE_CSV));
    if job.plots {
        let t = &job.train;
        let data_label = match &source {
            TrainedOn::Babbling(_) => format!("{} s babbling", t.babbling_seconds),
            TrainedOn::Log(log) => format!("log {}", log.file),
        };
        let run_label = format!(
            "{}, H = {}, {data_label}, seed {}, {}",
            t.sensory_set, t.hidden, t.seed, t.lm.mode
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

    let report = build_report(job, &source, &trained, &evaluations, outputs);
    write_atomic(&path(files::REPORT), report.to_json().as_bytes())?;
    written.push(path(files::REPORT));
    Ok(JobResult {
        report,
        trained,
        written: written.clone(),
    })
}

/// What a job's network was trained on.
#[derive(Debug, Clone)]
pub enum TrainedOn {
    /// Simulated babbling.
    Babbling(Box<Babbling>),
    /// A recorded log.
    Log(Box<LogReport>),
}

/// Reads, checks and trains on the log at `path` (`insideout train --data`).
fn train_on_log(
    job: &JobRequest,
    path: &Path,
    on_epoch: &mut dyn FnMut(&EpochRecord),
) -> Result<(LogReport, TrainedModel), JobError> {
    // Read once: the CRC is of exactly the bytes parsed.
    let read_error = |source| JobError::ReadLog {
        path: path.to_path_buf(),
        source,
    };
    let bytes = std::fs::read(path).map_err(read_error)?;
    let crc32 = estimator::crc32(&bytes);
    let text = String::from_utf8(bytes)
        .map_err(|e| read_error(std::io::Error::new(std::io::ErrorKind::InvalidData, e)))?;
    let map = job.map.as_deref().map(read_column_map).transpose()?;
    // Only the columns training reads must hold numbers: a NaN elsewhere in the log does not stop it.
    let read = trainer::recorded::columns_read(job.train.sensory_set, map.as_ref());
    let mut table = SignalTable::from_csv_text_checking(&text, path, |name| read.iter().any(|r| r == name))
        .map_err(JobError::Table)?;
    if let (Some(map), Some(map_path)) = (&map, &job.map) {
        table = map.apply(map_path, path, &table).map_err(JobError::Map)?;
    }
    let options = LogOptions {
        resample: job.resample,
    };
    let log =
        LogData::from_table_with(path, job.train.sensory_set, &table, &options).map_err(JobError::Log)?;
    let source = DataSource::Log {
        crc32,
        duration_s: log.duration_s,
    };
    let trained = pipeline::train_on_segments(
        &job.train,
        &log.inputs,
        &log.joint_angle_rad,
        &log.segments,
        log.sample_period_s,
        source,
        on_epoch,
    )?;
    let report = LogReport {
        file: path.display().to_string(),
        crc32: format!("{crc32:08x}"),
        rows: log.rows,
        rows_used: log.joint_angle_rad.len(),
        excluded_out_of_bounds: log.excluded_out_of_bounds,
        excluded_flagged: log.excluded_flagged,
        sample_period_s: log.sample_period_s,
        duration_s: log.duration_s,
        derived_columns: log.derived.clone(),
        resampled: log.resampled,
        median_step_s: log.median_step_s,
        grid_rows: log.grid_rows,
        interpolated_samples: log.interpolated,
        segments: log.segments.clone(),
        gaps: log.gaps.clone(),
        dropped_segments: log.dropped_segments.clone(),
        excluded_short_segments: log.excluded_short_segments,
        excluded_filled: log.excluded_filled,
        map: job.map.as_ref().map(|m| m.display().to_string()),
        map_columns: map,
    };
    Ok((report, trained))
}

/// Reads a `--map` file ([`ColumnMap::read`]: JSON, or TOML for a `.toml` file).
pub fn read_column_map(path: &Path) -> Result<ColumnMap, JobError> {
    ColumnMap::read(path).map_err(JobError::Map)
}

/// Assembles `report.json` for a job.
pub fn build_report(
    job: &JobRequest,
    source: &TrainedOn,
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
        babbling_seconds: match source {
            TrainedOn::Babbling(_) => t.babbling_seconds,
            TrainedOn::Log(log) => log.duration_s,
        },
        seed: t.seed,
        mode: t.lm.mode,
        plant_preset: match source {
            TrainedOn::Babbling(_) => t.plant.preset_name(),
            TrainedOn::Log(log) => format!("log:{}", log.crc32),
        },
        movement_seed: job.movement_seed,
        lm_config: t.lm.clone(),
        sensors: (t.sensors != host_sim::SensorPreset::Ideal).then(|| crate::job_report::SensorsReport {
            preset: t.sensors,
            model: t.sensors.model(),
            seed: trained.seeds.sensors,
        }),
        plant_effects: match source {
            TrainedOn::Babbling(_) => crate::job_report::PlantEffectsReport::of(&t.plant.effects),
            TrainedOn::Log(_) => None,
        },
        input_lowpass: trained
            .model
            .input_filter
            .map(|f| crate::job_report::InputLowPassReport {
                time_constant_s: f.time_constant_s,
                sample_period_s: f.sample_period_s,
                alpha: f.alpha,
                chosen: match t.input_filter {
                    trainer::pipeline::InputFilterChoice::TimeConstant(_) => "set",
                    _ => "auto",
                }
                .to_string(),
            }),
        babbling: match source {
            TrainedOn::Babbling(babbling) => Some(BabblingReport {
                seed: trained.seeds.babbling,
                seconds: t.babbling_seconds,
                samples: babbling.recording.len(),
                retries: babbling.retries,
                sub_steps_per_sample: t.babbling_sub_steps,
            }),
            TrainedOn::Log(_) => None,
        },
        training_data: match source {
            TrainedOn::Babbling(_) => None,
            TrainedOn::Log(log) => Some(LogReport::clone(log)),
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

//! The whole job as library calls: babble → train → encode → evaluate on the test movements → write outputs.
//!
//! The binary (`insideout`) is a thin layer over this module, and sweeps reuse it: training one sensory set on one
//! babbling run and scoring it on given movements is [`train_on_recording`] followed by [`evaluate_model`].
//!
//! Seeds: the run's `seed` drives the babbling signal directly; the 70/15/15 split and the weight initialisation use
//! seeds derived from it ([`Seeds::derive`]), so that the three random streams are independent. All three are
//! recorded in `report.json`.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use estimator::{BlobError, Provenance, SensorySet};
use host_sim::{
    Babbling, BabblingConfig, MotorDampingPreset, Movement, MovementConfig, PlantParams, Recording, SimError,
    TendonPreset,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::data::{DataError, TrainingData};
use crate::evaluate::{evaluate, EvalData, EvalError, Evaluation, F64Network, HostModel, HOST_MAX_HIDDEN};
use crate::init::{initialise, Initialisation};
use crate::lm::{self, EpochRecord, GradientNorm, LmConfig, LmMode, TrainError, TrainOutcome};
use crate::network::{Mlp, NetworkError};
use crate::output::{prepare_output_dir, write_atomic, OutputError};
use crate::plots::{plot_movement, plot_training_curve, PlotError};
use crate::report::{curve_csv, BabblingReport, CurvePoint, MovementReport, Report, TrainingReport};

/// Anything that can stop a pipeline step.
#[derive(Debug)]
#[non_exhaustive]
pub enum PipelineError {
    /// A request parameter is out of range.
    InvalidRequest(String),
    /// The simulator failed (babbling retries exhausted, slack tendon, …).
    Sim(SimError),
    /// The training data were refused (non-finite, empty, …).
    Data(DataError),
    /// The network could not be built.
    Network(NetworkError),
    /// LM training failed (divergence, …).
    Train(TrainError),
    /// The trained weights could not be encoded or decoded as a blob.
    Blob(BlobError),
    /// Evaluation failed.
    Eval(EvalError),
    /// An output could not be written.
    Output(OutputError),
    /// A plot could not be drawn.
    Plot(PlotError),
}

impl fmt::Display for PipelineError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PipelineError::InvalidRequest(m) => f.write_str(m),
            PipelineError::Sim(e) => write!(f, "simulation failed: {e}"),
            PipelineError::Data(e) => write!(f, "training data refused: {e}"),
            PipelineError::Network(e) => write!(f, "network: {e}"),
            PipelineError::Train(e) => write!(f, "training failed: {e}"),
            PipelineError::Blob(e) => write!(f, "weight blob: {e}"),
            PipelineError::Eval(e) => write!(f, "evaluation failed: {e}"),
            PipelineError::Output(e) => e.fmt(f),
            PipelineError::Plot(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for PipelineError {}

macro_rules! from_error {
    ($($variant:ident($ty:ty)),*) => {
        $(impl From<$ty> for PipelineError {
            fn from(e: $ty) -> Self {
                PipelineError::$variant(e)
            }
        })*
    };
}
from_error!(
    Sim(SimError),
    Data(DataError),
    Network(NetworkError),
    Train(TrainError),
    Blob(BlobError),
    Eval(EvalError),
    Output(OutputError),
    Plot(PlotError)
);

/// The three seeds of a training run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct Seeds {
    /// Babbling signal (SPEC §4).
    pub babbling: u64,
    /// 70/15/15 data division (SPEC §6.4).
    pub split: u64,
    /// Weight initialisation (SPEC §6.6).
    pub initialisation: u64,
}

/// SplitMix64 finaliser: a well-mixed 64-bit function of `x`.
fn splitmix64(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

impl Seeds {
    /// The babbling uses `seed` itself; split and initialisation use SplitMix64 of `seed` with stream tags 1 and 2.
    pub fn derive(seed: u64) -> Seeds {
        Seeds {
            babbling: seed,
            split: splitmix64(seed ^ 0x5350_4c49_5400_0001),
            initialisation: splitmix64(seed ^ 0x494e_4954_0000_0002),
        }
    }
}

/// What to train (defaults: the main job of the issue — bio-inspired, H = 15, 15 s babbling, seed 0, trainlm,
/// 10 000 epochs, the default plant).
#[derive(Debug, Clone)]
pub struct TrainRequest {
    /// Sensory set.
    pub sensory_set: SensorySet,
    /// Hidden units H.
    pub hidden: usize,
    /// Babbling duration (s).
    pub babbling_seconds: f64,
    /// The run's seed ([`Seeds::derive`]).
    pub seed: u64,
    /// Plant parameters of the babbling (and of the test movements of [`run_job`]).
    pub plant: PlantParams,
    /// Integration sub-steps per 1 kHz babbling sample: 1 (Exps 1–3) or 50 (the 20 µs babbling of Exps 4–5,
    /// SPEC §9.15).
    pub babbling_sub_steps: u32,
    /// LM settings (mode, epochs, …).
    pub lm: LmConfig,
    /// Weight initialisation.
    pub initialisation: Initialisation,
}

impl Default for TrainRequest {
    fn default() -> Self {
        TrainRequest {
            sensory_set: SensorySet::BioInspired,
            hidden: 15,
            babbling_seconds: 15.0,
            seed: 0,
            plant: PlantParams::default(),
            babbling_sub_steps: 1,
            lm: LmConfig::default(),
            initialisation: Initialisation::Uniform,
        }
    }
}

impl TrainRequest {
    /// Checks the parameters the simulator and LM code do not check themselves.
    pub fn validate(&self) -> Result<(), PipelineError> {
        if self.hidden == 0 || self.hidden > HOST_MAX_HIDDEN {
            return Err(PipelineError::InvalidRequest(format!(
                "--hidden {} is out of range: use 1 to {HOST_MAX_HIDDEN} hidden units",
                self.hidden
            )));
        }
        if !(self.babbling_seconds.is_finite() && self.babbling_seconds > 0.0) {
            return Err(PipelineError::InvalidRequest(format!(
                "--babble-seconds {} must be a positive number of seconds",
                self.babbling_seconds
            )));
        }
        if self.lm.epochs == 0 {
            return Err(PipelineError::InvalidRequest(
                "--epochs must be at least 1".into(),
            ));
        }
        Ok(())
    }
}

/// The trainer-defined `training_mode` code stored in a blob's provenance: bit 0 = fast LM mode, bit 1 =
/// Nguyen–Widrow initialisation, bit 2 = un-normalised gradient test (2‖Jᵀe‖). 0 = the faithful defaults (SPEC §9).
pub fn training_mode_code(lm: &LmConfig, init: Initialisation) -> u8 {
    let mut code = 0;
    if lm.mode == LmMode::Fast {
        code |= 1;
    }
    if init == Initialisation::NguyenWidrow {
        code |= 2;
    }
    if lm.gradient_norm == GradientNorm::Sum {
        code |= 4;
    }
    code
}

/// `trainlm` or `fast`.
pub fn mode_name(mode: LmMode) -> &'static str {
    match mode {
        LmMode::TrainLm => "trainlm",
        LmMode::Fast => "fast",
    }
}

/// Every field of an [`LmConfig`], for `report.json`.
pub fn lm_config_json(c: &LmConfig) -> serde_json::Value {
    serde_json::json!({
        "mode": mode_name(c.mode),
        "epochs": c.epochs,
        "mu_initial": c.mu_initial,
        "mu_decrease": c.mu_decrease,
        "mu_increase": c.mu_increase,
        "mu_max": c.mu_max,
        "max_validation_failures": c.max_validation_failures,
        "min_gradient": c.min_gradient,
        "goal_mse_rad2": c.goal_mse_rad2,
        "gradient_norm": format!("{:?}", c.gradient_norm),
        "fast_damping": format!("{:?}", c.fast_damping),
        "threads": c.threads,
    })
}

/// A trained network in both forms, with its blob and how training went.
#[derive(Debug, Clone)]
pub struct TrainedModel {
    /// The sensory set.
    pub sensory_set: SensorySet,
    /// The f64 network the LM trained, with its f64 mapminmax.
    pub f64_network: F64Network,
    /// The f32 model decoded back from [`TrainedModel::blob`] (what an MCU loads).
    pub model: HostModel,
    /// The encoded weight blob.
    pub blob: Vec<u8>,
    /// LM result (curve, stop reason, best epoch, …).
    pub outcome: TrainOutcome,
    /// Training / validation / test sample counts.
    pub split: [usize; 3],
    /// The seeds used.
    pub seeds: Seeds,
}

impl TrainedModel {
    /// The curve as report rows.
    pub fn curve(&self) -> Vec<CurvePoint> {
        self.outcome.curve.iter().map(curve_point).collect()
    }
}

/// An LM epoch record as a curve row.
pub fn curve_point(r: &EpochRecord) -> CurvePoint {
    CurvePoint {
        epoch: r.epoch,
        train_mse_rad2: r.train_mse_rad2,
        validation_mse_rad2: r.validation_mse_rad2,
        test_mse_rad2: r.test_mse_rad2,
        mu: r.mu,
        gradient: r.gradient,
    }
}

/// Runs the motor babbling of a request (SPEC §4).
pub fn babble_for(request: &TrainRequest) -> Result<Babbling, PipelineError> {
    request.validate()?;
    let config = BabblingConfig {
        duration_s: request.babbling_seconds,
        seed: Seeds::derive(request.seed).babbling,
        plant: request.plant,
        sub_steps_per_sample: request.babbling_sub_steps,
        ..BabblingConfig::default()
    };
    Ok(host_sim::babble(&config)?)
}

/// Trains one network for `set` on a babbling `recording` and encodes it; the blob's provenance records `seed`,
/// `babbling_seconds` and `plant_preset`.
#[allow(clippy::too_many_arguments)]
pub fn train_on_recording(
    set: SensorySet,
    hidden: usize,
    recording: &Recording,
    seed: u64,
    babbling_seconds: f64,
    plant_preset: &str,
    lm_config: &LmConfig,
    initialisation: Initialisation,
    on_epoch: &mut dyn FnMut(&EpochRecord),
) -> Result<TrainedModel, PipelineError> {
    let seeds = Seeds::derive(seed);
    let inputs: Vec<Vec<f64>> = set
        .signals()
        .iter()
        .map(|&s| recording.signal(s).to_vec())
        .collect();
    let data = TrainingData::new(&inputs, recording.joint_angle_rad(), seeds.split)?;
    let mut mlp = Mlp::zeros(set.input_count(), hidden)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seeds.initialisation);
    initialise(&mut mlp, initialisation, &mut rng);
    let outcome = lm::train(&mut mlp, &data, lm_config, on_epoch)?;
    let split = [
        data.split().train.len(),
        data.split().validation.len(),
        data.split().test.len(),
    ];
    let f64_network = F64Network {
        mlp,
        input_maps: data.input_maps().to_vec(),
        target_map: data.target_map(),
    };

    let to_f32 = |v: &[f64]| v.iter().map(|&x| x as f32).collect::<Vec<f32>>();
    let (input_min, input_max) = (to_f32(&data.input_min()), to_f32(&data.input_max()));
    let mlp = &f64_network.mlp;
    let (w1, b1, w2) = (to_f32(mlp.w1()), to_f32(mlp.b1()), to_f32(mlp.w2()));
    let weights = estimator::NetworkWeights {
        inputs: set.input_count(),
        hidden,
        input_min: &input_min,
        input_max: &input_max,
        target_min_rad: data.target_min_rad() as f32,
        target_max_rad: data.target_max_rad() as f32,
        w1: &w1,
        b1: &b1,
        w2: &w2,
        b2: mlp.b2() as f32,
    };
    let provenance = Provenance {
        seed,
        babbling_seconds: babbling_seconds as f32,
        plant_preset: Provenance::preset_label(plant_preset)?,
        training_mse_rad2: outcome.train_mse_rad2_at_best as f32,
        validation_mse_rad2: outcome.best_validation_mse_rad2 as f32,
        test_mse_rad2: outcome.test_mse_rad2_at_best as f32,
        epochs_run: outcome.epochs as u32,
        best_epoch: outcome.best_epoch as u32,
        stop_reason: blob_stop_reason(outcome.stop_reason),
        training_mode: training_mode_code(lm_config, initialisation),
    };
    let mut blob = vec![0_u8; estimator::max_encoded_len(set.input_count(), hidden)];
    let len = estimator::encode(set, &weights, &provenance, &mut blob)?;
    blob.truncate(len);
    let model: HostModel = estimator::decode(&blob)?;
    Ok(TrainedModel {
        sensory_set: set,
        f64_network,
        model,
        blob,
        outcome,
        split,
        seeds,
    })
}

/// The blob's stop-reason code for an LM stop reason.
fn blob_stop_reason(reason: lm::StopReason) -> estimator::StopReason {
    match reason {
        lm::StopReason::EpochLimit => estimator::StopReason::EpochLimit,
        lm::StopReason::MinGradient => estimator::StopReason::MinGradient,
        lm::StopReason::MuMax => estimator::StopReason::MuMax,
        lm::StopReason::ValidationFailures => estimator::StopReason::ValidationFail,
        lm::StopReason::Goal => estimator::StopReason::Goal,
    }
}

/// Babbles and trains per `request` ([`babble_for`] then [`train_on_recording`]).
pub fn train_model(
    request: &TrainRequest,
    on_epoch: &mut dyn FnMut(&EpochRecord),
) -> Result<(Babbling, TrainedModel), PipelineError> {
    let babbling = babble_for(request)?;
    let trained = train_on_recording(
        request.sensory_set,
        request.hidden,
        &babbling.recording,
        request.seed,
        request.babbling_seconds,
        &request.plant.preset_name(),
        &request.lm,
        request.initialisation,
        on_epoch,
    )?;
    Ok((babbling, trained))
}

/// One simulated test movement, ready to score.
#[derive(Debug, Clone)]
pub struct TestMovement {
    /// Which movement.
    pub movement: Movement,
    /// The scored window (trimmed and in-bounds filtered by the simulator, SPEC §9.5–§9.6).
    pub recording: Recording,
    /// Samples the simulator excluded as out of bounds.
    pub excluded_out_of_bounds: usize,
}

/// The plant of a provenance label `"<tendon>/<damping>"` ([`PlantParams::preset_name`]), if it names presets.
pub fn plant_from_preset_label(label: &str) -> Option<PlantParams> {
    let (tendon, damping) = label.split_once('/')?;
    Some(PlantParams::with_presets(
        TendonPreset::from_name(tendon)?,
        MotorDampingPreset::from_name(damping)?,
    ))
}

/// The test-movement settings for `plant`: the main experiment's (stiffness [20, 50] N·m/rad, SPEC §3.5), or the
/// very-high-stiffness experiment's ([150, 650], SPEC §3.7) when the plant has the very-high tendon preset.
pub fn movement_config(movement: Movement, plant: &PlantParams, movement_seed: u64) -> MovementConfig {
    let base = if plant.tendon_preset() == Some(TendonPreset::VeryHigh) {
        MovementConfig::very_high_stiffness(movement, movement_seed)
    } else {
        MovementConfig::main(movement, movement_seed)
    };
    MovementConfig {
        plant: *plant,
        ..base
    }
}

/// Simulates the four test movements (SPEC §3.5; [`movement_config`]) with reference seed `movement_seed`.
pub fn simulate_test_movements(
    plant: &PlantParams,
    movement_seed: u64,
) -> Result<Vec<TestMovement>, PipelineError> {
    // The four movements are independent: simulate them in parallel (rayon keeps `Movement::ALL`'s order).
    Movement::ALL
        .par_iter()
        .map(|&movement| {
            let run = host_sim::simulate_movement(&movement_config(movement, plant, movement_seed))?;
            Ok(TestMovement {
                movement,
                recording: run.recording,
                excluded_out_of_bounds: run.excluded_out_of_bounds,
            })
        })
        .collect()
}

/// Scores a model (f32 blob model, and the f64 network if given) on each movement; keyed by movement name.
pub fn evaluate_model(
    model: &HostModel,
    f64_network: Option<&F64Network>,
    movements: &[TestMovement],
) -> Result<BTreeMap<String, Evaluation>, PipelineError> {
    movements
        .par_iter()
        .map(|m| {
            let data = EvalData::from_recording(m.movement.name(), model.sensory_set, &m.recording);
            let mut evaluation = evaluate(&model.network, f64_network, &data)?;
            evaluation.report.excluded_out_of_bounds += m.excluded_out_of_bounds;
            Ok((m.movement.name().to_string(), evaluation))
        })
        .collect()
}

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

/// Runs the main job: checks the output directory first, babbles, trains, simulates and scores the four movements,
/// then writes the curve CSV, the plots, the blob and `report.json` (each atomically; nothing is written before all
/// the computing succeeded).
pub fn run_job(job: &JobRequest, on_epoch: &mut dyn FnMut(&EpochRecord)) -> Result<JobResult, PipelineError> {
    job.train.validate()?;
    prepare_output_dir(&job.out_dir)?;
    let (babbling, trained) = train_model(&job.train, on_epoch)?;
    let movements = simulate_test_movements(&job.train.plant, job.movement_seed)?;
    let evaluations = evaluate_model(&trained.model, Some(&trained.f64_network), &movements)?;

    let dir = &job.out_dir;
    let path = |name: &str| dir.join(name);
    let mut outputs = BTreeMap::new();
    let mut written = Vec::new();
    let curve = trained.curve();
    write_atomic(&path(files::CURVE_CSV), curve_csv(&curve).as_bytes())?;
    outputs.insert("curve".to_string(), files::CURVE_CSV.to_string());
    written.push(path(files::CURVE_CSV));
    if job.plots {
        let t = &job.train;
        let run_label = format!(
            "{}, H = {}, {} s babbling, seed {}, {}",
            t.sensory_set.cli_name(),
            t.hidden,
            t.babbling_seconds,
            t.seed,
            mode_name(t.lm.mode)
        );
        let title = format!("LM training curve: {run_label}");
        plot_training_curve(
            &path(files::CURVE_PNG),
            &title,
            &curve,
            trained.outcome.best_epoch,
        )?;
        outputs.insert("plot_curve".to_string(), files::CURVE_PNG.to_string());
        written.push(path(files::CURVE_PNG));
        for (name, e) in &evaluations {
            let file = files::movement_png(name);
            let title = format!("{name} (seed {}): {run_label}, f32", job.movement_seed);
            plot_movement(&path(&file), &title, &e.time_s, &e.truth_rad, &e.estimate_rad)?;
            outputs.insert(format!("plot_{name}"), file.clone());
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
    evaluations: &BTreeMap<String, Evaluation>,
    outputs: BTreeMap<String, String>,
) -> Report {
    let t = &job.train;
    let o = &trained.outcome;
    let movements: BTreeMap<String, MovementReport> = evaluations
        .iter()
        .map(|(k, e)| (k.clone(), e.report.clone()))
        .collect();
    Report {
        version: env!("CARGO_PKG_VERSION").to_string(),
        sensory_set: t.sensory_set.cli_name().to_string(),
        hidden: t.hidden,
        babbling_seconds: t.babbling_seconds,
        seed: t.seed,
        mode: mode_name(t.lm.mode).to_string(),
        plant_preset: t.plant.preset_name(),
        movement_seed: job.movement_seed,
        lm_config: lm_config_json(&t.lm),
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
            stop_reason: o.stop_reason.as_str().to_string(),
            best_val_mse: o.best_validation_mse_rad2,
            train_mse_at_best: o.train_mse_rad2_at_best,
            test_mse_at_best: o.test_mse_rad2_at_best,
            seconds: o.seconds,
            split: trained.split,
        },
        initialisation: format!("{:?}", t.initialisation),
        split_seed: trained.seeds.split,
        initialisation_seed: trained.seeds.initialisation,
        blob_bytes: trained.blob.len(),
        movements,
        outputs,
    }
}

/// The check every output path gets before work starts; exposed for the binary's other subcommands.
pub fn check_output_file_dir(path: &Path) -> Result<(), PipelineError> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    Ok(prepare_output_dir(dir)?)
}

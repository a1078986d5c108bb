//! Training one network as library calls: babble → train → encode → decode as an MCU would, and scoring a model on
//! the test movements. Nothing here writes a file; the `insideout` command (`trainer/cli`) adds the outputs.
//!
//! Seeds: the run's `seed` drives the babbling signal directly; the 70/15/15 split and the weight initialisation use
//! seeds derived from it ([`Seeds::derive`]), so that the three random streams are independent.

use std::fmt;

use estimator::{BlobError, InputLowPass, Provenance, SensorySet};
use host_sim::{
    Babbling, BabblingConfig, Movement, MovementConfig, PlantParams, Recording, SensorPreset, SimError,
    TableError, TendonPreset,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::data::{DataError, TrainingData};
use crate::evaluate::{evaluate, filter_columns, EvalData, EvalError, Evaluation};
use crate::init::{initialise, Initialisation};
use crate::lm::{self, EpochRecord, GradientNorm, LmConfig, LmMode, TrainError, TrainOutcome};
use crate::model::{F64Network, HostModel, HOST_MAX_HIDDEN};
use crate::network::{Mlp, NetworkError};
pub use crate::seeds::Seeds;

/// A [`TrainRequest`] parameter out of range.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum RequestError {
    /// Hidden units outside 1..=[`HOST_MAX_HIDDEN`].
    Hidden(usize),
    /// Babbling duration not a positive number of seconds.
    BabblingSeconds(f64),
    /// An epoch limit of 0.
    NoEpochs,
    /// An input low-pass time constant that is not a positive number of seconds (or too small or large for the
    /// sample period).
    InputLowPass(f64),
}

impl fmt::Display for RequestError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RequestError::Hidden(h) => {
                write!(
                    f,
                    "{h} hidden units is out of range: use 1 to {HOST_MAX_HIDDEN} hidden units"
                )
            }
            RequestError::BabblingSeconds(s) => {
                write!(
                    f,
                    "a babbling duration of {s} s: it must be a positive number of seconds"
                )
            }
            RequestError::NoEpochs => f.write_str("an epoch limit of 0: train for at least 1 epoch"),
            RequestError::InputLowPass(tau) => write!(
                f,
                "an input low-pass time constant of {tau} s: it must be a positive number of seconds"
            ),
        }
    }
}

impl std::error::Error for RequestError {}

/// Anything that can stop a pipeline step.
#[derive(Debug)]
#[non_exhaustive]
pub enum PipelineError {
    /// A request parameter is out of range.
    InvalidRequest(RequestError),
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
    /// A sensor model could not be applied.
    Sensors(TableError),
}

impl fmt::Display for PipelineError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PipelineError::InvalidRequest(e) => write!(f, "invalid request: {e}"),
            PipelineError::Sim(e) => write!(f, "simulation failed: {e}"),
            PipelineError::Data(e) => write!(f, "training data refused: {e}"),
            PipelineError::Network(e) => write!(f, "network: {e}"),
            PipelineError::Train(e) => write!(f, "training failed: {e}"),
            PipelineError::Blob(e) => write!(f, "weight blob: {e}"),
            PipelineError::Eval(e) => write!(f, "evaluation failed: {e}"),
            PipelineError::Sensors(e) => write!(f, "sensor model: {e}"),
        }
    }
}

impl std::error::Error for PipelineError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            PipelineError::InvalidRequest(e) => Some(e),
            PipelineError::Sim(e) => Some(e),
            PipelineError::Data(e) => Some(e),
            PipelineError::Network(e) => Some(e),
            PipelineError::Train(e) => Some(e),
            PipelineError::Blob(e) => Some(e),
            PipelineError::Eval(e) => Some(e),
            PipelineError::Sensors(e) => Some(e),
        }
    }
}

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
    InvalidRequest(RequestError),
    Sim(SimError),
    Data(DataError),
    Network(NetworkError),
    Train(TrainError),
    Blob(BlobError),
    Eval(EvalError),
    Sensors(TableError)
);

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
    /// Plant parameters of the babbling (and of the test movements the main job scores).
    pub plant: PlantParams,
    /// Integration sub-steps per 1 kHz babbling sample: 1 (Exps 1–3) or 50 (the 20 µs babbling of Exps 4–5,
    /// SPEC §9.15).
    pub babbling_sub_steps: u32,
    /// LM settings (mode, epochs, …).
    pub lm: LmConfig,
    /// Weight initialisation.
    pub initialisation: Initialisation,
    /// The sensors the babbling is measured with (SensorPreset::Ideal: the paper's exact signals).
    pub sensors: SensorPreset,
    /// The low-pass the network reads its inputs through ([`InputFilterChoice::Auto`]: the recipe of the sensors).
    pub input_filter: InputFilterChoice,
}

/// Whether a network reads its inputs through a low-pass ([`estimator::InputLowPass`]), applied in the same f32
/// arithmetic to the training data, the test data and, from the blob, on the MCU.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum InputFilterChoice {
    /// The recipe for the request's sensors: [`recommended_input_lowpass_s`] (none for ideal signals and logs).
    #[default]
    Auto,
    /// No filter: the inputs as measured.
    Off,
    /// A low-pass of this time constant (s).
    TimeConstant(f64),
}

/// The input low-pass time constant (s) that keeps the bio-inspired set most accurate under `sensors`, or `None`
/// where filtering buys nothing (ideal signals): the best τ of the grid measured in `docs/sensors.md` (all inputs
/// filtered, 15 s of babbling, seeds 0–2): precise 0.5 ms, typical 1.5 ms, harsh 5 ms.
pub fn recommended_input_lowpass_s(sensors: SensorPreset) -> Option<f64> {
    match sensors {
        SensorPreset::Ideal => None,
        SensorPreset::Precise => Some(0.5e-3),
        SensorPreset::Typical => Some(1.5e-3),
        SensorPreset::Harsh => Some(5e-3),
    }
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
            sensors: SensorPreset::Ideal,
            input_filter: InputFilterChoice::Auto,
        }
    }
}

impl TrainRequest {
    /// A request small enough for tests and examples (a second of training): bio-inspired, 6 hidden units, 3 s of
    /// babbling, at most 30 epochs, on `seed`.
    pub fn small(seed: u64) -> TrainRequest {
        TrainRequest {
            sensory_set: SensorySet::BioInspired,
            hidden: 6,
            babbling_seconds: 3.0,
            seed,
            lm: LmConfig {
                epochs: 30,
                ..LmConfig::default()
            },
            ..TrainRequest::default()
        }
    }

    /// The input low-pass time constant (s) of the request, if any ([`InputFilterChoice`]).
    pub fn input_lowpass_s(&self) -> Option<f64> {
        match self.input_filter {
            InputFilterChoice::Auto => recommended_input_lowpass_s(self.sensors),
            InputFilterChoice::Off => None,
            InputFilterChoice::TimeConstant(tau) => Some(tau),
        }
    }

    /// The input low-pass of the request for data sampled every `sample_period_s`.
    pub fn input_low_pass(&self, sample_period_s: f64) -> Result<Option<InputLowPass>, RequestError> {
        self.input_lowpass_s()
            .map(|tau| {
                InputLowPass::new(tau as f32, sample_period_s as f32).ok_or(RequestError::InputLowPass(tau))
            })
            .transpose()
    }

    /// Checks the parameters the simulator and LM code do not check themselves.
    pub fn validate(&self) -> Result<(), RequestError> {
        if self.hidden == 0 || self.hidden > HOST_MAX_HIDDEN {
            return Err(RequestError::Hidden(self.hidden));
        }
        if !(self.babbling_seconds.is_finite() && self.babbling_seconds > 0.0) {
            return Err(RequestError::BabblingSeconds(self.babbling_seconds));
        }
        if self.lm.epochs == 0 {
            return Err(RequestError::NoEpochs);
        }
        if let InputFilterChoice::TimeConstant(tau) = self.input_filter {
            if !(tau.is_finite() && tau > 0.0) {
                return Err(RequestError::InputLowPass(tau));
            }
        }
        Ok(())
    }

    /// The trainer-defined `training_mode` code stored in a blob's provenance ([`training_mode_code`]).
    pub fn training_mode_code(&self) -> u8 {
        training_mode_code(&self.lm, self.initialisation)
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

/// The babbling of a request (SPEC §4): its duration, plant, sub-steps and babbling seed.
pub fn babbling_config(request: &TrainRequest) -> BabblingConfig {
    BabblingConfig {
        duration_s: request.babbling_seconds,
        seed: Seeds::derive(request.seed).babbling,
        plant: request.plant,
        sub_steps_per_sample: request.babbling_sub_steps,
        ..BabblingConfig::default()
    }
}

/// Runs the motor babbling of a request (SPEC §4).
pub fn babble_for(request: &TrainRequest) -> Result<Babbling, PipelineError> {
    request.validate()?;
    Ok(host_sim::babble(&babbling_config(request))?)
}

/// Where a network's training data came from, for its blob's provenance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DataSource {
    /// Simulated babbling: the provenance records the request's babbling duration and plant preset.
    Babbling,
    /// A recorded log: the provenance records the log's duration and, as its label, `log:` and the CRC-32 of the
    /// file (the plant preset is unknown).
    Log {
        /// CRC-32 of the log file's bytes.
        crc32: u32,
        /// Time from the log's first to its last row (s).
        duration_s: f64,
    },
}

impl DataSource {
    /// The provenance label: the plant preset (`low/1x`) for babbling, `log:<crc32 in hex>` for a log.
    pub fn label(&self, plant: &PlantParams) -> String {
        match self {
            DataSource::Babbling => plant.preset_name(),
            DataSource::Log { crc32, .. } => format!("log:{crc32:08x}"),
        }
    }
}

/// Trains one network for `request.sensory_set` on a babbling `recording` and encodes it. The blob's provenance
/// records the request's seed, babbling duration and plant preset; the split and initialisation seeds derive from
/// its seed. The recording need not come from [`babble_for`] (a sweep shares one babbling run among its sets).
pub fn train_on_recording(
    request: &TrainRequest,
    recording: &Recording,
    on_epoch: &mut dyn FnMut(&EpochRecord),
) -> Result<TrainedModel, PipelineError> {
    let inputs: Vec<Vec<f64>> = request
        .sensory_set
        .signals()
        .iter()
        .map(|&s| recording.signal(s).to_vec())
        .collect();
    train_on_signals(
        request,
        &inputs,
        recording.joint_angle_rad(),
        sample_period_s(recording.time_s()),
        DataSource::Babbling,
        on_epoch,
    )
}

/// The sample period of evenly sampled times (s): the first step, or the simulator's 1 ms for fewer than two.
pub fn sample_period_s(time_s: &[f64]) -> f64 {
    match time_s {
        [t0, t1, ..] => t1 - t0,
        _ => 1e-3,
    }
}

/// Trains one network for `request.sensory_set` on its input columns (`inputs`, in network-input order, sampled
/// every `sample_period_s`) and the joint angle `target_rad`, and encodes it with the provenance of `source`. The
/// request's babbling and plant settings are used only for a [`DataSource::Babbling`] provenance. With an input
/// low-pass ([`TrainRequest::input_low_pass`]) the network trains on the filtered columns ([`filter_columns`]) and
/// the blob carries the filter.
pub fn train_on_signals(
    request: &TrainRequest,
    inputs: &[Vec<f64>],
    target_rad: &[f64],
    sample_period_s: f64,
    source: DataSource,
    on_epoch: &mut dyn FnMut(&EpochRecord),
) -> Result<TrainedModel, PipelineError> {
    train_on_segments(
        request,
        inputs,
        target_rad,
        &[target_rad.len()],
        sample_period_s,
        source,
        on_epoch,
    )
}

/// As [`train_on_signals`], for rows that are `segments` (row counts, summing to the rows) one after the other,
/// e.g. the pieces of a log between its gaps ([`crate::recorded::LogData::segments`]): the input low-pass starts
/// afresh in each segment, so no filter runs across a gap. The 70/15/15 split is per sample (SPEC §6.4), so it has
/// no window that could cross one.
pub fn train_on_segments(
    request: &TrainRequest,
    inputs: &[Vec<f64>],
    target_rad: &[f64],
    segments: &[usize],
    sample_period_s: f64,
    source: DataSource,
    on_epoch: &mut dyn FnMut(&EpochRecord),
) -> Result<TrainedModel, PipelineError> {
    request.validate()?;
    let input_filter = request.input_low_pass(sample_period_s)?;
    let filtered;
    let inputs = match &input_filter {
        Some(filter) => {
            filtered = filter_segments(filter, inputs, segments);
            filtered.as_slice()
        }
        None => inputs,
    };
    let set = request.sensory_set;
    let seeds = Seeds::derive(request.seed);
    let data = TrainingData::new(inputs, target_rad, seeds.split)?;
    let mut mlp = Mlp::zeros(set.input_count(), request.hidden)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seeds.initialisation);
    initialise(&mut mlp, request.initialisation, &mut rng);
    let outcome = lm::train(&mut mlp, &data, &request.lm, on_epoch)?;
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
    let seconds = match source {
        DataSource::Babbling => request.babbling_seconds,
        DataSource::Log { duration_s, .. } => duration_s,
    };
    let provenance = Provenance {
        seed: request.seed,
        babbling_seconds: seconds as f32,
        plant_preset: Provenance::preset_label(&source.label(&request.plant))?,
        training_mse_rad2: outcome.train_mse_rad2_at_best as f32,
        validation_mse_rad2: outcome.best_validation_mse_rad2 as f32,
        test_mse_rad2: outcome.test_mse_rad2_at_best as f32,
        epochs_run: outcome.epochs as u32,
        best_epoch: outcome.best_epoch as u32,
        stop_reason: outcome.stop_reason,
        training_mode: request.training_mode_code(),
    };
    let (blob, model) = f64_network.encode(set, &provenance, input_filter.as_ref())?;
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

/// The columns through `filter` ([`filter_columns`]) segment by segment (row counts; rows past their sum are
/// filtered as one more segment).
fn filter_segments(filter: &InputLowPass, columns: &[Vec<f64>], segments: &[usize]) -> Vec<Vec<f64>> {
    let len = columns.iter().map(Vec::len).min().unwrap_or(0);
    let mut out: Vec<Vec<f64>> = columns.iter().map(|_| Vec::with_capacity(len)).collect();
    let mut start = 0;
    let rest = len.saturating_sub(segments.iter().sum());
    for &n in segments.iter().chain(std::iter::once(&rest)) {
        let end = (start + n).min(len);
        if end > start {
            let piece: Vec<Vec<f64>> = columns.iter().map(|c| c[start..end].to_vec()).collect();
            for (o, f) in out.iter_mut().zip(filter_columns(Some(filter), &piece)) {
                o.extend(f);
            }
        }
        start = end;
    }
    out
}

/// Babbles and trains per `request` ([`babble_for`], the request's sensor model, then [`train_on_recording`]). The
/// babbling returned is the simulation's, before the sensors.
pub fn train_model(
    request: &TrainRequest,
    on_epoch: &mut dyn FnMut(&EpochRecord),
) -> Result<(Babbling, TrainedModel), PipelineError> {
    let babbling = babble_for(request)?;
    let trained = if request.sensors == SensorPreset::Ideal {
        train_on_recording(request, &babbling.recording, on_epoch)?
    } else {
        let measured = request
            .sensors
            .model()
            .apply(&babbling.recording, Seeds::derive(request.seed).sensors)?;
        train_on_recording(request, &measured, on_epoch)?
    };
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

impl TestMovement {
    /// Simulates the movement of `config`.
    pub fn simulate(config: &MovementConfig) -> Result<TestMovement, SimError> {
        let run = host_sim::simulate_movement(config)?;
        Ok(TestMovement {
            movement: config.movement,
            recording: run.recording,
            excluded_out_of_bounds: run.excluded_out_of_bounds,
        })
    }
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

/// Simulates one test movement ([`movement_config`]) with reference seed `movement_seed`, its signals measured by
/// `sensors` (noise seeded from `movement_seed` and the movement's place in [`Movement::ALL`]).
pub fn simulate_test_movement(
    movement: Movement,
    plant: &PlantParams,
    movement_seed: u64,
    sensors: SensorPreset,
) -> Result<TestMovement, PipelineError> {
    let mut m = TestMovement::simulate(&movement_config(movement, plant, movement_seed))?;
    if sensors != SensorPreset::Ideal {
        let index = Movement::ALL
            .iter()
            .position(|&x| x == movement)
            .expect("every movement is in Movement::ALL") as u64;
        let seed = crate::seeds::mix64(movement_seed ^ 0x4d4f_5645_5345_4e00 ^ index);
        m.recording = sensors.model().apply(&m.recording, seed)?;
    }
    Ok(m)
}

/// Simulates the four test movements ([`simulate_test_movement`]) with reference seed `movement_seed`, their
/// signals measured by `sensors`.
pub fn simulate_test_movements(
    plant: &PlantParams,
    movement_seed: u64,
    sensors: SensorPreset,
) -> Result<Vec<TestMovement>, PipelineError> {
    // The four movements are independent: simulate them in parallel (rayon keeps `Movement::ALL`'s order).
    Movement::ALL
        .par_iter()
        .map(|&movement| simulate_test_movement(movement, plant, movement_seed, sensors))
        .collect()
}

/// The plant a blob was trained on, from its provenance's plant preset (`low/1x`), or `None` when the label names
/// no preset (a log's `log:…`, or a custom plant).
pub fn blob_plant(model: &HostModel) -> Option<PlantParams> {
    model
        .provenance
        .plant_preset
        .as_str()
        .parse::<host_sim::PlantPreset>()
        .ok()
        .map(|preset| preset.params())
}

/// Scores a model (f32 blob model, and the f64 network if given) on each movement, in the order given.
pub fn evaluate_model(
    model: &HostModel,
    f64_network: Option<&F64Network>,
    movements: &[TestMovement],
) -> Result<Vec<(Movement, Evaluation)>, PipelineError> {
    movements
        .par_iter()
        .map(|m| {
            let data = EvalData::from_recording(m.movement.name(), model.sensory_set, &m.recording);
            let mut evaluation = evaluate(&model.network, f64_network, model.input_filter.as_ref(), &data)?;
            evaluation.report.excluded_out_of_bounds += m.excluded_out_of_bounds;
            Ok((m.movement, evaluation))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_input_low_pass_of_training_starts_afresh_in_each_segment() {
        let filter = InputLowPass::new(5e-3, 1e-3).unwrap();
        let a: Vec<f64> = (0..30).map(|k| (k as f64 * 0.3).sin()).collect();
        let b: Vec<f64> = (0..30).map(|k| 2.0 + (k as f64 * 0.2).cos()).collect();
        let columns = vec![a.clone(), b.clone()];
        let split = filter_segments(&filter, &columns, &[12, 18]);
        let head = filter_columns(Some(&filter), &[a[..12].to_vec(), b[..12].to_vec()]);
        let tail = filter_columns(Some(&filter), &[a[12..].to_vec(), b[12..].to_vec()]);
        for i in 0..2 {
            assert_eq!(split[i][..12], head[i][..]);
            assert_eq!(split[i][12..], tail[i][..]);
        }
        // One segment is the whole-column filter, bit for bit.
        assert_eq!(
            filter_segments(&filter, &columns, &[30]),
            filter_columns(Some(&filter), &columns)
        );
        assert_ne!(split, filter_columns(Some(&filter), &columns));
    }
}

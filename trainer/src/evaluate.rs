//! Evaluation of a trained estimator on recorded signals (SPEC §6.10, §9.6).
//!
//! Two paths run on the same samples:
//! - **f32**: `estimator::Network::estimate`, the very code that runs on the MCU, which also flags inputs outside
//!   the babbled range as extrapolating;
//! - **f64**: the trainer's [`Mlp::forward`](crate::network::Mlp::forward) with the f64 mapminmax of the training data ([`F64Network`]), so the
//!   cost of running in f32 is visible.
//!
//! The data come either from a simulator [`Recording`] (the four test movements) or from a CSV read as a
//! [`SignalTable`] with the simulator's column names (`insideout evaluate --data FILE.csv`).

use std::fmt;
use std::path::{Path, PathBuf};

use estimator::{EstimateError, InputFilterState, InputLowPass, SensorySet, Signal, JOINT_ANGLE_COLUMN};
use host_sim::signals::TIME_COLUMN;
use host_sim::{Recording, SignalTable};

use crate::metrics::{ErrorMetrics, MovementReport};
use crate::model::{F64Network, HostNetwork};

/// The joint-angle bounds π/2 ≤ x1 ≤ 3π/2 (SPEC §1.1); samples outside are not scored (SPEC §9.6).
pub const JOINT_ANGLE_BOUNDS_RAD: (f64, f64) =
    (std::f64::consts::FRAC_PI_2, 3.0 * std::f64::consts::FRAC_PI_2);

/// Evaluation failed.
#[derive(Debug)]
#[non_exhaustive]
pub enum EvalError {
    /// A CSV lacks a column the model reads.
    MissingColumn {
        /// The CSV file.
        path: PathBuf,
        /// The missing column (e.g. `tendon1_tension_n`).
        column: String,
        /// The columns the CSV has (after any map).
        available: Vec<String>,
    },
    /// The data hold no samples (or none left after the in-bounds filter).
    NoSamples {
        /// What was evaluated (a movement name or a file).
        what: String,
    },
    /// The estimator refused a sample (e.g. a non-finite input).
    Estimate {
        /// What was evaluated.
        what: String,
        /// Sample index (0-based, before filtering).
        sample: usize,
        /// The estimator's error.
        source: EstimateError,
    },
    /// The data give another number of input columns than the model reads.
    InputCount {
        /// What was evaluated.
        what: String,
        /// Inputs the model reads.
        model: usize,
        /// Input columns given.
        given: usize,
    },
    /// The f64 network's dimensions differ from the f32 network's.
    F64Dimensions {
        /// What was evaluated.
        what: String,
    },
}

impl fmt::Display for EvalError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EvalError::MissingColumn {
                path,
                column,
                available,
            } => write!(
                f,
                "{} has no column `{column}`, which the model needs: {}",
                path.display(),
                crate::recorded::missing_column_hint(column, available)
            ),
            EvalError::NoSamples { what } => write!(f, "{what}: no samples to evaluate"),
            EvalError::Estimate { what, sample, source } => {
                write!(f, "{what}: the estimator refused sample {sample}: {source}")
            }
            EvalError::InputCount { what, model, given } => {
                write!(f, "{what}: the model reads {model} inputs but {given} were given")
            }
            EvalError::F64Dimensions { what } => {
                write!(f, "{what}: the f64 and f32 networks have different dimensions")
            }
        }
    }
}

impl std::error::Error for EvalError {}

/// The signals one evaluation reads: the set's input columns, and optionally time and the true joint angle.
#[derive(Debug, Clone)]
pub struct EvalData<'a> {
    /// Name used in messages and reports (movement name or file).
    pub name: String,
    /// The sensory set the columns belong to.
    pub sensory_set: SensorySet,
    /// One column per input signal of the set, in network-input order.
    pub inputs: Vec<&'a [f64]>,
    /// The true joint angle x1 (rad), when known.
    pub joint_angle_rad: Option<&'a [f64]>,
    /// Sample times (s), when known.
    pub time_s: Option<&'a [f64]>,
}

impl<'a> EvalData<'a> {
    /// The set's signals of a simulator recording (which always carries the true angle).
    pub fn from_recording(name: &str, set: SensorySet, recording: &'a Recording) -> EvalData<'a> {
        EvalData {
            name: name.to_string(),
            sensory_set: set,
            inputs: set.signals().iter().map(|&s| recording.signal(s)).collect(),
            joint_angle_rad: Some(recording.joint_angle_rad()),
            time_s: Some(recording.time_s()),
        }
    }

    /// The set's columns of a CSV table; a missing input column is [`EvalError::MissingColumn`] naming it and
    /// `path`. The joint angle and time columns are optional.
    pub fn from_table(
        path: &Path,
        set: SensorySet,
        table: &'a SignalTable,
    ) -> Result<EvalData<'a>, EvalError> {
        let column = |s: Signal| {
            table
                .column(s.column_name())
                .ok_or_else(|| EvalError::MissingColumn {
                    path: path.to_path_buf(),
                    column: s.column_name().to_string(),
                    available: table.names().to_vec(),
                })
        };
        let inputs = set
            .signals()
            .iter()
            .map(|&s| column(s))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(EvalData {
            name: path.display().to_string(),
            sensory_set: set,
            inputs,
            joint_angle_rad: table.column(JOINT_ANGLE_COLUMN),
            time_s: table.column(TIME_COLUMN),
        })
    }

    /// Number of samples (the shortest column).
    pub fn len(&self) -> usize {
        self.inputs.iter().map(|c| c.len()).min().unwrap_or(0)
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The per-sample results of one evaluation (after the in-bounds filter), kept for plots.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// The metrics.
    pub report: MovementReport,
    /// Time of each scored sample (s); the sample index × 1 ms when the data have no time column.
    pub time_s: Vec<f64>,
    /// True joint angle of each scored sample (rad); empty when the data have none.
    pub truth_rad: Vec<f64>,
    /// f32 estimate of each scored sample (rad).
    pub estimate_rad: Vec<f64>,
    /// f64 estimate of each scored sample (rad), when an f64 network was given.
    pub estimate_f64_rad: Option<Vec<f64>>,
}

/// Input columns (each one signal, all of one length) through `filter` as a firmware runs it: frame by frame, in
/// f32 ([`estimator::InputFilterState`]), widened back to f64; without a filter, the columns as given.
pub fn filter_columns(filter: Option<&InputLowPass>, columns: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let Some(filter) = filter else {
        return columns.to_vec();
    };
    let len = columns.iter().map(Vec::len).min().unwrap_or(0);
    let mut out: Vec<Vec<f64>> = columns.iter().map(|_| Vec::with_capacity(len)).collect();
    let mut state = InputFilterState::new(Some(*filter));
    let mut frame = vec![0.0_f32; columns.len()];
    for k in 0..len {
        for (x, column) in frame.iter_mut().zip(columns) {
            *x = column[k] as f32;
        }
        state.apply(&mut frame);
        for (column, &x) in out.iter_mut().zip(&frame) {
            column.push(f64::from(x));
        }
    }
    out
}

/// Runs the f32 estimator (and the f64 network, if given) on every sample of `data`, through the network's
/// `input_filter` if it has one (every sample in order, scored or not, as a firmware would: the f64 network reads
/// the same filtered f32 values).
///
/// When the true angle is known, samples outside [`JOINT_ANGLE_BOUNDS_RAD`] are excluded from scoring and counted
/// (SPEC §9.6; simulator movements arrive already filtered). Without a true angle the metrics are NaN and only the
/// estimates and the extrapolation fraction are meaningful.
pub fn evaluate(
    network: &HostNetwork,
    f64_network: Option<&F64Network>,
    input_filter: Option<&InputLowPass>,
    data: &EvalData<'_>,
) -> Result<Evaluation, EvalError> {
    evaluate_segments(network, f64_network, input_filter, data, &[])
}

/// As [`evaluate`], for data that are pieces of a log between its gaps: the input low-pass starts afresh at each
/// of `segment_starts` (sample indices, e.g. [`crate::recorded::TimeGrid::segments`]' starts), as it does at
/// sample 0, so no filter runs across a gap.
pub fn evaluate_segments(
    network: &HostNetwork,
    f64_network: Option<&F64Network>,
    input_filter: Option<&InputLowPass>,
    data: &EvalData<'_>,
    segment_starts: &[usize],
) -> Result<Evaluation, EvalError> {
    let r = network.inputs();
    if data.inputs.len() != r {
        return Err(EvalError::InputCount {
            what: data.name.clone(),
            model: r,
            given: data.inputs.len(),
        });
    }
    if let Some(f) = f64_network {
        if f.mlp.inputs != r || f.mlp.hidden != network.hidden() {
            return Err(EvalError::F64Dimensions {
                what: data.name.clone(),
            });
        }
    }
    let n = data.len();
    let in_bounds = |k: usize| {
        data.joint_angle_rad.is_none_or(|x| {
            let (lo, hi) = JOINT_ANGLE_BOUNDS_RAD;
            x.get(k).is_some_and(|&v| (lo..=hi).contains(&v))
        })
    };
    let mut input_f32 = vec![0.0_f32; r];
    let mut input_f64 = vec![0.0_f64; r];
    let mut scratch = vec![0.0_f64; r];
    let (mut time_s, mut truth, mut estimate) = (Vec::new(), Vec::new(), Vec::new());
    let mut estimate_f64 = f64_network.map(|_| Vec::new());
    let (mut excluded, mut extrapolating) = (0_usize, 0_usize);
    let mut filter_state = InputFilterState::new(input_filter.copied());
    let mut starts = segment_starts.iter().copied().filter(|&s| s > 0).peekable();
    for k in 0..n {
        if starts.next_if(|&s| s <= k).is_some() {
            filter_state = InputFilterState::new(input_filter.copied());
        }
        for (i, column) in data.inputs.iter().enumerate() {
            input_f64[i] = column[k];
            input_f32[i] = column[k] as f32;
        }
        if input_filter.is_some() {
            filter_state.apply(&mut input_f32);
            for (x64, &x32) in input_f64.iter_mut().zip(&input_f32) {
                *x64 = f64::from(x32);
            }
        }
        if !in_bounds(k) {
            excluded += 1;
            continue;
        }
        let e = network
            .estimate(&input_f32)
            .map_err(|source| EvalError::Estimate {
                what: data.name.clone(),
                sample: k,
                source,
            })?;
        extrapolating += usize::from(e.extrapolating);
        estimate.push(f64::from(e.joint_angle_rad));
        if let (Some(f), Some(out)) = (f64_network, estimate_f64.as_mut()) {
            out.push(f.estimate_rad(&input_f64, &mut scratch));
        }
        time_s.push(
            data.time_s
                .and_then(|t| t.get(k).copied())
                .unwrap_or(k as f64 * 1e-3),
        );
        if let Some(x) = data.joint_angle_rad {
            truth.push(x[k]);
        }
    }
    if estimate.is_empty() {
        return Err(EvalError::NoSamples {
            what: data.name.clone(),
        });
    }
    let scored = estimate.len();
    let metrics = if truth.is_empty() {
        ErrorMetrics {
            samples: scored,
            mae_deg: f64::NAN,
            rmse_deg: f64::NAN,
            max_abs_deg: f64::NAN,
        }
    } else {
        ErrorMetrics::from_rad(&truth, &estimate)
    };
    let f64_metrics = estimate_f64
        .as_ref()
        .filter(|_| !truth.is_empty())
        .map(|e| ErrorMetrics::from_rad(&truth, e));
    let max_abs_diff = estimate_f64.as_ref().map(|e64| {
        estimate
            .iter()
            .zip(e64)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0_f64, f64::max)
            .to_degrees()
    });
    let report = MovementReport {
        samples: scored,
        excluded_out_of_bounds: excluded,
        mae_deg: metrics.mae_deg,
        rmse_deg: metrics.rmse_deg,
        max_abs_deg: metrics.max_abs_deg,
        extrapolating_fraction: extrapolating as f64 / scored as f64,
        f64: f64_metrics,
        f32_minus_f64_mae_deg: f64_metrics.map(|m| metrics.mae_deg - m.mae_deg),
        max_abs_f32_f64_difference_deg: max_abs_diff,
    };
    Ok(Evaluation {
        report,
        time_s,
        truth_rad: truth,
        estimate_rad: estimate,
        estimate_f64_rad: estimate_f64,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 4-input, 2-hidden network (motor-pos-vel set) from fixed weights.
    fn network() -> HostNetwork {
        let (input_min, input_max) = ([0.0_f32; 4], [1.0_f32; 4]);
        let w1 = [0.3, -0.2, 0.1, 0.4, -0.5, 0.25, 0.05, -0.1];
        let weights = estimator::NetworkWeights {
            inputs: 4,
            hidden: 2,
            input_min: &input_min,
            input_max: &input_max,
            target_min_rad: std::f32::consts::FRAC_PI_2,
            target_max_rad: 3.0 * std::f32::consts::FRAC_PI_2,
            w1: &w1,
            b1: &[0.1, -0.2],
            w2: &[0.7, -0.3],
            b2: 0.05,
        };
        HostNetwork::from_weights(&weights).unwrap()
    }

    fn table(columns: &[(&str, Vec<f64>)]) -> SignalTable {
        SignalTable::from_columns(columns.iter().map(|(n, v)| (n.to_string(), v.clone())).collect()).unwrap()
    }

    fn motor_columns(n: usize) -> Vec<(&'static str, Vec<f64>)> {
        SensorySet::MotorPosVel
            .signals()
            .iter()
            .enumerate()
            .map(|(i, s)| {
                (
                    s.column_name(),
                    (0..n).map(|k| ((k + i) % 5) as f64 / 4.0).collect(),
                )
            })
            .collect()
    }

    #[test]
    fn the_input_low_pass_starts_afresh_in_each_segment() {
        let net = network();
        let n = 40;
        let mut cols = motor_columns(n);
        let truth: Vec<f64> = (0..n).map(|k| std::f64::consts::PI + 0.01 * k as f64).collect();
        cols.push((JOINT_ANGLE_COLUMN, truth));
        let t = table(&cols);
        let data = EvalData::from_table(Path::new("x.csv"), SensorySet::MotorPosVel, &t).unwrap();
        let filter = InputLowPass::new(5e-3, 1e-3).unwrap();
        let whole = evaluate(&net, None, Some(&filter), &data).unwrap();
        let split = evaluate_segments(&net, None, Some(&filter), &data, &[0, 25]).unwrap();
        // The first segment is the same; the second is the second half evaluated on its own.
        assert_eq!(whole.estimate_rad[..25], split.estimate_rad[..25]);
        assert_ne!(whole.estimate_rad[25], split.estimate_rad[25]);
        let tail: Vec<(&str, Vec<f64>)> = cols.iter().map(|(n, v)| (*n, v[25..].to_vec())).collect();
        let tail = table(&tail);
        let tail_data = EvalData::from_table(Path::new("x.csv"), SensorySet::MotorPosVel, &tail).unwrap();
        let alone = evaluate(&net, None, Some(&filter), &tail_data).unwrap();
        assert_eq!(split.estimate_rad[25..], alone.estimate_rad[..]);
        // Without a filter the segments change nothing.
        let plain = evaluate_segments(&net, None, None, &data, &[0, 25]).unwrap();
        assert_eq!(
            plain.estimate_rad,
            evaluate(&net, None, None, &data).unwrap().estimate_rad
        );
    }

    #[test]
    fn missing_column_is_named_with_the_file() {
        let mut cols = motor_columns(10);
        cols.remove(2);
        let t = table(&cols);
        let err = EvalData::from_table(Path::new("/data/run.csv"), SensorySet::MotorPosVel, &t).unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.contains("/data/run.csv") && msg.contains(Signal::Motor2Angle.column_name()),
            "{msg}"
        );
    }

    #[test]
    fn f64_of_the_stored_weights_tracks_f32_closely() {
        let net = network();
        let f64_net = F64Network::from_network(&net);
        let mut cols = motor_columns(50);
        let truth: Vec<f64> = (0..50).map(|k| std::f64::consts::PI + 0.01 * k as f64).collect();
        cols.push((JOINT_ANGLE_COLUMN, truth.clone()));
        let t = table(&cols);
        let data = EvalData::from_table(Path::new("x.csv"), SensorySet::MotorPosVel, &t).unwrap();
        let e = evaluate(&net, Some(&f64_net), None, &data).unwrap();
        assert_eq!(e.report.samples, 50);
        assert_eq!(e.report.excluded_out_of_bounds, 0);
        assert!(e.report.max_abs_f32_f64_difference_deg.unwrap() < 1e-4);
        let expected = ErrorMetrics::from_rad(&truth, &e.estimate_rad);
        assert_eq!(e.report.mae_deg, expected.mae_deg);
        // Inputs inside [0, 1] = the mapminmax range: nothing extrapolates.
        assert_eq!(e.report.extrapolating_fraction, 0.0);
    }

    #[test]
    fn out_of_bounds_samples_are_excluded_and_counted() {
        let net = network();
        let mut cols = motor_columns(6);
        let pi = std::f64::consts::PI;
        cols.push((
            JOINT_ANGLE_COLUMN,
            vec![pi, 1.0, pi, 5.0, std::f64::consts::FRAC_PI_2, pi],
        ));
        let t = table(&cols);
        let data = EvalData::from_table(Path::new("x.csv"), SensorySet::MotorPosVel, &t).unwrap();
        let e = evaluate(&net, None, None, &data).unwrap();
        assert_eq!((e.report.samples, e.report.excluded_out_of_bounds), (4, 2));
        assert_eq!(e.truth_rad.len(), 4);
    }

    #[test]
    fn without_a_true_angle_only_estimates_and_extrapolation_are_known() {
        let net = network();
        let mut cols = motor_columns(4);
        cols[0].1[1] = 3.0; // far outside the babbled [0, 1]
        let t = table(&cols);
        let data = EvalData::from_table(Path::new("x.csv"), SensorySet::MotorPosVel, &t).unwrap();
        let e = evaluate(&net, None, None, &data).unwrap();
        assert!(e.report.mae_deg.is_nan());
        assert_eq!(e.report.extrapolating_fraction, 0.25);
        assert_eq!(e.estimate_rad.len(), 4);
        assert_eq!(e.time_s, vec![0.0, 1e-3, 2e-3, 3e-3]);
    }

    #[test]
    fn empty_data_is_an_error() {
        let net = network();
        let t = table(&motor_columns(0));
        let data = EvalData::from_table(Path::new("empty.csv"), SensorySet::MotorPosVel, &t).unwrap();
        assert!(matches!(
            evaluate(&net, None, None, &data),
            Err(EvalError::NoSamples { .. })
        ));
    }
}

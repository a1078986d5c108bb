//! `insideout closed-loop`: a test movement controlled on a trained network's estimate of the joint angle
//! (`host_sim::closed_loop`), beside the same movement under true-state feedback, with its CSV and plot.

use std::path::{Path, PathBuf};
use std::time::Instant;

use host_sim::{
    simulate_closed_loop, ClosedLoopConfig, ClosedLoopRun, Feedback, JointAngleEstimator, JointStateFilter,
    Movement, PlantParams, SignalTable, SimError, TableError,
};
use trainer::HostModel;

use crate::output::prepare_output_dir;
use crate::plots::{plot_movement, PlotError};

/// The f32 estimator of a blob, reading its set's signals from a sensor sample: what the MCU runs.
pub struct ModelEstimator<'a> {
    model: &'a HostModel,
    /// Position of each of the set's signals in [`Signal::ALL`].
    columns: Vec<usize>,
    inputs: Vec<f32>,
    /// The model's input low-pass over this run's samples (pass-through without one).
    filter: estimator::InputFilterState,
    /// Estimates flagged as extrapolating.
    pub extrapolating: usize,
    /// Estimates made.
    pub estimates: usize,
}

impl<'a> ModelEstimator<'a> {
    /// The estimator of `model`, for one run (its input filter, if any, starts at the run's first sample).
    pub fn new(model: &'a HostModel) -> Self {
        let columns = model
            .sensory_set
            .signals()
            .iter()
            .map(|s| s.index())
            .collect::<Vec<_>>();
        ModelEstimator {
            model,
            inputs: vec![0.0; columns.len()],
            filter: model.input_filter_state(),
            columns,
            extrapolating: 0,
            estimates: 0,
        }
    }
}

impl JointAngleEstimator for ModelEstimator<'_> {
    fn estimate_rad(&mut self, signals: &[f64; 12]) -> Option<f64> {
        for (input, &c) in self.inputs.iter_mut().zip(&self.columns) {
            *input = signals[c] as f32;
        }
        self.filter.apply(&mut self.inputs);
        let estimate = self.model.estimate(&self.inputs).ok()?;
        self.estimates += 1;
        self.extrapolating += usize::from(estimate.extrapolating);
        Some(f64::from(estimate.joint_angle_rad))
    }
}

/// One closed-loop comparison.
#[derive(Debug, Clone)]
pub struct ClosedLoopOutcome {
    /// Under estimate feedback.
    pub estimated: ClosedLoopRun,
    /// The same movement under true-state feedback.
    pub true_state: ClosedLoopRun,
    /// Estimates flagged extrapolating, of all made.
    pub extrapolating: (usize, usize),
    /// Control steps per second of wall time under estimate feedback (plant, estimator and controller together).
    pub steps_per_s: f64,
    /// Files written (CSV, plot).
    pub written: Vec<PathBuf>,
}

/// What stopped a closed-loop run before it could start or be written.
#[derive(Debug)]
#[non_exhaustive]
pub enum ClosedLoopError {
    /// The simulator refused the settings.
    Sim(SimError),
    /// The CSV could not be written.
    Table(TableError),
    /// The plot could not be drawn.
    Plot(PlotError),
    /// The output directory is unusable.
    Output(crate::output::OutputError),
}

impl std::fmt::Display for ClosedLoopError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ClosedLoopError::Sim(e) => write!(f, "closed loop: {e}"),
            ClosedLoopError::Table(e) => e.fmt(f),
            ClosedLoopError::Plot(e) => e.fmt(f),
            ClosedLoopError::Output(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for ClosedLoopError {}

/// Runs `movement` (reference seed `movement_seed`) on the blob's plant under the model's feedback with
/// `delay_samples` of measurement delay through `filter`, and under true-state feedback; writes `closed_loop_<movement>.csv` and
/// `.png` to `out_dir`.
#[allow(clippy::too_many_arguments)]
pub fn run_closed_loop(
    model: &HostModel,
    plant: &PlantParams,
    movement: Movement,
    movement_seed: u64,
    seconds: Option<f64>,
    delay_samples: u16,
    filter: JointStateFilter,
    torque_limit_nm: f64,
    out_dir: &Path,
) -> Result<ClosedLoopOutcome, ClosedLoopError> {
    prepare_output_dir(out_dir).map_err(ClosedLoopError::Output)?;
    let config = ClosedLoopConfig {
        movement: trainer::pipeline::movement_config(movement, plant, movement_seed),
        seconds,
        torque_limit_nm,
    };
    let true_state = simulate_closed_loop(&config, Feedback::TrueState).map_err(ClosedLoopError::Sim)?;
    let mut estimator = ModelEstimator::new(model);
    let started = Instant::now();
    let estimated = simulate_closed_loop(
        &config,
        Feedback::Estimated {
            estimator: &mut estimator,
            delay_samples,
            filter,
        },
    )
    .map_err(ClosedLoopError::Sim)?;
    let steps_per_s = estimated.time_s.len() as f64 / started.elapsed().as_secs_f64().max(1e-9);
    let name = movement.name();
    let csv = out_dir.join(format!("closed_loop_{name}.csv"));
    let r = &estimated;
    let mut columns: Vec<(String, Vec<f64>)> = vec![
        ("time_s".into(), r.time_s.clone()),
        ("desired_joint_angle_rad".into(), r.reference_rad.clone()),
        ("joint_angle_rad".into(), r.joint_angle_rad.clone()),
        ("estimated_joint_angle_rad".into(), r.estimated_angle_rad.clone()),
        ("fed_back_joint_angle_rad".into(), r.fed_back_angle_rad.clone()),
        ("motor1_torque_nm".into(), r.torque_nm[0].clone()),
        ("motor2_torque_nm".into(), r.torque_nm[1].clone()),
        ("tendon1_tension_n".into(), r.tension_n[0].clone()),
        ("tendon2_tension_n".into(), r.tension_n[1].clone()),
    ];
    // The true-state run's angle beside it, where both runs have the sample.
    if true_state.time_s.len() >= r.time_s.len() {
        columns.push((
            "true_state_joint_angle_rad".into(),
            true_state.joint_angle_rad[..r.time_s.len()].to_vec(),
        ));
    }
    SignalTable::from_columns(columns)
        .and_then(|t| t.write_csv(&csv))
        .map_err(ClosedLoopError::Table)?;
    let mut written = vec![csv];
    if !r.time_s.is_empty() {
        let png = out_dir.join(format!("closed_loop_{name}.png"));
        let title = format!(
            "{name} in closed loop on the {} network's estimate ({delay_samples} sample delay, {}): reference vs joint angle",
            model.sensory_set,
            filter.label()
        );
        plot_movement(&png, &title, &r.time_s, &r.reference_rad, &r.joint_angle_rad)
            .map_err(ClosedLoopError::Plot)?;
        written.push(png);
    }
    Ok(ClosedLoopOutcome {
        estimated,
        true_state,
        extrapolating: (estimator.extrapolating, estimator.estimates),
        steps_per_s,
        written,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_model_estimator_reads_its_inputs_through_the_models_filter() {
        let weights = estimator::NetworkWeights {
            inputs: 4,
            hidden: 2,
            input_min: &[0.0; 4],
            input_max: &[1.0; 4],
            target_min_rad: 1.5,
            target_max_rad: 4.5,
            w1: &[0.3, -0.2, 0.1, 0.4, -0.5, 0.25, 0.05, -0.1],
            b1: &[0.1, -0.2],
            w2: &[0.7, -0.3],
            b2: 0.05,
        };
        let plain = HostModel::from_weights(
            estimator::SensorySet::MotorPosVel,
            &weights,
            estimator::Provenance::default(),
        )
        .unwrap();
        let mut filtered = plain.clone();
        filtered.input_filter = estimator::InputLowPass::new(2e-3, 1e-3);
        let frames: Vec<[f64; 12]> = (0..6)
            .map(|k| core::array::from_fn(|i| ((k * 3 + i) % 5) as f64 / 4.0))
            .collect();
        let (mut a, mut b) = (ModelEstimator::new(&plain), ModelEstimator::new(&filtered));
        let mut state = filtered.input_filter_state();
        let columns: Vec<usize> = estimator::SensorySet::MotorPosVel
            .signals()
            .iter()
            .map(|s| s.index())
            .collect();
        let mut differ = 0;
        for frame in &frames {
            let mut x: Vec<f32> = columns.iter().map(|&c| frame[c] as f32).collect();
            let raw = a.estimate_rad(frame).unwrap();
            state.apply(&mut x);
            let expected = f64::from(filtered.estimate(&x).unwrap().joint_angle_rad);
            let got = b.estimate_rad(frame).unwrap();
            assert_eq!(got, expected);
            differ += usize::from(got != raw);
        }
        assert!(differ > 0, "the filter changes some estimates");
    }
}

//! `insideout closed-loop`: a test movement controlled on a trained network's estimate of the joint angle
//! (`host_sim::closed_loop`), beside the same movement under true-state feedback, with its CSV and plot.

use std::path::{Path, PathBuf};
use std::time::Instant;

use estimator::{SensorySet, Signal};
use host_sim::{
    simulate_closed_loop, ClosedLoopConfig, ClosedLoopRun, ControllerTensions, Feedback, JointAngleEstimator,
    JointStateFilter, Movement, PlantParams, SensorPreset, SignalTable, SimError, TableError,
};
use trainer::HostModel;

use crate::output::prepare_output_dir;
use crate::plots::{plot_two_angles, PlotError};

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

/// How a controller is fed from an estimator: the measurement delay, the filter that makes the angle and velocity
/// at the control step, and where the tensions of its model come from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopFeedback {
    /// Samples between a sensor sample and the control step that uses its estimate (1 on real hardware).
    pub delay_samples: u16,
    /// The angle and velocity filter.
    pub filter: JointStateFilter,
    /// The controller's tensions.
    pub tensions: ControllerTensions,
}

impl LoopFeedback {
    /// What a network of `set` controls best on (docs/closed-loop.md): the quadratic predictor over the estimates,
    /// and where the set reads both tendon tensions the load cells' readings and rates in the controller's
    /// model ([`ControllerTensions::MeasuredWithRates`]), otherwise the tension law at the estimated angle.
    pub fn recommended(set: SensorySet, delay_samples: u16) -> LoopFeedback {
        if reads_tensions(set) {
            LoopFeedback {
                delay_samples,
                filter: JointStateFilter::Predictor,
                tensions: ControllerTensions::MeasuredWithRates,
            }
        } else {
            LoopFeedback::estimate_only(delay_samples)
        }
    }

    /// The feedbacks `insideout sweep closed-loop` runs a network of `set` on: [`LoopFeedback::estimate_only`]
    /// and, where the set reads the tensions, the load cells in SPEC §2's expressions with the joint observer
    /// (at its default bandwidth), and [`LoopFeedback::recommended`].
    pub fn studied(set: SensorySet, delay_samples: u16) -> Vec<LoopFeedback> {
        let mut feedbacks = vec![LoopFeedback::estimate_only(delay_samples)];
        if reads_tensions(set) {
            feedbacks.push(LoopFeedback {
                delay_samples,
                filter: JointStateFilter::Observer {
                    bandwidth_hz: JointStateFilter::DEFAULT_OBSERVER_BANDWIDTH_HZ,
                },
                tensions: ControllerTensions::Measured,
            });
            feedbacks.push(LoopFeedback::recommended(set, delay_samples));
        }
        feedbacks
    }

    /// The controller fed only the estimated angle: the quadratic predictor and the tension law at the estimate.
    pub fn estimate_only(delay_samples: u16) -> LoopFeedback {
        LoopFeedback {
            delay_samples,
            filter: JointStateFilter::Predictor,
            tensions: ControllerTensions::Model,
        }
    }

    /// Refuses a feedback that reads a load cell the network's set does not have (the observer and measured
    /// tensions both do), naming what is missing.
    pub fn check(&self, set: SensorySet) -> Result<(), ClosedLoopError> {
        if reads_tensions(set) {
            return Ok(());
        }
        let what = match (self.filter, self.tensions) {
            (JointStateFilter::Observer { .. }, _) => "the joint observer",
            (_, ControllerTensions::Measured | ControllerTensions::MeasuredWithRates) => {
                "measured controller tensions"
            }
            _ => return Ok(()),
        };
        Err(ClosedLoopError::NeedsTensions {
            what,
            set: set.cli_name(),
        })
    }

    /// `observer-10hz, measured tensions`: the filter and the tensions, for records and tables (the delay is
    /// recorded beside it).
    pub fn recipe_label(&self) -> String {
        format!("{}, {} tensions", self.filter.label(), self.tensions.name())
    }

    /// `observer-10hz, measured tensions, 1 sample delay`, for titles and tables.
    pub fn label(&self) -> String {
        format!(
            "{}, {} tensions, {} sample delay",
            self.filter.label(),
            self.tensions.name(),
            self.delay_samples
        )
    }
}

/// Whether the set reads both tendon tensions.
pub fn reads_tensions(set: SensorySet) -> bool {
    let signals = set.signals();
    signals.contains(&Signal::Tendon1Tension) && signals.contains(&Signal::Tendon2Tension)
}

/// One closed-loop run to make: the movement, its feedback and the robot's sensors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosedLoopRequest {
    /// The movement.
    pub movement: Movement,
    /// Seed of its reference trajectory.
    pub movement_seed: u64,
    /// Simulate only this many seconds (`None`: the whole movement).
    pub seconds: Option<f64>,
    /// How the controller is fed.
    pub feedback: LoopFeedback,
    /// |τ| beyond this ends the run, N·m.
    pub torque_limit_nm: f64,
    /// The robot's sensors under estimate feedback.
    pub sensors: SensorPreset,
    /// Seed of their noise.
    pub sensor_seed: u64,
}

/// One closed-loop comparison.
#[derive(Debug, Clone)]
pub struct ClosedLoopOutcome {
    /// Under estimate feedback.
    pub estimated: ClosedLoopRun,
    /// The same movement under true-state feedback.
    pub true_state: ClosedLoopRun,
    /// The same movement with the controller of `estimated` (its tensions) fed the true joint angle and velocity;
    /// `None` when that controller is the paper's (model tensions), whose baseline is `true_state`.
    pub same_controller: Option<ClosedLoopRun>,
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
    /// The feedback reads load cells the network's sensory set does not have.
    NeedsTensions {
        /// The part that needs them.
        what: &'static str,
        /// The set's CLI name.
        set: &'static str,
    },
}

impl std::fmt::Display for ClosedLoopError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ClosedLoopError::Sim(e) => write!(f, "closed loop: {e}"),
            ClosedLoopError::Table(e) => e.fmt(f),
            ClosedLoopError::Plot(e) => e.fmt(f),
            ClosedLoopError::Output(e) => e.fmt(f),
            ClosedLoopError::NeedsTensions { what, set } => write!(
                f,
                "{what} reads the tendon tensions, which a `{set}` network's robot does not measure; use \
                 `--filter predictor --tensions model`"
            ),
        }
    }
}

impl std::error::Error for ClosedLoopError {}

/// Runs `request`'s movement on the blob's plant under the model's feedback, and under true-state feedback; writes
/// `closed_loop_<movement>.csv` and `.png` to `out_dir`.
pub fn run_closed_loop(
    model: &HostModel,
    plant: &PlantParams,
    request: &ClosedLoopRequest,
    out_dir: &Path,
) -> Result<ClosedLoopOutcome, ClosedLoopError> {
    request.feedback.check(model.sensory_set)?;
    prepare_output_dir(out_dir).map_err(ClosedLoopError::Output)?;
    let movement = request.movement;
    let config = ClosedLoopConfig {
        movement: trainer::pipeline::movement_config(movement, plant, request.movement_seed),
        seconds: request.seconds,
        torque_limit_nm: request.torque_limit_nm,
        sensors: request.sensors.model(),
        sensor_seed: request.sensor_seed,
    };
    let true_state = simulate_closed_loop(&config, Feedback::TrueState).map_err(ClosedLoopError::Sim)?;
    let same_controller = match request.feedback.tensions {
        ControllerTensions::Model => None,
        tensions => Some(
            simulate_closed_loop(&config, Feedback::TrueJointState { tensions })
                .map_err(ClosedLoopError::Sim)?,
        ),
    };
    let mut estimator = ModelEstimator::new(model);
    let started = Instant::now();
    let LoopFeedback {
        delay_samples,
        filter,
        tensions,
    } = request.feedback;
    let estimated = simulate_closed_loop(
        &config,
        Feedback::Estimated {
            estimator: &mut estimator,
            delay_samples,
            filter,
            tensions,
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
        let feedback = &request.feedback;
        let title = format!(
            "{name} on the {} estimate ({}, {} tensions, {} sensors)",
            model.sensory_set,
            feedback.filter.label(),
            feedback.tensions.name(),
            request.sensors
        );
        plot_two_angles(
            &png,
            &title,
            &r.time_s,
            (&r.reference_rad, &r.joint_angle_rad),
            ["reference x1d", "joint angle x1", "x1d − x1 (°)"],
        )
        .map_err(ClosedLoopError::Plot)?;
        written.push(png);
    }
    Ok(ClosedLoopOutcome {
        estimated,
        true_state,
        same_controller,
        extrapolating: (estimator.extrapolating, estimator.estimates),
        steps_per_s,
        written,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_recommended_feedback_reads_load_cells_only_where_the_set_has_them() {
        for set in SensorySet::ALL {
            let recommended = LoopFeedback::recommended(set, 1);
            assert!(recommended.check(set).is_ok(), "{set}");
            let measured = recommended.tensions == ControllerTensions::MeasuredWithRates;
            assert_eq!(measured, reads_tensions(set), "{set}");
            assert_eq!(recommended.filter, JointStateFilter::Predictor, "{set}");
        }
        assert!(reads_tensions(SensorySet::BioInspired) && reads_tensions(SensorySet::AllAvailable));
        assert!(!reads_tensions(SensorySet::MotorPosVel) && !reads_tensions(SensorySet::AllMotor));
        let observer = LoopFeedback {
            filter: JointStateFilter::Observer { bandwidth_hz: 10.0 },
            ..LoopFeedback::estimate_only(1)
        };
        let e = observer.check(SensorySet::MotorPosVel).unwrap_err().to_string();
        assert!(e.contains("joint observer") && e.contains("motor-pos-vel"), "{e}");
        let load_cells = LoopFeedback::recommended(SensorySet::BioInspired, 1);
        let e = load_cells.check(SensorySet::AllMotor).unwrap_err().to_string();
        assert!(e.contains("measured controller tensions"), "{e}");
        assert!(LoopFeedback::estimate_only(1).check(SensorySet::AllMotor).is_ok());
        assert_eq!(
            load_cells.label(),
            "predictor, measured-rates tensions, 1 sample delay"
        );
    }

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

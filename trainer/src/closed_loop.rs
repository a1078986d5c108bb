//! A blob's network controlling a test movement (`host_sim::closed_loop`): [`ModelEstimator`] is the f32 estimator
//! of the blob reading a sensor sample, as the MCU runs it, and [`compare`] runs one movement under its estimate
//! beside true-state feedback (and, for a controller that reads the load cells, beside that controller fed the
//! true joint state). Writes nothing: the `insideout closed-loop` command and the Python package build on it.

use std::fmt;
use std::time::Instant;

use host_sim::{
    simulate_closed_loop, simulate_with_controller, ClosedLoopConfig, ClosedLoopRun, ControllerTensions,
    Feedback, JointAngleEstimator, LoopFeedback, MissingLoadCells, Movement, PlantParams, PortableController,
    SensorPreset, SimError,
};

use crate::model::HostModel;

/// The f32 estimator of a blob, reading its set's signals from a sensor sample (through the blob's input
/// low-pass, if it has one): what the MCU runs.
pub struct ModelEstimator<'a> {
    model: &'a HostModel,
    /// Position of each of the set's signals in [`estimator::Signal::ALL`].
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
        self.estimate(signals).map(|(angle, _)| angle)
    }

    fn estimate(&mut self, signals: &[f64; 12]) -> Option<(f64, bool)> {
        for (input, &c) in self.inputs.iter_mut().zip(&self.columns) {
            *input = signals[c] as f32;
        }
        self.filter.apply(&mut self.inputs);
        let estimate = self.model.estimate(&self.inputs).ok()?;
        self.estimates += 1;
        self.extrapolating += usize::from(estimate.extrapolating);
        Some((f64::from(estimate.joint_angle_rad), estimate.extrapolating))
    }

    fn extrapolation_counts(&self) -> (usize, usize) {
        (self.extrapolating, self.estimates)
    }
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
    /// The controller: `None` for the paper's (f64, `host_sim::FblController`, its tensions from `feedback`), or a
    /// portable controller of `insideout-control` (the firmware's code), fed by `feedback`'s delay and filter and
    /// reading the load cells unless `feedback.tensions` is [`ControllerTensions::Model`].
    pub controller: Option<PortableController>,
}

impl ClosedLoopRequest {
    /// The simulator's configuration of this request on `plant`.
    fn loop_config(&self, plant: &PlantParams) -> ClosedLoopConfig {
        ClosedLoopConfig {
            movement: crate::pipeline::movement_config(self.movement, plant, self.movement_seed),
            seconds: self.seconds,
            torque_limit_nm: self.torque_limit_nm,
            sensors: self.sensors.model(),
            sensor_seed: self.sensor_seed,
        }
    }

    /// The whole of `movement` (reference seed 0) on the recommended feedback of a `set` network
    /// ([`LoopFeedback::recommended`], one sample of delay), ideal sensors, the default torque limit.
    pub fn recommended(movement: Movement, set: estimator::SensorySet) -> Self {
        ClosedLoopRequest {
            movement,
            movement_seed: 0,
            seconds: None,
            feedback: LoopFeedback::recommended(set, 1),
            torque_limit_nm: host_sim::closed_loop::DEFAULT_TORQUE_LIMIT_NM,
            sensors: SensorPreset::Ideal,
            sensor_seed: 0,
            controller: None,
        }
    }
}

/// One closed-loop comparison.
#[derive(Debug, Clone)]
pub struct ClosedLoopComparison {
    /// Under estimate feedback.
    pub estimated: ClosedLoopRun,
    /// The same movement under true-state feedback with the paper's controller (the reproduction's baseline,
    /// noise-free whatever the sensors).
    pub true_state: ClosedLoopRun,
    /// The same movement with the controller of `estimated` (its tensions) fed the true joint angle and velocity;
    /// `None` when that controller is the paper's (model tensions), whose baseline is `true_state`. For a portable
    /// controller: that controller on the true joint angle and velocity under the request's sensors.
    pub same_controller: Option<ClosedLoopRun>,
    /// Estimates flagged extrapolating, of all made.
    pub extrapolating: (usize, usize),
    /// Control steps per second of wall time under estimate feedback (plant, estimator and controller together).
    pub steps_per_s: f64,
}

/// Why a closed-loop comparison could not run at all (what goes wrong during a run is its
/// [`host_sim::closed_loop::EarlyEnd`]).
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum ClosedLoopError {
    /// The simulator refused the settings.
    Sim(SimError),
    /// The feedback reads load cells the network's sensory set does not have.
    MissingLoadCells(MissingLoadCells),
    /// The torque limit is not a positive number of N·m.
    TorqueLimit(f64),
    /// A remote controller runs a portable controller: the request names none.
    NoPortableController,
}

impl fmt::Display for ClosedLoopError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ClosedLoopError::Sim(e) => write!(f, "closed loop: {e}"),
            ClosedLoopError::MissingLoadCells(e) => e.fmt(f),
            ClosedLoopError::TorqueLimit(limit) => {
                write!(f, "torque limit {limit} must be a positive number of N·m")
            }
            ClosedLoopError::NoPortableController => f.write_str(
                "a firmware runs one of the portable controllers (fbl, pd, sliding-mode), not the paper's",
            ),
        }
    }
}

impl std::error::Error for ClosedLoopError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            ClosedLoopError::Sim(e) => Some(e),
            ClosedLoopError::MissingLoadCells(e) => Some(e),
            ClosedLoopError::TorqueLimit(_) | ClosedLoopError::NoPortableController => None,
        }
    }
}

/// Runs `request`'s movement on `plant` controlled on `model`'s estimate (the host's f32 [`ModelEstimator`]),
/// under true-state feedback, and (for a controller that reads the load cells) that controller on the true joint
/// state.
pub fn compare(
    model: &HostModel,
    plant: &PlantParams,
    request: &ClosedLoopRequest,
) -> Result<ClosedLoopComparison, ClosedLoopError> {
    compare_with(model, plant, request, &mut ModelEstimator::new(model))
}

/// [`compare`] with the estimates from `estimator` (e.g. a firmware over its serial link), which must estimate as
/// `model` does: the feedback is checked against `model`'s sensory set.
pub fn compare_with(
    model: &HostModel,
    plant: &PlantParams,
    request: &ClosedLoopRequest,
    estimator: &mut dyn JointAngleEstimator,
) -> Result<ClosedLoopComparison, ClosedLoopError> {
    if !(request.torque_limit_nm.is_finite() && request.torque_limit_nm > 0.0) {
        return Err(ClosedLoopError::TorqueLimit(request.torque_limit_nm));
    }
    match request.controller {
        None => request.feedback.check(model.sensory_set),
        Some(_) => request.feedback.check_portable(model.sensory_set),
    }
    .map_err(ClosedLoopError::MissingLoadCells)?;
    let config = request.loop_config(plant);
    let true_state = simulate_closed_loop(&config, Feedback::TrueState).map_err(ClosedLoopError::Sim)?;
    let LoopFeedback {
        delay_samples,
        filter,
        tensions,
    } = request.feedback;
    let run = |feedback: Feedback<'_>| match &request.controller {
        None => simulate_closed_loop(&config, feedback),
        Some(controller) => simulate_with_controller(&config, controller, feedback),
    };
    let same_controller = match (request.controller, tensions) {
        (None, ControllerTensions::Model) => None,
        _ => Some(run(Feedback::TrueJointState { tensions }).map_err(ClosedLoopError::Sim)?),
    };
    let started = Instant::now();
    let estimated = run(Feedback::Estimated {
        estimator: &mut *estimator,
        delay_samples,
        filter,
        tensions,
    })
    .map_err(ClosedLoopError::Sim)?;
    let steps_per_s = estimated.time_s.len() as f64 / started.elapsed().as_secs_f64().max(1e-9);
    Ok(ClosedLoopComparison {
        estimated,
        true_state,
        same_controller,
        extrapolating: estimator.extrapolation_counts(),
        steps_per_s,
    })
}

/// [`compare`] with the controller outside the simulator (`remote`, e.g. a firmware over its serial link, which
/// must run `request.controller` on `model`): its run under estimate feedback is `remote`'s, stepped with each
/// sensor sample (the estimate of that very sample: the request's delay does not apply); the true-state and
/// same-controller baselines are simulated here.
pub fn compare_with_remote(
    model: &HostModel,
    plant: &PlantParams,
    request: &ClosedLoopRequest,
    remote: &mut dyn host_sim::RemoteController,
) -> Result<ClosedLoopComparison, ClosedLoopError> {
    if !(request.torque_limit_nm.is_finite() && request.torque_limit_nm > 0.0) {
        return Err(ClosedLoopError::TorqueLimit(request.torque_limit_nm));
    }
    let Some(controller) = request.controller else {
        return Err(ClosedLoopError::NoPortableController);
    };
    request
        .feedback
        .check_portable(model.sensory_set)
        .map_err(ClosedLoopError::MissingLoadCells)?;
    let config = request.loop_config(plant);
    let true_state = simulate_closed_loop(&config, Feedback::TrueState).map_err(ClosedLoopError::Sim)?;
    let same_controller = simulate_with_controller(
        &config,
        &controller,
        Feedback::TrueJointState {
            tensions: request.feedback.tensions,
        },
    )
    .map_err(ClosedLoopError::Sim)?;
    let started = Instant::now();
    let estimated =
        host_sim::simulate_with_remote_controller(&config, remote).map_err(ClosedLoopError::Sim)?;
    let steps_per_s = estimated.time_s.len() as f64 / started.elapsed().as_secs_f64().max(1e-9);
    Ok(ClosedLoopComparison {
        estimated,
        true_state,
        same_controller: Some(same_controller),
        extrapolating: remote.extrapolation_counts(),
        steps_per_s,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use estimator::SensorySet;
    use host_sim::JointStateFilter;

    fn tiny(set: SensorySet) -> HostModel {
        let inputs = set.signals().len();
        let (w1, input_min, input_max) = (vec![0.1; 2 * inputs], vec![0.0; inputs], vec![1.0; inputs]);
        let weights = estimator::NetworkWeights {
            inputs,
            hidden: 2,
            input_min: &input_min,
            input_max: &input_max,
            target_min_rad: 1.5,
            target_max_rad: 4.5,
            w1: &w1,
            b1: &[0.1, -0.2],
            w2: &[0.7, -0.3],
            b2: 0.05,
        };
        HostModel::from_weights(set, &weights, estimator::Provenance::default()).unwrap()
    }

    #[test]
    fn the_model_estimator_reads_its_inputs_through_the_models_filter() {
        let plain = tiny(SensorySet::MotorPosVel);
        let mut filtered = plain.clone();
        filtered.input_filter = estimator::InputLowPass::new(2e-3, 1e-3);
        let frames: Vec<[f64; 12]> = (0..6)
            .map(|k| core::array::from_fn(|i| ((k * 3 + i) % 5) as f64 / 4.0))
            .collect();
        let (mut a, mut b) = (ModelEstimator::new(&plain), ModelEstimator::new(&filtered));
        let mut state = filtered.input_filter_state();
        let columns: Vec<usize> = SensorySet::MotorPosVel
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
        assert_eq!((b.estimates, a.estimates), (6, 6));
    }

    #[test]
    fn a_comparison_refuses_load_cells_a_set_lacks_and_a_bad_torque_limit() {
        let plant = PlantParams::default();
        let motor_only = tiny(SensorySet::MotorPosVel);
        let mut request = ClosedLoopRequest::recommended(Movement::AngleSinStiffSin, SensorySet::BioInspired);
        request.seconds = Some(0.05);
        let e = compare(&motor_only, &plant, &request).unwrap_err();
        assert!(matches!(e, ClosedLoopError::MissingLoadCells(_)), "{e}");
        assert!(e.to_string().contains("motor-pos-vel"), "{e}");
        let observer = ClosedLoopRequest {
            feedback: LoopFeedback {
                filter: JointStateFilter::Observer { bandwidth_hz: 10.0 },
                ..LoopFeedback::estimate_only(1)
            },
            ..request
        };
        let e = compare(&motor_only, &plant, &observer).unwrap_err();
        assert!(e.to_string().contains("joint observer"), "{e}");
        let unlimited = ClosedLoopRequest {
            torque_limit_nm: f64::NAN,
            ..ClosedLoopRequest::recommended(Movement::AngleSinStiffSin, SensorySet::MotorPosVel)
        };
        let e = compare(&motor_only, &plant, &unlimited).unwrap_err();
        assert!(matches!(e, ClosedLoopError::TorqueLimit(v) if v.is_nan()), "{e}");
    }

    #[test]
    fn a_comparison_runs_the_baselines_its_controller_needs() {
        let plant = PlantParams::default();
        let bio = tiny(SensorySet::BioInspired);
        let mut request = ClosedLoopRequest::recommended(Movement::AngleSinStiffSin, SensorySet::BioInspired);
        request.seconds = Some(0.2);
        let c = compare(&bio, &plant, &request).unwrap();
        assert_eq!(c.true_state.time_s.len(), 201);
        let same = c
            .same_controller
            .expect("a load-cell controller has its own baseline");
        assert_eq!(same.time_s.len(), 201);
        assert!(same.ended_early.is_none());
        // A two-unit network with made-up weights cannot hold the joint, but its run says when and why.
        assert!(c.estimated.ended_early.is_some() || c.estimated.time_s.len() == 201);
        assert!(c.extrapolating.1 >= c.estimated.time_s.len());
        let paper = ClosedLoopRequest {
            feedback: LoopFeedback::estimate_only(1),
            ..request
        };
        assert!(compare(&bio, &plant, &paper).unwrap().same_controller.is_none());
    }
}

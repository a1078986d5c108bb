//! `insideout closed-loop`: a test movement controlled on a trained network's estimate of the joint angle
//! ([`trainer::closed_loop::compare`]), beside the same movement under true-state feedback, with its CSV and plot.

use std::path::{Path, PathBuf};

use host_sim::JointAngleEstimator;
use host_sim::{PlantParams, SignalTable, TableError};
use trainer::closed_loop::{compare, compare_with, ClosedLoopComparison, ClosedLoopRequest};
use trainer::HostModel;

use crate::output::prepare_output_dir;
use crate::plots::{plot_two_angles, PlotError};

/// Where the run under estimate feedback gets its estimates or its torques.
pub enum Source<'a> {
    /// The host's f32 estimator of the model, the controller here.
    Host,
    /// Another estimator (a firmware's estimates), the controller here.
    Estimator(&'a mut dyn JointAngleEstimator),
    /// A controller outside (a firmware's control loop): its torques drive the plant.
    Controller(&'a mut dyn host_sim::RemoteController),
}

/// One closed-loop comparison and the files it wrote.
#[derive(Debug, Clone)]
pub struct ClosedLoopOutcome {
    /// The runs.
    pub comparison: ClosedLoopComparison,
    /// Files written (CSV, plot).
    pub written: Vec<PathBuf>,
}

/// What stopped a closed-loop run before it could start or be written.
#[derive(Debug)]
#[non_exhaustive]
pub enum ClosedLoopError {
    /// The comparison could not run.
    Compare(trainer::closed_loop::ClosedLoopError),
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
            ClosedLoopError::Compare(e) => e.fmt(f),
            ClosedLoopError::Table(e) => e.fmt(f),
            ClosedLoopError::Plot(e) => e.fmt(f),
            ClosedLoopError::Output(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for ClosedLoopError {}

/// Runs `request`'s movement on the blob's plant under the model's feedback and its baselines
/// ([`compare`]), with the estimates or the torques of `source`; writes
/// `closed_loop_<movement>.csv` and `.png` to `out_dir`.
pub fn run_closed_loop(
    model: &HostModel,
    plant: &PlantParams,
    request: &ClosedLoopRequest,
    source: Source<'_>,
    out_dir: &Path,
) -> Result<ClosedLoopOutcome, ClosedLoopError> {
    match request.controller {
        None => request.feedback.check(model.sensory_set),
        Some(_) => request.feedback.check_portable(model.sensory_set),
    }
    .map_err(|e| ClosedLoopError::Compare(trainer::closed_loop::ClosedLoopError::MissingLoadCells(e)))?;
    prepare_output_dir(out_dir).map_err(ClosedLoopError::Output)?;
    let comparison = match source {
        Source::Host => compare(model, plant, request),
        Source::Estimator(estimator) => compare_with(model, plant, request, estimator),
        Source::Controller(remote) => {
            trainer::closed_loop::compare_with_remote(model, plant, request, remote)
        }
    }
    .map_err(ClosedLoopError::Compare)?;
    let (estimated, true_state) = (&comparison.estimated, &comparison.true_state);
    let movement = request.movement;
    let name = movement.name();
    let csv = out_dir.join(format!("closed_loop_{name}.csv"));
    let r = estimated;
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
        // Short enough for the plot's width (about 100 characters): the paper's controller names its tensions, a
        // portable one its kind (its tensions follow from the set).
        let title = match &request.controller {
            None => format!(
                "{name} on the {} estimate ({}, {} tensions, {} sensors)",
                model.sensory_set,
                feedback.filter.label(),
                feedback.tensions.name(),
                request.sensors
            ),
            Some(c) => format!(
                "{name} on the {} estimate: {} ({}), {}, {} sensors",
                model.sensory_set,
                c.settings.kind().name(),
                c.precision.name(),
                feedback.filter.label(),
                request.sensors
            ),
        };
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
    Ok(ClosedLoopOutcome { comparison, written })
}

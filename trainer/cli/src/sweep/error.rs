//! What can stop a sweep or a report.

use std::fmt;
use std::path::PathBuf;

/// Errors of sweep planning, running and reporting.
#[derive(Debug)]
#[non_exhaustive]
pub enum SweepError {
    /// `--shard` is not `i/n` with 1 ≤ i ≤ n.
    BadShard(String),
    /// The plan is unusable.
    InvalidPlan(String),
    /// A `--values` item is not a value of the experiment.
    BadValue {
        /// The item.
        item: String,
        /// What it should have been.
        expected: &'static str,
    },
    /// A `--time-limit` is not a wall time such as `90m`.
    BadDuration(String),
    /// The test movements of a value could not be simulated.
    Movements {
        /// The value's label.
        value: String,
        /// The simulator's error.
        source: host_sim::SimError,
    },
    /// A result file exists but belongs to another plan.
    PlanMismatch {
        /// The file.
        path: PathBuf,
        /// What differs.
        detail: String,
    },
    /// A result file could not be read or parsed.
    BadResultFile {
        /// The file.
        path: PathBuf,
        /// Why.
        detail: String,
    },
    /// Reading or writing a file failed.
    Io {
        /// The path.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// An output file could not be written.
    Output(crate::output::OutputError),
    /// A trial failed.
    Trial {
        /// The task's value label.
        value: String,
        /// The trial number.
        trial: usize,
        /// What went wrong.
        detail: String,
    },
    /// An interrupt stopped the sweep after its trials in flight had finished.
    Interrupted {
        /// Trials left for a rerun.
        not_started: usize,
    },
}

impl fmt::Display for SweepError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SweepError::BadShard(text) => {
                write!(
                    f,
                    "--shard {text:?} is not of the form i/n with 1 <= i <= n (e.g. --shard 2/4)"
                )
            }
            SweepError::InvalidPlan(why) => write!(f, "invalid sweep: {why}"),
            SweepError::BadValue { item, expected } => {
                write!(f, "invalid sweep: --values: {item:?} is not {expected}")
            }
            SweepError::BadDuration(text) => write!(
                f,
                "invalid duration {text:?}: use whole numbers with units h, m, s, e.g. 90m or 2h30m"
            ),
            SweepError::Movements { value, source } => {
                write!(f, "simulating the test movements of {value} failed: {source}")
            }
            SweepError::PlanMismatch { path, detail } => write!(
                f,
                "{} holds a trial of a different sweep ({detail}); use another --out directory or remove it",
                path.display()
            ),
            SweepError::BadResultFile { path, detail } => {
                write!(f, "cannot read trial result {}: {detail}", path.display())
            }
            SweepError::Io { path, source } => write!(f, "{}: {source}", path.display()),
            SweepError::Output(e) => e.fmt(f),
            SweepError::Trial { value, trial, detail } => {
                write!(f, "trial {trial} of {value} failed: {detail}")
            }
            SweepError::Interrupted { not_started } => write!(
                f,
                "interrupted: {not_started} trials not started; rerun the same command to run them"
            ),
        }
    }
}

impl std::error::Error for SweepError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            SweepError::Io { source, .. } => Some(source),
            SweepError::Output(e) => Some(e),
            SweepError::Movements { source, .. } => Some(source),
            _ => None,
        }
    }
}

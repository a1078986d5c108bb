//! The typed errors of the simulator ([`SimError`]) and of the CSV tables ([`TableError`]).

use core::fmt;
use std::path::PathBuf;

/// What went wrong in a simulation: a bad parameter, a state that blew up, a slack tendon under feedback
/// linearisation, or a babbling run that never met the acceptance rule.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum SimError {
    /// A parameter is out of its valid range (non-positive inertia or time step, NaN, reversed range, …).
    InvalidParameter {
        /// The parameter's name, with its unit (e.g. `joint_inertia_kg_m2`).
        name: &'static str,
        /// The rejected value (the first element of a pair when a range is rejected).
        value: f64,
        /// Why it was rejected (e.g. "must be positive and finite").
        reason: &'static str,
    },
    /// The integrated state became non-finite (SPEC §9: an error, never NaN data).
    NonFiniteState {
        /// What was being simulated (e.g. "babbling attempt 3", "movement angle-sin-stiff-sin").
        context: String,
        /// Index of the first non-finite state on the integration grid.
        step: usize,
        /// Time of that state, s.
        time_s: f64,
    },
    /// A tendon went slack during a feedback-linearised movement, so the decoupling matrix is singular
    /// (SPEC §2.4, §9.11).
    SlackTendon {
        /// The movement's CLI name (e.g. `angle-sin-stiff-step`).
        movement: &'static str,
        /// Which tendon is slack (1 or 2).
        tendon: u8,
        /// Sample index at which it happened.
        step: usize,
        /// Time at which it happened, s.
        time_s: f64,
    },
    /// Every allowed babbling attempt was rejected by the acceptance rule (SPEC §4.4, §9.10).
    BabblingRetriesExhausted {
        /// Attempts made (1 + the allowed retries).
        attempts: u32,
        /// Attempts rejected because a tendon went more than 2 cm slack.
        slack_rejections: u32,
        /// Attempts rejected because the link did not come within 5° of both hard stops.
        range_rejections: u32,
    },
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SimError::InvalidParameter { name, value, reason } => {
                write!(f, "invalid parameter {name} = {value}: {reason}")
            }
            SimError::NonFiniteState {
                context,
                step,
                time_s,
            } => {
                write!(
                    f,
                    "{context}: the state became non-finite at step {step} (t = {time_s} s)"
                )
            }
            SimError::SlackTendon {
                movement,
                tendon,
                step,
                time_s,
            } => write!(
                f,
                "movement {movement}: tendon {tendon} went slack at t = {time_s} s (sample {step}); \
                 the feedback-linearisation decoupling matrix is singular"
            ),
            SimError::BabblingRetriesExhausted {
                attempts,
                slack_rejections,
                range_rejections,
            } => {
                write!(
                    f,
                    "motor babbling: all {attempts} attempts were rejected ({slack_rejections} because a tendon \
                     went more than 2 cm slack, {range_rejections} because the link did not come within 5° of \
                     both hard stops); "
                )?;
                if *range_rejections == 0 {
                    write!(
                        f,
                        "stiff tendons oscillate at 1 ms: babble with sub_steps_per_sample = 50 (20 µs)"
                    )
                } else {
                    write!(f, "use a longer duration or more retries")
                }
            }
        }
    }
}

impl std::error::Error for SimError {}

/// What went wrong reading or writing a CSV signal table.
#[derive(Debug)]
#[non_exhaustive]
pub enum TableError {
    /// The file could not be read, written or renamed.
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The file has no header line.
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// A header names a column twice, or has an empty name.
    BadHeader {
        /// The file (empty when building a table in memory).
        path: PathBuf,
        /// The offending column name.
        column: String,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// A data row has the wrong number of fields.
    RaggedRow {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// Fields expected (the header's).
        expected: usize,
        /// Fields found.
        found: usize,
    },
    /// A field is not a number.
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// The column's name.
        column: String,
        /// The text that failed to parse.
        text: String,
    },
    /// A value is NaN or infinite (rejected on reading and on writing).
    NonFinite {
        /// The file.
        path: PathBuf,
        /// 1-based line number in the file (data row r is on line r + 2).
        line: usize,
        /// The column's name.
        column: String,
    },
    /// A required column is absent.
    MissingColumn {
        /// The column's name.
        column: String,
    },
    /// A column's length differs from the table's.
    LengthMismatch {
        /// The column's name.
        column: String,
        /// The table's row count.
        expected: usize,
        /// The column's length.
        found: usize,
    },
}

impl fmt::Display for TableError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TableError::Io { path, source } => write!(f, "{}: {source}", path.display()),
            TableError::Empty { path } => write!(f, "{}: empty file (no header line)", path.display()),
            TableError::BadHeader { path, column, reason } => {
                write!(f, "{}: line 1: column {column:?}: {reason}", path.display())
            }
            TableError::RaggedRow {
                path,
                line,
                expected,
                found,
            } => {
                write!(
                    f,
                    "{}: line {line}: {found} fields, the header has {expected}",
                    path.display()
                )
            }
            TableError::Parse {
                path,
                line,
                column,
                text,
            } => {
                write!(
                    f,
                    "{}: line {line}, column {column}: {text:?} is not a number",
                    path.display()
                )
            }
            TableError::NonFinite { path, line, column } => {
                write!(
                    f,
                    "{}: line {line}, column {column}: value is not finite",
                    path.display()
                )
            }
            TableError::MissingColumn { column } => write!(f, "missing column {column}"),
            TableError::LengthMismatch {
                column,
                expected,
                found,
            } => {
                write!(f, "column {column} has {found} rows, the table has {expected}")
            }
        }
    }
}

impl std::error::Error for TableError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            TableError::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

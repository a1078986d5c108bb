//! Why a log cannot be trained on ([`LogError`]), and the fix a suspicious joint-angle column suggests.

use super::*;

/// Why a log cannot be trained on. Every variant names the file; row errors name the 1-based line (data row r is
/// on line r + 2) and the column.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum LogError {
    /// A column the set or the training needs is absent.
    MissingColumn {
        /// The file.
        path: PathBuf,
        /// The absent column.
        column: String,
        /// The columns the log has (after any map).
        available: Vec<String>,
    },
    /// The time column does not rise at this line.
    TimeNotIncreasing {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
    },
    /// The time step at this line is no whole number of median steps, within [`TIME_STEP_TOLERANCE`] of one step.
    NonUniformTime {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// The step found there (s).
        step_s: f64,
        /// The median step of the file (s).
        expected_step_s: f64,
    },
    /// The period asked to resample at ([`Resample::Period`]) lies outside [`SAMPLE_PERIOD_RANGE_S`].
    BadResamplePeriod {
        /// The file.
        path: PathBuf,
        /// The period asked for (s).
        period_s: f64,
    },
    /// The median sample period lies outside [`SAMPLE_PERIOD_RANGE_S`].
    ImplausibleSamplePeriod {
        /// The file.
        path: PathBuf,
        /// The median step of the time column (s).
        period_s: f64,
    },
    /// More than [`MAX_OUTSIDE_STOPS_FRACTION`] of the joint angles lie outside the hard stops.
    JointAngleOutsideStops {
        /// The file.
        path: PathBuf,
        /// Rows outside the stops.
        outside: usize,
        /// Data rows.
        rows: usize,
        /// Smallest joint angle in the file (rad, as read).
        min_rad: f64,
        /// Largest joint angle in the file (rad, as read).
        max_rad: f64,
        /// The conversion that would put most of the angles inside the stops, if one does.
        likely_fix: Option<AngleFix>,
    },
    /// A column training reads holds a value that is not a finite number (a table read with
    /// [`SignalTable::from_csv_text_checking`] holds NaN where a column nobody reads had no number).
    NonFinite {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// The column (the simulator's name, after any map).
        column: String,
    },
    /// A column the network reads (or the joint angle it learns) has one value, in f32, over all the rows kept: a
    /// disconnected sensor, or a joint that never moved; its normalisation range would be empty.
    ConstantColumn {
        /// The file.
        path: PathBuf,
        /// The column (the simulator's name, after any map).
        column: String,
        /// Its value.
        value: f64,
    },
    /// Too few rows are left to train on.
    TooFewRows {
        /// The file.
        path: PathBuf,
        /// Rows left after the exclusions.
        rows: usize,
        /// Data rows in the file.
        total: usize,
        /// Rows left out because the joint angle lay outside the hard stops.
        outside_stops: usize,
        /// Rows left out by a non-zero [`EXCLUDE_COLUMN`].
        flagged: usize,
    },
}

/// A conversion of a joint-angle column that [`LogError::JointAngleOutsideStops`] suggests.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct AngleFix {
    /// The values are degrees (`"unit": "deg"`).
    pub degrees: bool,
    /// Add this offset (rad) after the unit: π for an angle measured from upright, −π for one offset by a turn.
    pub offset_rad: f64,
    /// The fraction of rows the conversion puts inside the stops.
    pub inside_fraction: f64,
}

impl fmt::Display for AngleFix {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let what = match (self.degrees, self.offset_rad != 0.0) {
            (true, false) => "degrees?".to_string(),
            (false, true) => format!("an offset of {}π?", if self.offset_rad > 0.0 { "" } else { "−" }),
            _ => format!(
                "degrees and an offset of {}π?",
                if self.offset_rad > 0.0 { "" } else { "−" }
            ),
        };
        let mut entry = Vec::new();
        if self.degrees {
            entry.push("\"unit\": \"deg\"".to_string());
        }
        if self.offset_rad != 0.0 {
            entry.push(format!("\"offset\": {}", self.offset_rad));
        }
        write!(
            f,
            "{what} read so, {:.0} % of the rows lie inside: add `{}` to the `{JOINT_ANGLE_COLUMN}` entry of the \
             column map (`--map`)",
            100.0 * self.inside_fraction,
            entry.join(", ")
        )
    }
}

/// `hint` text for a missing column: how a `--map` entry supplies it, and the columns the log has.
pub(crate) fn missing_column_hint(column: &str, available: &[String]) -> String {
    const SHOWN: usize = 12;
    let mut names = available
        .iter()
        .take(SHOWN)
        .map(|n| format!("`{n}`"))
        .collect::<Vec<_>>()
        .join(", ");
    if available.len() > SHOWN {
        names.push_str(&format!(" and {} more", available.len() - SHOWN));
    }
    format!(
        "if the log has it under another name or unit, map it with `--map FILE.json`, e.g. \
         {{\"{column}\": {{\"column\": \"<the log's column>\", \"unit\": \"…\"}}}}; the log has {names}"
    )
}

impl fmt::Display for LogError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LogError::MissingColumn {
                path,
                column,
                available,
            } => write!(
                f,
                "{} has no column `{column}`, which training needs: {}",
                path.display(),
                missing_column_hint(column, available)
            ),
            LogError::TimeNotIncreasing { path, line } => write!(
                f,
                "{}: line {line}: column `{TIME_COLUMN}` does not increase",
                path.display()
            ),
            LogError::NonUniformTime {
                path,
                line,
                step_s,
                expected_step_s,
            } => write!(
                f,
                "{}: line {line}: column `{TIME_COLUMN}` steps by {step_s} s where the file's median step is \
                 {expected_step_s} s (a step must be a whole number of median steps, within {} % of one step; to \
                 interpolate an irregularly sampled log onto a uniform grid, give `--resample`)",
                path.display(),
                100.0 * TIME_STEP_TOLERANCE
            ),
            LogError::BadResamplePeriod { path, period_s } => {
                let (lo, hi) = SAMPLE_PERIOD_RANGE_S;
                write!(
                    f,
                    "{}: a resampling period of {period_s} s: give one from {} to {} ms (e.g. `--resample 1ms`)",
                    path.display(),
                    lo * 1e3,
                    hi * 1e3
                )
            }
            LogError::ImplausibleSamplePeriod { path, period_s } => {
                let (lo, hi) = SAMPLE_PERIOD_RANGE_S;
                let fix = if *period_s > hi {
                    "is the time column in ms? add `\"unit\": \"ms\"` to the `time_s` entry of the column map \
                     (`--map`)"
                } else {
                    "is the time column in µs? add `\"gain\": 1e-6` to the `time_s` entry of the column map \
                     (`--map`)"
                };
                write!(
                    f,
                    "{}: column `{TIME_COLUMN}` gives a sample period of {period_s} s (the median step), outside \
                     the plausible {} to {} ms: {fix}",
                    path.display(),
                    lo * 1e3,
                    hi * 1e3
                )
            }
            LogError::JointAngleOutsideStops {
                path,
                outside,
                rows,
                min_rad,
                max_rad,
                likely_fix,
            } => {
                let (lo, hi) = JOINT_ANGLE_BOUNDS_RAD;
                write!(
                    f,
                    "{}: column `{JOINT_ANGLE_COLUMN}`: {outside} of {rows} rows lie outside the hard stops \
                     [{lo:.4}, {hi:.4}] rad (the column spans {min_rad} to {max_rad}): ",
                    path.display()
                )?;
                match likely_fix {
                    Some(fix) => fix.fmt(f),
                    None => write!(
                        f,
                        "degrees? an offset of π? the joint angle must be in rad with π hanging straight down; \
                         set `unit` and `offset` of its entry in the column map (`--map`)"
                    ),
                }
            }
            LogError::NonFinite { path, line, column } => write!(
                f,
                "{}: line {line}: column `{column}` is not a finite number (training reads this column: fill or \
                 flag the row with `{EXCLUDE_COLUMN}`, or cut it)",
                path.display()
            ),
            LogError::ConstantColumn { path, column, value } => write!(
                f,
                "{}: column `{column}` is {value} in every row kept, so the network cannot learn from it (is the \
                 sensor connected? {})",
                path.display(),
                if column == JOINT_ANGLE_COLUMN {
                    "the babbling must move the joint across its range"
                } else {
                    "is the column map pointing at the right column?"
                }
            ),
            LogError::TooFewRows {
                path,
                rows,
                total,
                outside_stops,
                flagged,
            } => write!(
                f,
                "{}: {rows} of {total} rows left after the exclusions ({outside_stops} with the joint angle \
                 outside the hard stops, {flagged} flagged by a non-zero `{EXCLUDE_COLUMN}`); at least {MIN_ROWS} \
                 are needed",
                path.display()
            ),
        }
    }
}

impl std::error::Error for LogError {}

//! Training data from a recorded log: a CSV with the simulator's column names and units (`insideout simulate`
//! writes such files; a robot's logger can too), checked row by row before anything is trained.
//!
//! The log needs `time_s`, `joint_angle_rad` (the training target, from a temporary joint sensor or a motion-capture
//! rig) and every input column of the set; a rate it lacks is derived from its source column. The sample period is
//! the median step of the time column, which must rise and may jitter by up to [`TIME_STEP_TOLERANCE`] of that
//! period (a float32 time column, a logger's clock). A step of a whole number of periods is a gap: up to
//! [`MAX_INTERPOLATED_GAP`] missing samples are filled by linear interpolation of every column and counted (the
//! filled rows carry the derived rates across the gap, and are left out of the fit); a longer
//! gap splits the log into segments, and no derived rate (or input low-pass) runs across one. A step that is no
//! whole number of periods is an error, unless the log is resampled onto a uniform grid ([`Resample`]). A period outside
//! [`SAMPLE_PERIOD_RANGE_S`] or a joint angle mostly outside the hard stops is refused with what is probably wrong
//! (a time column in ms, an angle in degrees or measured from upright). Rows whose joint angle lies outside the hard
//! stops [π/2, 3π/2] (SPEC §1.1), and rows with a non-zero [`EXCLUDE_COLUMN`], are left out and counted.

use std::fmt;
use std::path::{Path, PathBuf};

use estimator::{SensorySet, Signal, JOINT_ANGLE_COLUMN};
use host_sim::signals::TIME_COLUMN;
use host_sim::SignalTable;

use crate::evaluate::JOINT_ANGLE_BOUNDS_RAD;

/// Optional column: a row with a non-zero value is left out of training (the user's own flag).
pub const EXCLUDE_COLUMN: &str = "exclude";

/// How far one time step may differ from the log's median step, relative to it, before it counts as a gap: 5 %
/// accepts ±2 % jitter of each timestamp and a float32 time column (its rounding at 1 000 s is 6e-5 s).
pub const TIME_STEP_TOLERANCE: f64 = 0.05;

/// The sample periods (s) a log may have: 0.1 ms to 100 ms. Outside it, the time column's unit is probably wrong.
pub const SAMPLE_PERIOD_RANGE_S: (f64, f64) = (1e-4, 0.1);

/// A log is refused when more than this fraction of its joint angles lie outside the hard stops: the angle is then
/// probably in another unit or from another zero, and the few rows left would train a useless network.
pub const MAX_OUTSIDE_STOPS_FRACTION: f64 = 0.5;

/// The most samples in a row a gap may miss and still be filled by linear interpolation (each missing sample
/// counted in [`LogData::interpolated`]); a gap missing more splits the log into segments. The samples a step of
/// the time column misses are round(step / period) − 1.
pub const MAX_INTERPOLATED_GAP: usize = 3;

/// The fewest rows a log must keep to be trained on (the 70/15/15 split needs some of each).
pub const MIN_ROWS: usize = 20;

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

/// The training columns of a log, after the exclusions.
#[derive(Debug, Clone, PartialEq)]
pub struct LogData {
    /// The set's input columns, in network-input order, kept rows only.
    pub inputs: Vec<Vec<f64>>,
    /// The joint angle (rad) of the kept rows.
    pub joint_angle_rad: Vec<f64>,
    /// Data rows in the file.
    pub rows: usize,
    /// Rows left out because the joint angle lay outside the hard stops.
    pub excluded_out_of_bounds: usize,
    /// Rows left out by a non-zero [`EXCLUDE_COLUMN`].
    pub excluded_flagged: usize,
    /// The sample period: the median step of the time column, or the resampling period (s).
    pub sample_period_s: f64,
    /// The time the rows cover: grid rows × sample period (s), each row standing for one period (the file's rows
    /// × the period for a log without gaps).
    pub duration_s: f64,
    /// The input columns the log lacked and that were derived (column names).
    pub derived: Vec<String>,
    /// Samples missing in short gaps (up to [`MAX_INTERPOLATED_GAP`] in a row) and filled by interpolation (for the
    /// derivation; the rows are left out of the fit, [`LogData::excluded_filled`]).
    pub interpolated: usize,
    /// Whether the log was resampled onto a uniform grid at `sample_period_s` ([`Resample`]).
    pub resampled: bool,
    /// The median step of the file's time column (s); `sample_period_s` unless resampled at another period.
    pub median_step_s: f64,
    /// The gaps longer than [`MAX_INTERPOLATED_GAP`] samples the log was split at.
    pub gaps: Vec<Gap>,
    /// The kept rows of each segment, in order (they sum to the rows kept): the rows of `inputs` and
    /// `joint_angle_rad` are the segments one after the other, and no filter may run from one into the next.
    pub segments: Vec<usize>,
    /// The segments left out as shorter than the rate derivation needs.
    pub dropped_segments: Vec<DroppedSegment>,
    /// Rows of the grid left out with those segments.
    pub excluded_short_segments: usize,
    /// Rows that fill a gap, left out of the fit: they carry the derived rates and the input low-pass across a
    /// short gap, but their joint angle is an interpolation, not a measurement (a 2 ms chord of the babbling's
    /// angle errs by more than the bio-inspired network does).
    pub excluded_filled: usize,
    /// Rows on the time grid (after filling or resampling, without the dropped segments), before the exclusions.
    pub grid_rows: usize,
}

fn missing(path: &Path, table: &SignalTable, column: &str) -> LogError {
    LogError::MissingColumn {
        path: path.to_path_buf(),
        column: column.to_string(),
        available: table.names().to_vec(),
    }
}

/// The column of `signal`, or, if the log lacks it, its derivation from its source column (recursively: an
/// acceleration from a derived velocity), segment by segment so that no rate runs across a gap (the filter starts
/// afresh in each segment, as at the start of the log); the names of derived columns are added to `derived`.
fn signal_column(
    path: &Path,
    table: &SignalTable,
    signal: Signal,
    dt_s: f64,
    segments: &[std::ops::Range<usize>],
    derived: &mut Vec<String>,
) -> Result<Vec<f64>, LogError> {
    if let Some(c) = table.column(signal.column_name()) {
        return Ok(c.to_vec());
    }
    let Some(source) = host_sim::derived_from(signal) else {
        return Err(missing(path, table, signal.column_name()));
    };
    let source_values = signal_column(path, table, source, dt_s, segments, derived)?;
    if !derived.iter().any(|d| d == signal.column_name()) {
        derived.push(signal.column_name().to_string());
    }
    let mut out = Vec::with_capacity(source_values.len());
    for r in segments {
        out.extend(host_sim::derived_rate(&source_values[r.clone()], dt_s));
    }
    Ok(out)
}

/// The median step of a time column (s), checked: the column must rise and the median must lie in
/// [`SAMPLE_PERIOD_RANGE_S`]. Returns it with the steps.
fn median_step(path: &Path, time_s: &[f64]) -> Result<(f64, Vec<f64>), LogError> {
    if time_s.len() < 2 {
        return Err(LogError::TooFewRows {
            path: path.to_path_buf(),
            rows: time_s.len(),
            total: time_s.len(),
            outside_stops: 0,
            flagged: 0,
        });
    }
    let mut steps: Vec<f64> = Vec::with_capacity(time_s.len() - 1);
    for r in 1..time_s.len() {
        let step = time_s[r] - time_s[r - 1];
        if step <= 0.0 {
            return Err(LogError::TimeNotIncreasing {
                path: path.to_path_buf(),
                line: r + 2,
            });
        }
        steps.push(step);
    }
    let mut sorted = steps.clone();
    sorted.sort_unstable_by(f64::total_cmp);
    let period = sorted[sorted.len() / 2];
    let (lo, hi) = SAMPLE_PERIOD_RANGE_S;
    if !(lo..=hi).contains(&period) {
        return Err(LogError::ImplausibleSamplePeriod {
            path: path.to_path_buf(),
            period_s: period,
        });
    }
    Ok((period, steps))
}

/// The samples a time step of `step_s` misses at a sample period of `period_s`: round(step / period) − 1.
fn missed_samples(step_s: f64, period_s: f64) -> usize {
    ((step_s / period_s).round() as usize).saturating_sub(1)
}

/// Whether a step of `step_s` is a whole number of periods, within [`TIME_STEP_TOLERANCE`] of one period (a
/// timestamp's jitter does not grow with the gap before it).
fn whole_periods(step_s: f64, period_s: f64) -> bool {
    let n = (step_s / period_s).round().max(1.0);
    (step_s - n * period_s).abs() <= TIME_STEP_TOLERANCE * period_s
}

/// The sample period of a time column (s): its median step, checked. The column must rise; every step must lie
/// within [`TIME_STEP_TOLERANCE`] of a whole number of median steps (one, or more across a gap of missing samples,
/// which [`LogData::from_table_with`] fills or splits at); the median must lie in [`SAMPLE_PERIOD_RANGE_S`]. A log
/// whose steps do not fit can be read with [`Resample`]. `path` only names the file in errors.
pub fn sample_period(path: &Path, time_s: &[f64]) -> Result<f64, LogError> {
    let (period, steps) = median_step(path, time_s)?;
    if let Some(k) = steps.iter().position(|&step| !whole_periods(step, period)) {
        return Err(LogError::NonUniformTime {
            path: path.to_path_buf(),
            line: k + 3,
            step_s: steps[k],
            expected_step_s: period,
        });
    }
    Ok(period)
}

/// Resampling of a log onto a uniform time grid (`--resample [PERIOD]`): every column is linearly interpolated at
/// the grid's times, segment by segment (a gap longer than [`MAX_INTERPOLATED_GAP`] samples still splits the log).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Resample {
    /// At the log's median step.
    MedianPeriod,
    /// At this period (s).
    Period(f64),
}

/// How a log is read ([`LogData::from_table_with`], [`with_derived_inputs`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LogOptions {
    /// Resample onto a uniform grid (`None`: the rows as logged, short gaps filled).
    pub resample: Option<Resample>,
}

/// A gap of the time column longer than [`MAX_INTERPOLATED_GAP`] samples, where the log is split.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Gap {
    /// The 1-based line of the file's first row after the gap.
    pub line: usize,
    /// The time step across the gap (s).
    pub step_s: f64,
    /// The samples it misses (round(step / median step) − 1).
    pub missed: usize,
}

/// A segment left out because it is shorter than the rate derivation needs ([`LogData::dropped_segments`]).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DroppedSegment {
    /// The 1-based line of its first row in the file.
    pub line: usize,
    /// Its rows (on the grid).
    pub rows: usize,
    /// The rows the derivation needs.
    pub needed: usize,
}

/// The time grid a log is read on: the rows as logged with short gaps filled, or a uniform grid, in segments.
#[derive(Debug, Clone, PartialEq)]
pub struct TimeGrid {
    /// The sample period the rows are taken at (s): the median step, or the resampling period.
    pub period_s: f64,
    /// The median step of the file's time column (s).
    pub median_step_s: f64,
    /// Whether the log was resampled ([`Resample`]).
    pub resampled: bool,
    /// Samples missing in gaps of up to [`MAX_INTERPOLATED_GAP`] samples, filled by interpolation.
    pub interpolated: usize,
    /// The gaps the log is split at.
    pub gaps: Vec<Gap>,
    /// The rows of each segment in the gridded table (contiguous, covering it).
    pub segments: Vec<std::ops::Range<usize>>,
    /// The 1-based file line of each segment's first row.
    pub segment_lines: Vec<usize>,
    /// For each row of the gridded table, whether it fills a gap (made up by interpolation where the file has no
    /// sample); empty when none does.
    pub filled: Vec<bool>,
}

/// `table` on its time grid: short gaps filled (or every column resampled at a uniform period) and the segments
/// between the long gaps. A log without gaps read without resampling is returned as it is. Every column is
/// interpolated linearly between its two neighbouring rows (a NaN in a column nobody reads stays NaN; an
/// [`EXCLUDE_COLUMN`] flag is non-zero, so left out, wherever a flagged row is a neighbour).
pub fn time_grid(
    path: &Path,
    table: &SignalTable,
    resample: Option<Resample>,
) -> Result<(SignalTable, TimeGrid), LogError> {
    let time_s = table
        .column(TIME_COLUMN)
        .ok_or_else(|| missing(path, table, TIME_COLUMN))?;
    if let Some(r) = time_s.iter().position(|t| !t.is_finite()) {
        return Err(LogError::NonFinite {
            path: path.to_path_buf(),
            line: r + 2,
            column: TIME_COLUMN.to_string(),
        });
    }
    let (median, steps) = median_step(path, time_s)?;
    let period = match resample {
        None | Some(Resample::MedianPeriod) => median,
        Some(Resample::Period(p)) => {
            let (lo, hi) = SAMPLE_PERIOD_RANGE_S;
            if !(lo..=hi).contains(&p) {
                return Err(LogError::BadResamplePeriod {
                    path: path.to_path_buf(),
                    period_s: p,
                });
            }
            p
        }
    };
    // Split at the long gaps; count (and, without resampling, check) the short ones.
    let mut interpolated = 0;
    let mut gaps = Vec::new();
    let mut bounds = vec![0_usize]; // first file row of each segment
    for (k, &step) in steps.iter().enumerate() {
        let missed = missed_samples(step, median);
        if missed > MAX_INTERPOLATED_GAP {
            gaps.push(Gap {
                line: k + 3,
                step_s: step,
                missed,
            });
            bounds.push(k + 1);
        } else if resample.is_none() && !whole_periods(step, median) {
            return Err(LogError::NonUniformTime {
                path: path.to_path_buf(),
                line: k + 3,
                step_s: step,
                expected_step_s: median,
            });
        } else {
            interpolated += missed;
        }
    }
    bounds.push(time_s.len());
    let segment_lines: Vec<usize> = bounds[..bounds.len() - 1].iter().map(|r| r + 2).collect();
    if resample.is_none() && interpolated == 0 && gaps.is_empty() {
        let grid = TimeGrid {
            period_s: period,
            median_step_s: median,
            resampled: false,
            interpolated,
            gaps,
            segments: std::iter::once(0..table.len()).collect(),
            segment_lines,
            filled: Vec::new(),
        };
        return Ok((table.clone(), grid));
    }
    // Each output row: (file row i, weight w towards row i + 1, time).
    let mut at: Vec<(usize, f64, f64)> = Vec::with_capacity(table.len() + interpolated);
    let mut filled: Vec<bool> = Vec::with_capacity(table.len() + interpolated);
    let mut segments = Vec::with_capacity(bounds.len() - 1);
    for pair in bounds.windows(2) {
        let (first, last) = (pair[0], pair[1] - 1);
        let start = at.len();
        if resample.is_some() {
            let mut i = first;
            let end = time_s[last] + 1e-9 * period;
            for j in 0.. {
                let t = time_s[first] + j as f64 * period;
                if t > end {
                    break;
                }
                while i < last && time_s[i + 1] <= t {
                    i += 1;
                }
                let w = if i == last {
                    0.0
                } else {
                    (t - time_s[i]) / (time_s[i + 1] - time_s[i])
                };
                at.push((i, w, t));
                filled.push(w != 0.0 && missed_samples(time_s[i + 1] - time_s[i], median) > 0);
            }
        } else {
            for i in first..=last {
                at.push((i, 0.0, time_s[i]));
                filled.push(false);
                if i < last {
                    let step = time_s[i + 1] - time_s[i];
                    let missed = missed_samples(step, median);
                    for j in 1..=missed {
                        let w = j as f64 / (missed + 1) as f64;
                        at.push((i, w, time_s[i] + w * step));
                        filled.push(true);
                    }
                }
            }
        }
        segments.push(start..at.len());
    }
    let columns = table
        .names()
        .iter()
        .map(|name| {
            let v = table.column(name).unwrap_or_default();
            let values = if name == TIME_COLUMN {
                at.iter().map(|&(_, _, t)| t).collect()
            } else {
                at.iter()
                    .map(|&(i, w, _)| {
                        if w == 0.0 {
                            v[i]
                        } else {
                            v[i] + w * (v[i + 1] - v[i])
                        }
                    })
                    .collect()
            };
            (name.clone(), values)
        })
        .collect();
    let gridded = SignalTable::from_columns(columns).expect("the table's own names, columns of one length");
    let grid = TimeGrid {
        period_s: period,
        median_step_s: median,
        resampled: resample.is_some(),
        interpolated,
        gaps,
        segments,
        segment_lines,
        filled,
    };
    Ok((gridded, grid))
}

/// The derivation steps from the log's columns to `signal` (0 when the log has it; a velocity from an angle is 1,
/// an acceleration from an angle 2), or `None` when it cannot be derived.
fn derivation_depth(table: &SignalTable, signal: Signal) -> Option<usize> {
    if table.column(signal.column_name()).is_some() {
        return Some(0);
    }
    host_sim::derived_from(signal).and_then(|s| derivation_depth(table, s).map(|d| d + 1))
}

/// The fewest rows a segment needs for the set's derived rates: the estimator's rate filter reads a sample and the
/// two before it, so 3 rows per derivation step in a chain (2·depth + 1); 1 when nothing is derived.
fn rows_needed(table: &SignalTable, set: SensorySet) -> usize {
    let depth = set
        .signals()
        .iter()
        .filter_map(|&s| derivation_depth(table, s))
        .max()
        .unwrap_or(0);
    2 * depth + 1
}

/// Checks that the columns of the file that `set` reads are finite numbers, before any row is interpolated (so an
/// error names the file's line): time, joint angle, [`EXCLUDE_COLUMN`], and each input or the column it is
/// derived from.
fn check_finite(path: &Path, set: SensorySet, table: &SignalTable) -> Result<(), LogError> {
    let mut names: Vec<&str> = vec![TIME_COLUMN, JOINT_ANGLE_COLUMN, EXCLUDE_COLUMN];
    for &signal in set.signals() {
        let mut next = Some(signal);
        while let Some(s) = next {
            if table.column(s.column_name()).is_some() {
                names.push(s.column_name());
                break;
            }
            next = host_sim::derived_from(s);
        }
    }
    for name in names {
        if let Some(values) = table.column(name) {
            if let Some(r) = values.iter().position(|v| !v.is_finite()) {
                return Err(LogError::NonFinite {
                    path: path.to_path_buf(),
                    line: r + 2,
                    column: name.to_string(),
                });
            }
        }
    }
    Ok(())
}

/// `grid` and its table without the segments shorter than `needed` rows, and those left out.
fn drop_short_segments(
    table: SignalTable,
    mut grid: TimeGrid,
    needed: usize,
) -> (SignalTable, TimeGrid, Vec<DroppedSegment>) {
    let dropped: Vec<DroppedSegment> = grid
        .segments
        .iter()
        .zip(&grid.segment_lines)
        .filter(|(r, _)| r.len() < needed)
        .map(|(r, &line)| DroppedSegment {
            line,
            rows: r.len(),
            needed,
        })
        .collect();
    if dropped.is_empty() {
        return (table, grid, dropped);
    }
    let keep: Vec<bool> = grid
        .segments
        .iter()
        .flat_map(|r| std::iter::repeat_n(r.len() >= needed, r.len()))
        .collect();
    let columns = table
        .names()
        .iter()
        .map(|name| {
            let v = table.column(name).unwrap_or_default();
            let kept = v
                .iter()
                .zip(&keep)
                .filter_map(|(&x, &k)| k.then_some(x))
                .collect();
            (name.clone(), kept)
        })
        .collect();
    let (mut segments, mut lines, mut start) = (Vec::new(), Vec::new(), 0);
    for (r, &line) in grid.segments.iter().zip(&grid.segment_lines) {
        if r.len() >= needed {
            segments.push(start..start + r.len());
            lines.push(line);
            start += r.len();
        }
    }
    grid.segments = segments;
    grid.segment_lines = lines;
    if !grid.filled.is_empty() {
        grid.filled = grid
            .filled
            .iter()
            .zip(&keep)
            .filter_map(|(&f, &k)| k.then_some(f))
            .collect();
    }
    let table = SignalTable::from_columns(columns).expect("the table's own names, columns of one length");
    (table, grid, dropped)
}

/// The fraction of `angle` inside the hard stops after `convert`.
fn inside_fraction(angle: &[f64], convert: impl Fn(f64) -> f64) -> f64 {
    let (lo, hi) = JOINT_ANGLE_BOUNDS_RAD;
    let inside = angle.iter().filter(|&&x| (lo..=hi).contains(&convert(x))).count();
    inside as f64 / angle.len().max(1) as f64
}

/// The conversion (degrees, ±π) that puts the most of `angle` inside the hard stops, if it puts most inside.
fn likely_angle_fix(angle: &[f64]) -> Option<AngleFix> {
    let pi = std::f64::consts::PI;
    let mut best: Option<AngleFix> = None;
    for degrees in [false, true] {
        for offset_rad in [0.0, pi, -pi] {
            if !degrees && offset_rad == 0.0 {
                continue;
            }
            let scale = if degrees { pi / 180.0 } else { 1.0 };
            let inside_fraction = inside_fraction(angle, |x| x * scale + offset_rad);
            if inside_fraction > 1.0 - MAX_OUTSIDE_STOPS_FRACTION
                && best.is_none_or(|b| inside_fraction > b.inside_fraction)
            {
                best = Some(AngleFix {
                    degrees,
                    offset_rad,
                    inside_fraction,
                });
            }
        }
    }
    best
}

/// The columns of a log that training or evaluating `set` reads, in the log's own names (through `map`, if one is
/// given): time, joint angle, [`EXCLUDE_COLUMN`], the set's inputs and the columns their rates are derived from
/// (a map entry for another column only needs its column to exist). Read the log with [`SignalTable::from_csv_text_checking`] checking only these,
/// so a NaN or an empty cell in a column nobody reads does not block training.
pub fn columns_read(set: SensorySet, map: Option<&ColumnMap>) -> Vec<String> {
    let mut names: Vec<&str> = vec![TIME_COLUMN, JOINT_ANGLE_COLUMN, EXCLUDE_COLUMN];
    for &signal in set.signals() {
        let mut next = Some(signal);
        while let Some(s) = next {
            names.push(s.column_name());
            next = host_sim::derived_from(s);
        }
    }
    let mut read: Vec<String> = names
        .iter()
        .map(|&name| match map.and_then(|m| m.columns.get(name)) {
            Some(source) => source.column.clone(),
            None => name.to_string(),
        })
        .collect();
    read.sort();
    read.dedup();
    read
}

/// A log made ready for `evaluate --data` ([`with_derived_inputs`]).
#[derive(Debug, Clone, PartialEq)]
pub struct EvalLog {
    /// The table on its time grid, with the derived input columns added and short segments left out.
    pub table: SignalTable,
    /// The input columns derived (names).
    pub derived: Vec<String>,
    /// The time grid (its segments index `table`; evaluate each on its own, the input low-pass restarting).
    pub grid: TimeGrid,
    /// The segments left out as too short for the derivation.
    pub dropped_segments: Vec<DroppedSegment>,
}

/// The table with the set's input columns it lacks derived as [`LogData::from_table_with`] derives them (for
/// `evaluate --data`, so a model trained on a log can be scored on a log like it), on the same time grid (short
/// gaps filled, segments at the long ones, resampled as `options` say) with the same short segments left out. A
/// time column, when present, is checked as for training ([`time_grid`]); a derivation needs it.
pub fn with_derived_inputs(
    path: &Path,
    set: SensorySet,
    table: &SignalTable,
    options: &LogOptions,
) -> Result<EvalLog, LogError> {
    let (table, grid, dropped_segments) = if table.column(TIME_COLUMN).is_some() {
        check_finite(path, set, table)?;
        let (gridded, grid) = time_grid(path, table, options.resample)?;
        let needed = rows_needed(&gridded, set);
        drop_short_segments(gridded, grid, needed)
    } else {
        let grid = TimeGrid {
            period_s: f64::NAN,
            median_step_s: f64::NAN,
            resampled: false,
            interpolated: 0,
            gaps: Vec::new(),
            segments: std::iter::once(0..table.len()).collect(),
            segment_lines: vec![2],
            filled: Vec::new(),
        };
        (table.clone(), grid, Vec::new())
    };
    let has_time = table.column(TIME_COLUMN).is_some();
    let mut out = table.clone();
    let mut derived = Vec::new();
    for &signal in set.signals() {
        if table.column(signal.column_name()).is_some() {
            continue;
        }
        if !has_time {
            // A rate cannot be derived without the time column: name the one the derivation needs.
            return Err(match host_sim::derived_from(signal) {
                Some(_) => missing(path, &table, TIME_COLUMN),
                None => missing(path, &table, signal.column_name()),
            });
        }
        let values = signal_column(path, &table, signal, grid.period_s, &grid.segments, &mut derived)?;
        out.push_column(signal.column_name(), values)
            .expect("a column the table lacks, of its length");
    }
    Ok(EvalLog {
        table: out,
        derived,
        grid,
        dropped_segments,
    })
}

impl LogData {
    /// The columns `set` trains on, from a table read from `path` (the path only names the file in errors), the
    /// rows as logged ([`LogOptions::default`]).
    pub fn from_table(path: &Path, set: SensorySet, table: &SignalTable) -> Result<LogData, LogError> {
        Self::from_table_with(path, set, table, &LogOptions::default())
    }

    /// As [`from_table`](Self::from_table), read as `options` say (resampled onto a uniform grid).
    pub fn from_table_with(
        path: &Path,
        set: SensorySet,
        table: &SignalTable,
        options: &LogOptions,
    ) -> Result<LogData, LogError> {
        let column = |name: &str| table.column(name).ok_or_else(|| missing(path, table, name));
        column(TIME_COLUMN)?;
        let angle = column(JOINT_ANGLE_COLUMN)?;
        let rows = table.len();
        check_finite(path, set, table)?;
        let (gridded, grid) = time_grid(path, table, options.resample)?;
        let (lo, hi) = JOINT_ANGLE_BOUNDS_RAD;
        let outside = angle.iter().filter(|x| !(lo..=hi).contains(*x)).count();
        if outside as f64 > MAX_OUTSIDE_STOPS_FRACTION * rows as f64 {
            return Err(LogError::JointAngleOutsideStops {
                path: path.to_path_buf(),
                outside,
                rows,
                min_rad: angle.iter().copied().fold(f64::INFINITY, f64::min),
                max_rad: angle.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                likely_fix: likely_angle_fix(angle),
            });
        }
        let needed = rows_needed(&gridded, set);
        let (table, grid, dropped_segments) = drop_short_segments(gridded, grid, needed);
        let excluded_short_segments = dropped_segments.iter().map(|d| d.rows).sum();
        let table = &table;
        let angle = table.column(JOINT_ANGLE_COLUMN).unwrap_or_default();
        let flags = table.column(EXCLUDE_COLUMN);
        let grid_rows = table.len();
        let period = grid.period_s;
        // The set's inputs: the log's columns, or a rate the log lacks derived from its source column (motor
        // velocity from angle, acceleration from velocity, tension rate from tension) by the estimator's filter, on
        // each segment's whole column before any row is left out.
        let mut derived: Vec<String> = Vec::new();
        let mut inputs: Vec<Vec<f64>> = Vec::with_capacity(set.input_count());
        for &signal in set.signals() {
            let column = signal_column(path, table, signal, period, &grid.segments, &mut derived)?;
            if let Some(r) = column.iter().position(|v| !v.is_finite()) {
                return Err(LogError::NonFinite {
                    path: path.to_path_buf(),
                    line: r + 2,
                    column: signal.column_name().to_string(),
                });
            }
            inputs.push(column);
        }
        let (mut excluded_out_of_bounds, mut excluded_flagged, mut excluded_filled) = (0, 0, 0);
        let keep: Vec<bool> = (0..grid_rows)
            .map(|r| {
                if grid.filled.get(r).copied().unwrap_or(false) {
                    excluded_filled += 1;
                    false
                } else if flags.is_some_and(|f| f[r] != 0.0) {
                    excluded_flagged += 1;
                    false
                } else if !(lo..=hi).contains(&angle[r]) {
                    excluded_out_of_bounds += 1;
                    false
                } else {
                    true
                }
            })
            .collect();
        let kept = |values: &[f64]| -> Vec<f64> {
            values
                .iter()
                .zip(&keep)
                .filter_map(|(&v, &k)| k.then_some(v))
                .collect()
        };
        let joint_angle_rad = kept(angle);
        if joint_angle_rad.len() < MIN_ROWS {
            return Err(LogError::TooFewRows {
                path: path.to_path_buf(),
                rows: joint_angle_rad.len(),
                total: rows,
                outside_stops: excluded_out_of_bounds,
                flagged: excluded_flagged,
            });
        }
        let inputs: Vec<Vec<f64>> = inputs.iter().map(|c| kept(c)).collect();
        // The blob normalises in f32: a range that is empty there is refused here, naming the column.
        let constant = |name: &str, values: &[f64]| {
            let min = values.iter().copied().fold(f64::INFINITY, f64::min);
            let max = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            if (max as f32) > (min as f32) {
                Ok(())
            } else {
                Err(LogError::ConstantColumn {
                    path: path.to_path_buf(),
                    column: name.to_string(),
                    value: min,
                })
            }
        };
        constant(JOINT_ANGLE_COLUMN, &joint_angle_rad)?;
        for (signal, values) in set.signals().iter().zip(&inputs) {
            constant(signal.column_name(), values)?;
        }
        let segments: Vec<usize> = grid
            .segments
            .iter()
            .map(|r| keep[r.clone()].iter().filter(|&&k| k).count())
            .filter(|&n| n > 0)
            .collect();
        Ok(LogData {
            inputs,
            derived,
            joint_angle_rad,
            rows,
            excluded_out_of_bounds,
            excluded_flagged,
            sample_period_s: period,
            duration_s: grid_rows as f64 * period,
            interpolated: grid.interpolated,
            resampled: grid.resampled,
            median_step_s: grid.median_step_s,
            gaps: grid.gaps,
            segments,
            dropped_segments,
            excluded_short_segments,
            excluded_filled,
            grid_rows,
        })
    }
}

/// How one signal is read from a user's log column: physical value = raw × factor + `offset`, the factor given by at
/// most one of `unit`, `counts_per_rev` or `gain` (1 without any).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColumnSource {
    /// The column's name in the user's CSV header.
    pub column: String,
    /// A named unit converted to the signal's SI unit: `deg` → rad, `rpm` → rad/s, `deg_per_s` → rad/s, `ms` → s,
    /// `kN` → N, or the SI unit itself (`rad`, `rad_per_s`, `s`, `N`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unit: Option<String>,
    /// Encoder counts per revolution: raw counts → rad (or counts/s → rad/s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub counts_per_rev: Option<f64>,
    /// A plain factor, e.g. a load cell's N per ADC count.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gain: Option<f64>,
    /// Added after the factor, in the signal's unit (e.g. a load cell's zero offset in N, or π for a joint angle
    /// measured from upright).
    #[serde(default)]
    pub offset: f64,
}

/// What a `unit` names, as a factor to the SI unit.
fn unit_factor(unit: &str) -> Option<f64> {
    Some(match unit {
        "rad" | "rad_per_s" | "s" | "N" | "n" => 1.0,
        "deg" | "deg_per_s" => std::f64::consts::PI / 180.0,
        "rpm" => 2.0 * std::f64::consts::PI / 60.0,
        "ms" => 1e-3,
        "kN" => 1e3,
        _ => return None,
    })
}

/// A map from the simulator's column names (`time_s`, `joint_angle_rad`, the twelve signal columns such as
/// `motor1_angle_rad`, and `exclude`) to the user's columns and their unit conversions. Read from JSON by the
/// command line (`--map FILE.json`): `{"time_s": {"column": "t", "unit": "ms"}, "motor1_angle_rad": {"column":
/// "enc1", "counts_per_rev": 4096}, …}`. Columns the map does not name are taken as they are.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(transparent)]
pub struct ColumnMap {
    /// Simulator column name → its source.
    pub columns: std::collections::BTreeMap<String, ColumnSource>,
}

/// Why a column map cannot be read or applied. Every variant names the map file.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum MapError {
    /// The map file cannot be read or is no column map (JSON, or TOML for a `.toml` file).
    Unreadable {
        /// The map file.
        map: PathBuf,
        /// What is wrong (the I/O or parse error).
        reason: String,
    },
    /// A key is no simulator column.
    UnknownSignal {
        /// The map file.
        map: PathBuf,
        /// The key.
        key: String,
    },
    /// An entry gives more than one of `unit`, `counts_per_rev`, `gain`, or a value that is not usable.
    BadConversion {
        /// The map file.
        map: PathBuf,
        /// The entry's key.
        key: String,
        /// What is wrong.
        reason: String,
    },
    /// The log has no column the map names.
    MissingColumn {
        /// The map file.
        map: PathBuf,
        /// The log file.
        log: PathBuf,
        /// The entry's key.
        key: String,
        /// The column the map names.
        column: String,
    },
}

impl fmt::Display for MapError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MapError::Unreadable { map, reason } => write!(f, "{}: {reason}", map.display()),
            MapError::UnknownSignal { map, key } => write!(
                f,
                "{}: `{key}` is no signal; map the simulator's columns: {}, {}, {}, {EXCLUDE_COLUMN}",
                map.display(),
                TIME_COLUMN,
                JOINT_ANGLE_COLUMN,
                Signal::ALL.map(|s| s.column_name()).join(", ")
            ),
            MapError::BadConversion { map, key, reason } => write!(f, "{}: `{key}`: {reason}", map.display()),
            MapError::MissingColumn {
                map,
                log,
                key,
                column,
            } => write!(
                f,
                "{}: `{key}` is read from column `{column}`, which {} does not have",
                map.display(),
                log.display()
            ),
        }
    }
}

impl std::error::Error for MapError {}

impl ColumnMap {
    /// Reads a map file: TOML when its name ends in `.toml` (a table per signal: `[motor1_angle_rad]` with
    /// `column = "enc1"`, `counts_per_rev = 4096`), JSON otherwise (`{"motor1_angle_rad": {"column": "enc1", …}}`).
    pub fn read(path: &Path) -> Result<ColumnMap, MapError> {
        let unreadable = |reason: String| MapError::Unreadable {
            map: path.to_path_buf(),
            reason,
        };
        let text = std::fs::read_to_string(path).map_err(|e| unreadable(format!("cannot read it ({e})")))?;
        let is_toml = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("toml"));
        let parsed = if is_toml {
            toml::from_str(&text).map_err(|e| e.to_string())
        } else {
            serde_json::from_str(&text).map_err(|e| e.to_string())
        };
        parsed.map_err(|e| {
            unreadable(format!(
                "not a column map ({}: {}); see `insideout train --help`",
                if is_toml { "TOML" } else { "JSON" },
                e.trim_end()
            ))
        })
    }

    /// The factor of one entry, checked.
    fn factor(&self, map: &Path, key: &str, source: &ColumnSource) -> Result<f64, MapError> {
        let bad = |reason: String| MapError::BadConversion {
            map: map.to_path_buf(),
            key: key.to_string(),
            reason,
        };
        let given = [
            source.unit.is_some(),
            source.counts_per_rev.is_some(),
            source.gain.is_some(),
        ];
        if given.iter().filter(|&&g| g).count() > 1 {
            return Err(bad(
                "give at most one of unit, counts_per_rev and gain".to_string()
            ));
        }
        if !source.offset.is_finite() {
            return Err(bad(format!("offset {} is not a finite number", source.offset)));
        }
        let factor = match (&source.unit, source.counts_per_rev, source.gain) {
            (Some(unit), _, _) => unit_factor(unit).ok_or_else(|| {
                bad(format!(
                    "unknown unit {unit:?} (rad, deg, rad_per_s, deg_per_s, rpm, s, ms, N, kN)"
                ))
            })?,
            (_, Some(cpr), _) if cpr.is_finite() && cpr > 0.0 => 2.0 * std::f64::consts::PI / cpr,
            (_, Some(cpr), _) => return Err(bad(format!("counts_per_rev {cpr} must be positive"))),
            (_, _, Some(gain)) if gain.is_finite() && gain != 0.0 => gain,
            (_, _, Some(gain)) => return Err(bad(format!("gain {gain} must be finite and non-zero"))),
            _ => 1.0,
        };
        Ok(factor)
    }

    /// The log `table` (read from `log`) with the mapped columns converted and renamed to the simulator's names;
    /// `map` only names the map file in errors. Unmapped columns are kept as they are, unless a mapped signal
    /// takes their name.
    pub fn apply(&self, map: &Path, log: &Path, table: &SignalTable) -> Result<SignalTable, MapError> {
        let known = |key: &str| {
            key == TIME_COLUMN
                || key == JOINT_ANGLE_COLUMN
                || key == EXCLUDE_COLUMN
                || Signal::ALL.iter().any(|s| s.column_name() == key)
        };
        let mut columns: Vec<(String, Vec<f64>)> = Vec::new();
        for (key, source) in &self.columns {
            if !known(key) {
                return Err(MapError::UnknownSignal {
                    map: map.to_path_buf(),
                    key: key.clone(),
                });
            }
            let factor = self.factor(map, key, source)?;
            let raw = table
                .column(&source.column)
                .ok_or_else(|| MapError::MissingColumn {
                    map: map.to_path_buf(),
                    log: log.to_path_buf(),
                    key: key.clone(),
                    column: source.column.clone(),
                })?;
            columns.push((
                key.clone(),
                raw.iter().map(|&v| v * factor + source.offset).collect(),
            ));
        }
        for name in table.names() {
            let taken = self.columns.contains_key(name);
            let used_as_source = self.columns.values().any(|s| &s.column == name);
            if !taken && !used_as_source {
                columns.push((name.clone(), table.column(name).unwrap_or_default().to_vec()));
            }
        }
        SignalTable::from_columns(columns).map_err(|e| MapError::BadConversion {
            map: map.to_path_buf(),
            key: String::new(),
            reason: e.to_string(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(time: Vec<f64>, angle: Vec<f64>, exclude: Option<Vec<f64>>) -> SignalTable {
        let n = time.len();
        let mut columns = vec![
            (TIME_COLUMN.to_string(), time),
            (JOINT_ANGLE_COLUMN.to_string(), angle),
        ];
        for s in SensorySet::MotorPosVel.signals() {
            columns.push((s.column_name().to_string(), (0..n).map(|k| k as f64).collect()));
        }
        if let Some(e) = exclude {
            columns.push((EXCLUDE_COLUMN.to_string(), e));
        }
        SignalTable::from_columns(columns).unwrap()
    }

    fn ms(n: usize) -> Vec<f64> {
        (0..n).map(|k| k as f64 * 1e-3).collect()
    }

    #[test]
    fn rows_outside_the_stops_and_flagged_rows_are_left_out_and_counted() {
        let mut angle = sweep(40);
        angle[3] = 1.0;
        angle[7] = 5.0;
        let mut exclude = vec![0.0; 40];
        exclude[10] = 1.0;
        let t = table(ms(40), angle, Some(exclude));
        let log = LogData::from_table(Path::new("log.csv"), SensorySet::MotorPosVel, &t).unwrap();
        assert_eq!(
            (log.rows, log.excluded_out_of_bounds, log.excluded_flagged),
            (40, 2, 1)
        );
        assert_eq!(log.joint_angle_rad.len(), 37);
        assert_eq!(log.inputs.len(), 4);
        assert_eq!(log.inputs[0][3], 4.0, "row 3 was dropped");
        assert!((log.sample_period_s - 1e-3).abs() < 1e-15);
        assert!(
            (log.duration_s - 0.040).abs() < 1e-12,
            "40 rows of 1 ms: {}",
            log.duration_s
        );
    }

    #[test]
    fn rates_the_log_lacks_are_derived_by_the_estimators_filter() {
        let n = 40;
        let angle: Vec<f64> = (0..n).map(|k| 0.3 * (k as f64 * 1e-3).powi(2)).collect();
        let t = SignalTable::from_columns(vec![
            (TIME_COLUMN.to_string(), ms(n)),
            (JOINT_ANGLE_COLUMN.to_string(), sweep(n)),
            ("motor1_angle_rad".to_string(), angle.clone()),
            ("motor2_angle_rad".to_string(), angle.clone()),
            (
                "motor2_velocity_rad_per_s".to_string(),
                (0..n).map(|k| 7.0 + k as f64).collect(),
            ),
        ])
        .unwrap();
        let log = LogData::from_table(Path::new("log.csv"), SensorySet::MotorPosVel, &t).unwrap();
        assert_eq!(log.derived, vec!["motor1_velocity_rad_per_s".to_string()]);
        assert_eq!(log.inputs[1], host_sim::derived_rate(&angle, 1e-3));
        assert_eq!(
            log.inputs[3],
            (0..n).map(|k| 7.0 + k as f64).collect::<Vec<_>>(),
            "a column the log has is used as it is"
        );
        let v = log.inputs[1][n - 1];
        assert!((v - 0.6 * 40e-3).abs() < 1e-3, "d/dt 0.3 t² = 0.6 t: {v}");
        // An acceleration comes from the derived velocity; a tension cannot be derived.
        let all_motor = LogData::from_table(Path::new("log.csv"), SensorySet::AllMotor, &t).unwrap();
        assert_eq!(all_motor.derived.len(), 3, "{:?}", all_motor.derived);
        let err = LogData::from_table(Path::new("log.csv"), SensorySet::BioInspired, &t).unwrap_err();
        assert!(err.to_string().contains("tendon1_tension_n"), "{err}");
    }

    #[test]
    fn bad_time_columns_name_the_line() {
        let pi = vec![std::f64::consts::PI; 40];
        let mut time = ms(40);
        time[5] = time[4];
        let err = LogData::from_table(
            Path::new("a.csv"),
            SensorySet::MotorPosVel,
            &table(time, pi.clone(), None),
        )
        .unwrap_err();
        assert_eq!(
            err,
            LogError::TimeNotIncreasing {
                path: "a.csv".into(),
                line: 7
            }
        );
        let mut time = ms(40);
        for t in &mut time[20..] {
            *t += 0.5e-3;
        }
        let err = LogData::from_table(
            Path::new("a.csv"),
            SensorySet::MotorPosVel,
            &table(time, pi.clone(), None),
        )
        .unwrap_err();
        assert!(matches!(err, LogError::NonUniformTime { line: 22, .. }), "{err}");
        assert!(err.to_string().contains("a.csv: line 22"), "{err}");
        let err = LogData::from_table(
            Path::new("a.csv"),
            SensorySet::BioInspired,
            &table(ms(40), pi, None),
        )
        .unwrap_err();
        assert!(err.to_string().contains("tendon1_tension_n"), "{err}");
        let few = table(ms(10), vec![std::f64::consts::PI; 10], None);
        assert!(matches!(
            LogData::from_table(Path::new("a.csv"), SensorySet::MotorPosVel, &few),
            Err(LogError::TooFewRows { rows: 10, .. })
        ));
    }

    /// A babbling-like joint angle: a slow sweep between the stops, `n` rows.
    fn sweep(n: usize) -> Vec<f64> {
        (0..n)
            .map(|k| std::f64::consts::PI + 1.2 * (k as f64 * 0.05).sin())
            .collect()
    }

    /// `t` without the data rows `drop` (0-based).
    fn without_rows(t: &SignalTable, drop: impl Fn(usize) -> bool) -> SignalTable {
        SignalTable::from_columns(
            t.names()
                .iter()
                .map(|n| {
                    let v = t.column(n).unwrap();
                    let kept = v
                        .iter()
                        .enumerate()
                        .filter(|(k, _)| !drop(*k))
                        .map(|(_, &x)| x)
                        .collect();
                    (n.clone(), kept)
                })
                .collect(),
        )
        .unwrap()
    }

    #[test]
    fn short_gaps_are_filled_by_interpolation_and_counted() {
        let n = 200;
        let full = table(ms(n), sweep(n), None);
        // One sample missing at row 10, three (the most filled) at rows 50–52, two at 120–121.
        let dropped = |k: usize| k == 10 || (50..53).contains(&k) || (120..122).contains(&k);
        let holes = without_rows(&full, dropped);
        assert_eq!(holes.len(), n - 6);
        let log = LogData::from_table(Path::new("h.csv"), SensorySet::MotorPosVel, &holes).unwrap();
        assert_eq!(log.interpolated, 6);
        // The filled rows are on the grid but left out of the fit: the rows trained on are the file's.
        assert_eq!((log.rows, log.grid_rows, log.excluded_filled), (n - 6, n, 6));
        assert_eq!(log.joint_angle_rad.len(), n - 6);
        assert_eq!(log.segments, vec![n - 6]);
        assert!(log.gaps.is_empty() && log.dropped_segments.is_empty() && !log.resampled);
        assert_eq!(log.joint_angle_rad, holes.column(JOINT_ANGLE_COLUMN).unwrap());
        let first_input = SensorySet::MotorPosVel.signals()[0].column_name();
        assert_eq!(log.inputs[0], holes.column(first_input).unwrap());
        assert!((log.duration_s - n as f64 * 1e-3).abs() < 1e-9);
        // Evaluation fills the same rows; the filled values are linear interpolations (exact for a linear column),
        // the joint angle between its neighbours.
        let prepared = with_derived_inputs(
            Path::new("h.csv"),
            SensorySet::MotorPosVel,
            &holes,
            &LogOptions::default(),
        )
        .unwrap();
        assert_eq!((prepared.table.len(), prepared.grid.interpolated), (n, 6));
        assert_eq!(prepared.grid.filled.iter().filter(|&&f| f).count(), 6);
        assert!(prepared.grid.filled[10] && prepared.grid.filled[52] && !prepared.grid.filled[53]);
        for (k, &v) in prepared.table.column(first_input).unwrap().iter().enumerate() {
            assert!((v - k as f64).abs() < 1e-9, "row {k}: {v}");
        }
        let time = prepared.table.column(TIME_COLUMN).unwrap();
        assert!((time[51] - 51e-3).abs() < 1e-12);
        let angle = full.column(JOINT_ANGLE_COLUMN).unwrap();
        let filled = prepared.table.column(JOINT_ANGLE_COLUMN).unwrap();
        let (lo, hi) = (angle[49].min(angle[53]), angle[49].max(angle[53]));
        assert!((50..53).all(|k| (lo..=hi).contains(&filled[k])));
        // A rate derived across a filled gap runs on the filled grid: the file's rows get the rate of the
        // complete column (to the interpolation's error), not of a column with a jump.
        let motor: Vec<f64> = (0..n).map(|k| 0.3 * (k as f64 * 1e-3)).collect();
        let angles_only = |drop: &dyn Fn(usize) -> bool| {
            let t = SignalTable::from_columns(vec![
                (TIME_COLUMN.to_string(), ms(n)),
                (JOINT_ANGLE_COLUMN.to_string(), sweep(n)),
                ("motor1_angle_rad".to_string(), motor.clone()),
                (
                    "motor2_angle_rad".to_string(),
                    motor.iter().map(|m| 2.0 * m).collect(),
                ),
            ])
            .unwrap();
            without_rows(&t, drop)
        };
        let read = |drop: &dyn Fn(usize) -> bool| {
            LogData::from_table(Path::new("h.csv"), SensorySet::MotorPosVel, &angles_only(drop)).unwrap()
        };
        let (gapped, complete) = (read(&dropped), read(&|_| false));
        assert_eq!(gapped.derived.len(), 2);
        let kept: Vec<usize> = (0..n).filter(|&k| !dropped(k)).collect();
        for (i, column) in gapped.inputs.iter().enumerate() {
            for (j, &k) in kept.iter().enumerate() {
                assert!(
                    (column[j] - complete.inputs[i][k]).abs() < 1e-3,
                    "input {i} row {k}: {} against {}",
                    column[j],
                    complete.inputs[i][k]
                );
            }
        }
    }

    #[test]
    fn a_long_gap_splits_the_log_and_no_rate_is_derived_across_it() {
        let n = 300;
        // Motor angles only: the velocities are derived.
        let motor: Vec<f64> = (0..n).map(|k| 0.5 * (k as f64 * 0.02).sin()).collect();
        let full = SignalTable::from_columns(vec![
            (TIME_COLUMN.to_string(), ms(n)),
            (JOINT_ANGLE_COLUMN.to_string(), sweep(n)),
            ("motor1_angle_rad".to_string(), motor.clone()),
            ("motor2_angle_rad".to_string(), motor.iter().map(|m| -m).collect()),
        ])
        .unwrap();
        // Four samples missing at 100–103 (one more than is filled): a split. Rows 200–201 kept between two long
        // gaps: a segment of 2 rows, fewer than the 3 the velocity filter needs.
        let dropped =
            |k: usize| (100..104).contains(&k) || (190..200).contains(&k) || (202..210).contains(&k);
        let t = without_rows(&full, dropped);
        let log = LogData::from_table(Path::new("s.csv"), SensorySet::MotorPosVel, &t).unwrap();
        assert_eq!(log.interpolated, 0);
        assert_eq!(
            log.gaps.iter().map(|g| (g.line, g.missed)).collect::<Vec<_>>(),
            vec![(102, 4), (188, 10), (190, 8)]
        );
        assert_eq!(
            log.dropped_segments,
            vec![DroppedSegment {
                line: 188,
                rows: 2,
                needed: 3
            }]
        );
        assert_eq!(log.excluded_short_segments, 2);
        assert_eq!(log.segments, vec![100, 86, 90]);
        assert_eq!(log.joint_angle_rad.len(), 276);
        assert!((log.duration_s - 276e-3).abs() < 1e-9);
        // Each segment's velocity is derived from that segment alone: the filter starts afresh after each gap.
        let index = SensorySet::MotorPosVel
            .signals()
            .iter()
            .position(|s| s.column_name() == "motor1_velocity_rad_per_s")
            .unwrap();
        let velocity = &log.inputs[index];
        let mut start = 0;
        for (seg, first_row) in log.segments.iter().zip([0, 104, 210]) {
            let alone = host_sim::derived_rate(&motor[first_row..first_row + seg], 1e-3);
            assert_eq!(
                velocity[start..start + seg],
                alone[..],
                "segment from row {first_row}"
            );
            assert_eq!(velocity[start], 0.0, "a fresh filter's first rate");
            start += seg;
        }
        // Evaluation reads the same segments and leaves out the same short one.
        let prepared = with_derived_inputs(
            Path::new("s.csv"),
            SensorySet::MotorPosVel,
            &t,
            &LogOptions::default(),
        )
        .unwrap();
        assert_eq!(
            prepared.grid.segments.iter().map(|r| r.len()).collect::<Vec<_>>(),
            log.segments
        );
        assert_eq!(prepared.dropped_segments, log.dropped_segments);
        assert_eq!(
            prepared.table.column("motor1_velocity_rad_per_s").unwrap(),
            velocity.as_slice()
        );
        // With every column logged nothing is derived, so no segment is too short.
        let logged = table(ms(n), sweep(n), None);
        let log = LogData::from_table(
            Path::new("s.csv"),
            SensorySet::MotorPosVel,
            &without_rows(&logged, dropped),
        )
        .unwrap();
        assert!(log.dropped_segments.is_empty());
        assert_eq!(log.segments, vec![100, 86, 2, 90]);
    }

    #[test]
    fn resampling_interpolates_every_column_onto_a_uniform_grid() {
        let n = 400;
        let period = 1e-3;
        // Timestamps off by up to ±20 % of the period: too irregular to read as logged.
        let time: Vec<f64> = (0..n)
            .map(|k| {
                let hash = ((k as u64).wrapping_mul(2_654_435_761) >> 7) % 1000;
                k as f64 * period + 0.2 * period * (hash as f64 / 500.0 - 1.0)
            })
            .collect();
        let columns = |time: &[f64]| {
            SignalTable::from_columns(vec![
                (TIME_COLUMN.to_string(), time.to_vec()),
                (
                    JOINT_ANGLE_COLUMN.to_string(),
                    time.iter().map(|t| std::f64::consts::PI + 2.0 * t).collect(),
                ),
                (
                    "motor1_angle_rad".to_string(),
                    time.iter().map(|t| 3.0 * t).collect(),
                ),
                ("motor2_angle_rad".to_string(), time.iter().map(|t| -t).collect()),
                (
                    "motor1_velocity_rad_per_s".to_string(),
                    time.iter().map(|t| 1.0 + t).collect(),
                ),
                (
                    "motor2_velocity_rad_per_s".to_string(),
                    time.iter().map(|t| 5.0 * t).collect(),
                ),
            ])
            .unwrap()
        };
        let t = columns(&time);
        let err = LogData::from_table(Path::new("r.csv"), SensorySet::MotorPosVel, &t).unwrap_err();
        assert!(matches!(err, LogError::NonUniformTime { .. }), "{err}");
        assert!(err.to_string().contains("--resample"), "{err}");
        let median = LogOptions {
            resample: Some(Resample::MedianPeriod),
        };
        let log = LogData::from_table_with(Path::new("r.csv"), SensorySet::MotorPosVel, &t, &median).unwrap();
        assert!(log.resampled);
        assert_eq!(log.sample_period_s, log.median_step_s);
        assert!((log.sample_period_s - period).abs() < 0.1 * period);
        // Every column is linear in time, so the grid's values are exact: motor 1 = 3 t on t = t0 + k·T.
        for (k, &v) in log.inputs[0].iter().enumerate() {
            let t_k = time[0] + k as f64 * log.sample_period_s;
            assert!(
                (v - 3.0 * t_k).abs() < 1e-12,
                "row {k}: {v} against {}",
                3.0 * t_k
            );
        }
        let last = time[0] + (log.grid_rows - 1) as f64 * log.sample_period_s;
        assert!(last <= time[n - 1] && time[n - 1] - last < log.sample_period_s);
        // At a given period: 2 ms, half the rows.
        let two = LogOptions {
            resample: Some(Resample::Period(2e-3)),
        };
        let log = LogData::from_table_with(Path::new("r.csv"), SensorySet::MotorPosVel, &t, &two).unwrap();
        assert_eq!(log.sample_period_s, 2e-3);
        assert!(
            (log.grid_rows as i64 - (n / 2) as i64).abs() <= 1,
            "{}",
            log.grid_rows
        );
        let motor2 = SensorySet::MotorPosVel
            .signals()
            .iter()
            .position(|s| s.column_name() == "motor2_angle_rad")
            .unwrap();
        for (k, &v) in log.inputs[motor2].iter().enumerate() {
            assert!((v + (time[0] + k as f64 * 2e-3)).abs() < 1e-12, "row {k}: {v}");
        }
        // A period outside 0.1–100 ms is refused, naming the file and the unit to give.
        let bad = LogOptions {
            resample: Some(Resample::Period(1.0)),
        };
        let err =
            LogData::from_table_with(Path::new("r.csv"), SensorySet::MotorPosVel, &t, &bad).unwrap_err();
        assert_eq!(
            err,
            LogError::BadResamplePeriod {
                path: "r.csv".into(),
                period_s: 1.0
            }
        );
        assert!(
            err.to_string().contains("r.csv") && err.to_string().contains("1ms"),
            "{err}"
        );
        // Resampling still splits at a long gap, and each segment starts its own grid.
        let mut gapped = time.clone();
        for v in &mut gapped[200..] {
            *v += 0.05;
        }
        let log = LogData::from_table_with(
            Path::new("r.csv"),
            SensorySet::MotorPosVel,
            &columns(&gapped),
            &median,
        )
        .unwrap();
        assert_eq!(log.gaps.len(), 1);
        assert_eq!(log.segments.len(), 2);
        assert_eq!(log.gaps[0].line, 202);
        // Evaluation resamples the same way.
        let prepared = with_derived_inputs(Path::new("r.csv"), SensorySet::MotorPosVel, &t, &median).unwrap();
        assert_eq!(
            prepared.table.column("motor1_angle_rad").unwrap().len(),
            LogData::from_table_with(Path::new("r.csv"), SensorySet::MotorPosVel, &t, &median)
                .unwrap()
                .grid_rows
        );
    }

    #[test]
    fn duration_is_rows_times_the_sample_period() {
        let t = table(ms(15_000), sweep(15_000), None);
        let log = LogData::from_table(Path::new("log.csv"), SensorySet::MotorPosVel, &t).unwrap();
        assert!((log.sample_period_s - 1e-3).abs() < 1e-12);
        assert!(
            (log.duration_s - 15_000.0 * log.sample_period_s).abs() < 1e-9,
            "{}",
            log.duration_s
        );
        assert!(
            (log.duration_s - 15.0).abs() < 1e-9,
            "not 14.999 s: {}",
            log.duration_s
        );
    }

    #[test]
    fn timestamp_jitter_within_the_tolerance_and_float32_time_are_accepted() {
        let n = 15_000;
        let period = 1e-3;
        // Up to ±2 % of the period on every timestamp, alternating in sign with a pseudo-random size: steps differ
        // from the period by up to 4 %.
        let jitter = |k: usize| {
            let sign = if k.is_multiple_of(2) { 1.0 } else { -1.0 };
            0.02 * period * sign * (((k * 7919) % 101) as f64 / 100.0)
        };
        let jittered: Vec<f64> = (0..n).map(|k| k as f64 * period + jitter(k)).collect();
        let worst = jittered
            .windows(2)
            .map(|w| ((w[1] - w[0]) - period).abs() / period)
            .fold(0.0, f64::max);
        assert!(
            worst > 0.03 && worst < TIME_STEP_TOLERANCE,
            "the test jitters: {worst}"
        );
        let got = sample_period(Path::new("j.csv"), &jittered).unwrap();
        assert!((got - period).abs() < 0.02 * period, "median step {got}");
        // A float32 time column: each value rounded to f32 (at 15 s its spacing is ~1e-6 s).
        let float32: Vec<f64> = (0..n).map(|k| f64::from((k as f64 * period) as f32)).collect();
        assert!(float32
            .windows(2)
            .any(|w| (w[1] - w[0] - period).abs() > 1e-6 * period));
        let got = sample_period(Path::new("f.csv"), &float32).unwrap();
        assert!((got - period).abs() < 1e-3 * period, "{got}");
        let log = LogData::from_table(
            Path::new("f.csv"),
            SensorySet::MotorPosVel,
            &table(float32, sweep(n), None),
        )
        .unwrap();
        assert_eq!(log.rows, n);
        // A step beyond the tolerance is a gap, named by its line and measured against the median.
        let mut gap = ms(100);
        for t in &mut gap[50..] {
            *t += (TIME_STEP_TOLERANCE + 0.01) * period;
        }
        match sample_period(Path::new("g.csv"), &gap).unwrap_err() {
            LogError::NonUniformTime {
                line,
                step_s,
                expected_step_s,
                ..
            } => {
                assert_eq!(line, 52);
                assert!((expected_step_s - period).abs() < 1e-12);
                assert!((step_s - (1.0 + TIME_STEP_TOLERANCE + 0.01) * period).abs() < 1e-12);
            }
            e => panic!("{e}"),
        }
    }

    #[test]
    fn a_sample_period_outside_the_plausible_range_says_which_unit_to_give() {
        let n = 40;
        let in_ms: Vec<f64> = (0..n).map(|k| k as f64).collect();
        let err = LogData::from_table(
            Path::new("ms.csv"),
            SensorySet::MotorPosVel,
            &table(in_ms, sweep(n), None),
        )
        .unwrap_err();
        assert_eq!(
            err,
            LogError::ImplausibleSamplePeriod {
                path: "ms.csv".into(),
                period_s: 1.0
            }
        );
        let text = err.to_string();
        assert!(
            text.contains("ms.csv") && text.contains("time_s") && text.contains("1 s"),
            "{text}"
        );
        assert!(text.contains(r#""unit": "ms""#), "{text}");
        let in_us: Vec<f64> = (0..n).map(|k| k as f64 * 1e-6).collect();
        let text = sample_period(Path::new("us.csv"), &in_us)
            .unwrap_err()
            .to_string();
        assert!(text.contains("µs") && text.contains("1e-6"), "{text}");
        let (lo, hi) = SAMPLE_PERIOD_RANGE_S;
        for period in [lo * 1.001, 1e-3, hi * 0.999] {
            let t: Vec<f64> = (0..n).map(|k| k as f64 * period).collect();
            let got = sample_period(Path::new("ok.csv"), &t).unwrap();
            assert!((got - period).abs() < 1e-9 * period, "{period}");
        }
        for period in [lo * 0.9, hi * 1.1] {
            let t: Vec<f64> = (0..n).map(|k| k as f64 * period).collect();
            assert!(matches!(
                sample_period(Path::new("no.csv"), &t),
                Err(LogError::ImplausibleSamplePeriod { .. })
            ));
        }
    }

    #[test]
    fn a_joint_angle_mostly_outside_the_stops_suggests_degrees_or_an_offset_of_pi() {
        let n = 200;
        let pi = std::f64::consts::PI;
        let check = |angle: Vec<f64>, degrees: bool, offset_rad: f64, needle: &str| {
            let err = LogData::from_table(
                Path::new("x.csv"),
                SensorySet::MotorPosVel,
                &table(ms(n), angle, None),
            )
            .unwrap_err();
            let LogError::JointAngleOutsideStops {
                outside,
                rows,
                likely_fix,
                ..
            } = &err
            else {
                panic!("{err}")
            };
            assert_eq!(*rows, n);
            assert!(
                *outside as f64 > MAX_OUTSIDE_STOPS_FRACTION * n as f64,
                "{outside}"
            );
            let fix = likely_fix.unwrap_or_else(|| panic!("{err}"));
            assert_eq!((fix.degrees, fix.offset_rad), (degrees, offset_rad), "{err}");
            assert_eq!(fix.inside_fraction, 1.0);
            let text = err.to_string();
            assert!(
                text.contains("x.csv") && text.contains(JOINT_ANGLE_COLUMN) && text.contains(needle),
                "{text}"
            );
        };
        check(
            sweep(n).iter().map(|x| x.to_degrees()).collect(),
            true,
            0.0,
            r#""unit": "deg""#,
        );
        check(
            sweep(n).iter().map(|x| x - pi).collect(),
            false,
            pi,
            "offset of π",
        );
        check(
            sweep(n).iter().map(|x| x + pi).collect(),
            false,
            -pi,
            "offset of −π",
        );
        check(
            sweep(n).iter().map(|x| (x - pi).to_degrees()).collect(),
            true,
            pi,
            "degrees and an offset",
        );
        // No simple conversion fits: the message still names both likely causes.
        let err = LogData::from_table(
            Path::new("x.csv"),
            SensorySet::MotorPosVel,
            &table(ms(n), vec![-100.0; n], None),
        )
        .unwrap_err();
        assert!(
            matches!(err, LogError::JointAngleOutsideStops { likely_fix: None, .. }),
            "{err}"
        );
        assert!(err.to_string().contains("degrees? an offset of π?"), "{err}");
    }

    #[test]
    fn too_few_rows_after_the_exclusions_says_why() {
        let n = 40;
        let mut angle = sweep(n);
        for a in &mut angle[..15] {
            *a = 5.0;
        }
        let exclude: Vec<f64> = (0..n)
            .map(|k| if (15..25).contains(&k) { 1.0 } else { 0.0 })
            .collect();
        let err = LogData::from_table(
            Path::new("few.csv"),
            SensorySet::MotorPosVel,
            &table(ms(n), angle, Some(exclude)),
        )
        .unwrap_err();
        assert_eq!(
            err,
            LogError::TooFewRows {
                path: "few.csv".into(),
                rows: 15,
                total: 40,
                outside_stops: 15,
                flagged: 10
            }
        );
        let text = err.to_string();
        assert!(
            text.contains("15 of 40 rows")
                && text.contains("15 with the joint angle outside")
                && text.contains("10 flagged"),
            "{text}"
        );
    }

    #[test]
    fn a_missing_column_suggests_a_map_entry_and_lists_the_logs_columns() {
        let t = SignalTable::from_columns(vec![
            (TIME_COLUMN.to_string(), ms(40)),
            (JOINT_ANGLE_COLUMN.to_string(), sweep(40)),
            ("enc1".to_string(), vec![0.0; 40]),
        ])
        .unwrap();
        let err = LogData::from_table(Path::new("r.csv"), SensorySet::MotorPosVel, &t).unwrap_err();
        let text = err.to_string();
        assert!(
            text.contains("r.csv") && text.contains("`motor1_angle_rad`") && text.contains("--map"),
            "{text}"
        );
        assert!(
            text.contains(r#"{"motor1_angle_rad": {"column":"#) && text.contains("`enc1`"),
            "{text}"
        );
    }

    #[test]
    fn with_derived_inputs_adds_the_rates_training_derives_and_checks_the_time_column() {
        let n = 40;
        let angle: Vec<f64> = (0..n).map(|k| 0.3 * (k as f64 * 1e-3).powi(2)).collect();
        let columns = |time: Vec<f64>| {
            SignalTable::from_columns(vec![
                (TIME_COLUMN.to_string(), time),
                (JOINT_ANGLE_COLUMN.to_string(), sweep(n)),
                ("motor1_angle_rad".to_string(), angle.clone()),
                ("motor2_angle_rad".to_string(), angle.clone()),
            ])
            .unwrap()
        };
        let t = columns(ms(n));
        let prepared = with_derived_inputs(
            Path::new("e.csv"),
            SensorySet::MotorPosVel,
            &t,
            &LogOptions::default(),
        )
        .unwrap();
        let (with, derived) = (prepared.table, prepared.derived);
        let training = LogData::from_table(Path::new("e.csv"), SensorySet::MotorPosVel, &t).unwrap();
        assert_eq!(derived, training.derived);
        for (signal, trained) in SensorySet::MotorPosVel.signals().iter().zip(&training.inputs) {
            assert_eq!(
                with.column(signal.column_name()).unwrap(),
                trained.as_slice(),
                "{signal:?}"
            );
        }
        // The irregular step training refuses, evaluation refuses too.
        let mut gap = ms(n);
        for v in &mut gap[30..] {
            *v += 0.5e-3;
        }
        let t = columns(gap);
        let options = LogOptions::default();
        assert_eq!(
            with_derived_inputs(Path::new("e.csv"), SensorySet::MotorPosVel, &t, &options).unwrap_err(),
            LogData::from_table(Path::new("e.csv"), SensorySet::MotorPosVel, &t).unwrap_err()
        );
        // Without a time column nothing can be derived: the error names the time column.
        let no_time =
            SignalTable::from_columns(vec![("motor1_angle_rad".to_string(), angle.clone())]).unwrap();
        let err =
            with_derived_inputs(Path::new("e.csv"), SensorySet::MotorPosVel, &no_time, &options).unwrap_err();
        assert!(
            matches!(&err, LogError::MissingColumn { column, .. } if column == TIME_COLUMN),
            "{err}"
        );
    }

    #[test]
    fn a_nan_in_a_column_the_set_does_not_read_does_not_block_training() {
        let n = 40;
        let angle = sweep(n);
        let mut text =
            String::from("time_s,joint_angle_rad,motor1_angle_rad,motor2_angle_rad,note,tendon1_tension_n\n");
        for (k, a) in angle.iter().enumerate() {
            let note = match k {
                3 => "NaN".to_string(),
                4 => String::new(),
                5 => "calibrating".to_string(),
                _ => "1".to_string(),
            };
            text.push_str(&format!("{},{a},{k},{k},{note},NaN\n", k as f64 * 1e-3));
        }
        let read = columns_read(SensorySet::MotorPosVel, None);
        let checked = |name: &str| read.iter().any(|r| r == name);
        assert!(
            checked("motor1_angle_rad") && checked("motor1_velocity_rad_per_s") && checked(EXCLUDE_COLUMN)
        );
        assert!(!checked("note") && !checked("tendon1_tension_n"));
        let table = SignalTable::from_csv_text_checking(&text, "r.csv", checked).unwrap();
        assert!(table.column("note").unwrap()[3].is_nan() && table.column("note").unwrap()[6] == 1.0);
        let log = LogData::from_table(Path::new("r.csv"), SensorySet::MotorPosVel, &table).unwrap();
        assert_eq!(log.rows, n);
        assert_eq!(log.inputs[0], (0..n).map(|k| k as f64).collect::<Vec<_>>());
        // The bio set reads the tensions: the same file is refused there, naming line and column.
        let read = columns_read(SensorySet::BioInspired, None);
        let err = SignalTable::from_csv_text_checking(&text, "r.csv", |name| read.iter().any(|r| r == name))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("r.csv") && err.contains("line 2") && err.contains("tendon1_tension_n"),
            "{err}"
        );
        // A table read without checks: LogData still finds a NaN it would train on, by line and column.
        let unchecked = SignalTable::from_csv_text_checking(&text, "r.csv", |_| false).unwrap();
        assert_eq!(
            LogData::from_table(Path::new("r.csv"), SensorySet::BioInspired, &unchecked).unwrap_err(),
            LogError::NonFinite {
                path: "r.csv".into(),
                line: 2,
                column: "tendon1_tension_n".into()
            }
        );
        // Through a map, the log's own names are the ones checked; an entry for an unread signal is not.
        let mut map = ColumnMap::default();
        for (key, column) in [("motor1_angle_rad", "enc1"), ("tendon1_tension_n", "adc1")] {
            map.columns.insert(
                key.into(),
                ColumnSource {
                    column: column.into(),
                    unit: None,
                    counts_per_rev: None,
                    gain: None,
                    offset: 0.0,
                },
            );
        }
        let read = columns_read(SensorySet::MotorPosVel, Some(&map));
        assert!(read.contains(&"enc1".to_string()) && !read.contains(&"motor1_angle_rad".to_string()));
        assert!(!read.contains(&"adc1".to_string()) && read.contains(&"motor2_angle_rad".to_string()));
    }

    #[test]
    fn a_constant_joint_angle_or_input_is_refused_naming_the_column() {
        let n = 40;
        let err = LogData::from_table(
            Path::new("c.csv"),
            SensorySet::MotorPosVel,
            &table(ms(n), vec![3.0; n], None),
        )
        .unwrap_err();
        assert_eq!(
            err,
            LogError::ConstantColumn {
                path: "c.csv".into(),
                column: JOINT_ANGLE_COLUMN.into(),
                value: 3.0
            }
        );
        assert!(
            err.to_string().contains("c.csv") && err.to_string().contains("move the joint"),
            "{err}"
        );
        let mut columns = vec![
            (TIME_COLUMN.to_string(), ms(n)),
            (JOINT_ANGLE_COLUMN.to_string(), sweep(n)),
        ];
        for s in SensorySet::MotorPosVel.signals() {
            columns.push((s.column_name().to_string(), (0..n).map(|k| k as f64).collect()));
        }
        columns[3].1 = vec![0.25; n];
        let err = LogData::from_table(
            Path::new("c.csv"),
            SensorySet::MotorPosVel,
            &SignalTable::from_columns(columns).unwrap(),
        )
        .unwrap_err();
        assert!(
            matches!(&err, LogError::ConstantColumn { column, value, .. }
                if column == SensorySet::MotorPosVel.signals()[1].column_name() && *value == 0.25),
            "{err}"
        );
        assert!(err.to_string().contains("sensor connected"), "{err}");
    }

    #[test]
    fn a_column_map_converts_and_renames_the_users_columns() {
        let user = SignalTable::from_columns(vec![
            ("t_ms".to_string(), vec![0.0, 1.0, 2.0]),
            ("enc1".to_string(), vec![0.0, 1024.0, 2048.0]),
            ("theta_deg".to_string(), vec![0.0, 90.0, -90.0]),
            ("adc".to_string(), vec![100.0, 200.0, 300.0]),
            ("note".to_string(), vec![7.0, 7.0, 7.0]),
        ])
        .unwrap();
        let entry = |column: &str| ColumnSource {
            column: column.to_string(),
            unit: None,
            counts_per_rev: None,
            gain: None,
            offset: 0.0,
        };
        let mut map = ColumnMap::default();
        map.columns.insert(
            TIME_COLUMN.into(),
            ColumnSource {
                unit: Some("ms".into()),
                ..entry("t_ms")
            },
        );
        map.columns.insert(
            "motor1_angle_rad".into(),
            ColumnSource {
                counts_per_rev: Some(4096.0),
                ..entry("enc1")
            },
        );
        map.columns.insert(
            JOINT_ANGLE_COLUMN.into(),
            ColumnSource {
                unit: Some("deg".into()),
                offset: std::f64::consts::PI,
                ..entry("theta_deg")
            },
        );
        map.columns.insert(
            "tendon1_tension_n".into(),
            ColumnSource {
                gain: Some(0.5),
                offset: -10.0,
                ..entry("adc")
            },
        );
        let t = map
            .apply(Path::new("m.json"), Path::new("log.csv"), &user)
            .unwrap();
        assert_eq!(t.column(TIME_COLUMN).unwrap(), &[0.0, 1e-3, 2e-3]);
        let quarter = std::f64::consts::FRAC_PI_2;
        assert_eq!(
            t.column("motor1_angle_rad").unwrap(),
            &[0.0, quarter, 2.0 * quarter]
        );
        let x1 = t.column(JOINT_ANGLE_COLUMN).unwrap();
        assert!((x1[1] - 1.5 * std::f64::consts::PI).abs() < 1e-12);
        assert_eq!(t.column("tendon1_tension_n").unwrap(), &[40.0, 90.0, 140.0]);
        assert_eq!(
            t.column("note").unwrap(),
            &[7.0, 7.0, 7.0],
            "unmapped columns are kept"
        );
        assert!(t.column("enc1").is_none(), "a mapped source is not kept twice");

        let mut typo = map.clone();
        typo.columns.insert("motor_angle".into(), entry("enc1"));
        let err = typo
            .apply(Path::new("m.json"), Path::new("log.csv"), &user)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("m.json") && err.contains("`motor_angle`") && err.contains("motor1_angle_rad"),
            "{err}"
        );
        let mut two = map.clone();
        two.columns.insert(
            "motor2_angle_rad".into(),
            ColumnSource {
                gain: Some(2.0),
                unit: Some("deg".into()),
                ..entry("enc1")
            },
        );
        assert!(two
            .apply(Path::new("m.json"), Path::new("log.csv"), &user)
            .is_err());
        let mut missing = map;
        missing.columns.insert("motor2_angle_rad".into(), entry("enc2"));
        let err = missing
            .apply(Path::new("m.json"), Path::new("log.csv"), &user)
            .unwrap_err()
            .to_string();
        assert!(err.contains("`enc2`") && err.contains("log.csv"), "{err}");
    }

    #[test]
    fn a_toml_map_reads_as_the_same_json_map() {
        let dir = std::env::temp_dir().join(format!("insideout-map-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let json = dir.join("map.json");
        let toml_path = dir.join("map.toml");
        std::fs::write(
            &json,
            r#"{"time_s": {"column": "t", "unit": "ms"}, "motor1_angle_rad": {"column": "enc1", "counts_per_rev": 4096},
               "tendon1_tension_n": {"column": "adc1", "gain": 0.25, "offset": -3.5}}"#,
        )
        .unwrap();
        std::fs::write(
            &toml_path,
            "[time_s]\ncolumn = \"t\"\nunit = \"ms\"\n\n[motor1_angle_rad]\ncolumn = \"enc1\"\ncounts_per_rev = 4096\n\n\
             [tendon1_tension_n]\ncolumn = \"adc1\"\ngain = 0.25\noffset = -3.5\n",
        )
        .unwrap();
        let from_json = ColumnMap::read(&json).unwrap();
        let from_toml = ColumnMap::read(&toml_path).unwrap();
        assert_eq!(from_json.columns.len(), 3);
        assert_eq!(from_json, from_toml);
        // A TOML map given a JSON name is refused as JSON, naming the file.
        let misnamed = dir.join("toml-in-disguise.json");
        std::fs::copy(&toml_path, &misnamed).unwrap();
        let err = ColumnMap::read(&misnamed).unwrap_err().to_string();
        assert!(
            err.contains("toml-in-disguise.json") && err.contains("not a column map (JSON"),
            "{err}"
        );
        let err = ColumnMap::read(&dir.join("missing.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("missing.toml") && err.contains("cannot read"),
            "{err}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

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

mod column_map;
mod error;
mod time_grid;

pub use column_map::*;
pub use error::*;
pub use time_grid::*;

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

#[cfg(test)]
mod tests;

//! The time column: its median period, the tolerance of each step, gaps filled or split, resampling.

use super::*;

/// The median step of a time column (s), checked: the column must rise and the median must lie in
/// [`SAMPLE_PERIOD_RANGE_S`]. Returns it with the steps.
pub(super) fn median_step(path: &Path, time_s: &[f64]) -> Result<(f64, Vec<f64>), LogError> {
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
pub(super) fn missed_samples(step_s: f64, period_s: f64) -> usize {
    ((step_s / period_s).round() as usize).saturating_sub(1)
}

/// Whether a step of `step_s` is a whole number of periods, within [`TIME_STEP_TOLERANCE`] of one period (a
/// timestamp's jitter does not grow with the gap before it).
pub(super) fn whole_periods(step_s: f64, period_s: f64) -> bool {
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

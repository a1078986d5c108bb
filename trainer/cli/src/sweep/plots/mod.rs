//! Sweep figures, each study its chart ([`AxisKind::of`]): over a numeric parameter, in the manner of the paper's
//! Figs 7, 8 and 13, MAE on a log axis against it, mean line with a shaded ± SD band; over named cases (plants,
//! sensor presets, closed-loop sensors and controllers) a categorical chart of dots with ± SD bars
//! ([`categorical`]). One panel per movement, the four sets in fixed colours, every tick label from
//! [`crate::plots::ticks`]. Written as PNG and SVG, each atomically.

use std::path::{Path, PathBuf};

use estimator::SensorySet;
use host_sim::Movement;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::plan::{Experiment, SweepValue};
use super::summary::SummaryRow;
use crate::output::{commit_temporary, temporary_path_next_to};
use crate::plots::{linear_tick_label, log_tick_label, register_embedded_font, PlotError, FONT_FAMILY};

/// The fixed colour of each sensory set, the same in every plot.
pub fn set_colour(set: SensorySet) -> RGBColor {
    match set {
        SensorySet::AllAvailable => RGBColor(31, 119, 180),
        SensorySet::BioInspired => RGBColor(214, 39, 40),
        SensorySet::MotorPosVel => RGBColor(44, 160, 44),
        SensorySet::AllMotor => RGBColor(148, 103, 189),
        _ => RGBColor(90, 90, 90),
    }
}

pub mod categorical;
pub mod closed_loop;

use categorical::{
    legend_row, CategoryChart, CategoryPanel, CategorySeries, Marker, Swatch, LEGEND_STRIP_PX,
};

/// How a study's figure lays out its axis: a numeric parameter is a line plot over it (log x for a factor), a list
/// of named cases a categorical chart.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AxisKind {
    /// A number on a linear axis.
    Linear,
    /// A scale factor on a log axis.
    Log,
    /// Named cases side by side.
    Categorical,
}

impl AxisKind {
    /// The axis of `experiment`'s main figure (the sensors study adds a log-x noise-scale figure).
    pub fn of(experiment: Experiment) -> AxisKind {
        match experiment {
            Experiment::Babbling | Experiment::Hidden | Experiment::Frequency => AxisKind::Linear,
            Experiment::Plant
            | Experiment::HighStiffness
            | Experiment::Sensors
            | Experiment::ClosedLoop
            | Experiment::PlantEffects => AxisKind::Categorical,
        }
    }
}

fn x_label(experiment: Experiment) -> &'static str {
    match experiment {
        Experiment::Babbling => "babbling duration (s)",
        Experiment::Hidden => "hidden units",
        Experiment::Frequency => "movement frequency (Hz)",
        Experiment::Plant => "plant: tendon stiffness, motor damping",
        Experiment::HighStiffness => "very-high-stiffness plant",
        Experiment::Sensors => "sensor preset (lp: the recipe's input low-pass)",
        Experiment::ClosedLoop => "sensors of the closed loop",
        Experiment::PlantEffects => "plant effects (host_sim::effects preset)",
    }
}

/// A case's name on a categorical axis.
pub fn case_label(value: &SweepValue) -> String {
    match *value {
        SweepValue::Plant(p) => format!("{} {}", p.tendon, p.damping),
        SweepValue::VeryHighStiffness => "very high".to_string(),
        SweepValue::Sensors {
            preset,
            noise_scale,
            input_lowpass_ms,
        } => {
            let mut label = preset.to_string();
            if noise_scale != 1.0 {
                label.push_str(&format!(" ×{noise_scale}"));
            }
            if let Some(ms) = input_lowpass_ms {
                label.push_str(&format!(", lp {ms} ms"));
            }
            label
        }
        SweepValue::ClosedLoop {
            delay_samples: 1,
            sensors,
        } => sensors.to_string(),
        SweepValue::ClosedLoop {
            delay_samples,
            sensors,
        } => format!("{sensors}, delay {delay_samples}"),
        SweepValue::PlantEffects(preset) => preset.to_string(),
        _ => value.label(),
    }
}

/// The noise factor of a sensors value on the typical preset without a low-pass (the noise-scale figure's x).
fn noise_scale_of(value: &SweepValue) -> Option<f64> {
    match *value {
        SweepValue::Sensors {
            preset: host_sim::SensorPreset::Typical,
            noise_scale,
            input_lowpass_ms: None,
        } if noise_scale > 0.0 => Some(noise_scale),
        _ => None,
    }
}

type DrawResult = Result<(), Box<dyn std::error::Error>>;

/// The movements and sets of `rows`, in their first appearance's order.
fn movements_and_sets(rows: &[&SummaryRow]) -> (Vec<Movement>, Vec<SensorySet>) {
    let mut movements: Vec<Movement> = Vec::new();
    let mut sets: Vec<SensorySet> = Vec::new();
    for r in rows {
        if !movements.contains(&r.movement) {
            movements.push(r.movement);
        }
        if !sets.contains(&r.set) {
            sets.push(r.set);
        }
    }
    (movements, sets)
}

/// MAE against a numeric parameter: `points` pairs each row with its x (rows without one left out).
fn draw_line_panels<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    x_title: &str,
    x_log: bool,
    points: &[(f64, &SummaryRow)],
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let rows: Vec<&SummaryRow> = points.iter().map(|(_, r)| *r).collect();
    let (movements, sets) = movements_and_sets(&rows);
    let (legend, body) = root.split_vertically(LEGEND_STRIP_PX);
    let entries: Vec<(String, Swatch)> = sets
        .iter()
        .map(|&set| (set.cli_name().to_string(), Swatch::Line(set_colour(set))))
        .collect();
    legend_row(&legend, &entries)?;
    let columns = movements.len().clamp(1, 2);
    let panel_rows = movements.len().div_ceil(columns);
    let panels = body.split_evenly((panel_rows, columns));
    let positive = |v: f64| v.is_finite() && v > 0.0;
    let (mut lo, mut hi) = (f64::INFINITY, 0.0_f64);
    for (_, r) in points {
        if positive(r.mae_deg.mean) {
            lo = lo.min(
                r.mae_deg
                    .mean
                    .min((r.mae_deg.mean - r.mae_deg.sd).max(r.mae_deg.mean * 0.1)),
            );
            hi = hi.max(r.mae_deg.mean + r.mae_deg.sd);
        }
    }
    if !(lo.is_finite() && hi > 0.0) {
        return Err("no positive MAE to plot".into());
    }
    let (y_lo, y_hi) = (lo / 2.0, hi * 2.0);
    let (x_min, x_max) = points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &(x, _)| {
            (a.min(x), b.max(x))
        });
    let x_range = if x_log {
        (x_min / 1.5, x_max * 1.5)
    } else {
        let pad = ((x_max - x_min) * 0.05).max(0.5);
        (x_min - pad, x_max + pad)
    };

    for (panel, &movement) in panels.iter().zip(&movements) {
        let mut builder = ChartBuilder::on(panel);
        builder
            .margin(12)
            .margin_right(20)
            .caption(movement.name(), (FONT_FAMILY, 20))
            .x_label_area_size(40)
            .y_label_area_size(70);
        let y_label = |y: &f64| log_tick_label(*y, y_lo, y_hi);
        if x_log {
            let mut chart =
                builder.build_cartesian_2d((x_range.0..x_range.1).log_scale(), (y_lo..y_hi).log_scale())?;
            chart
                .configure_mesh()
                .x_desc(x_title)
                .y_desc("MAE (deg)")
                .x_label_formatter(&|x| log_tick_label(*x, x_range.0, x_range.1))
                .y_label_formatter(&y_label)
                .draw()?;
            draw_sets(&mut chart, points, movement, &sets)?;
        } else {
            let mut chart = builder.build_cartesian_2d(x_range.0..x_range.1, (y_lo..y_hi).log_scale())?;
            chart
                .configure_mesh()
                .x_desc(x_title)
                .y_desc("MAE (deg)")
                .x_label_formatter(&|x| linear_tick_label(*x, x_range.1 - x_range.0))
                .y_label_formatter(&y_label)
                .draw()?;
            draw_sets(&mut chart, points, movement, &sets)?;
        }
    }
    root.present()?;
    Ok(())
}

/// Each set's mean line, ± SD band and bars in one panel.
fn draw_sets<'a, DB, X, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    points: &[(f64, &SummaryRow)],
    movement: Movement,
    sets: &[SensorySet],
) -> DrawResult
where
    DB: DrawingBackend + 'a,
    DB::ErrorType: 'static,
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    let positive = |v: f64| v.is_finite() && v > 0.0;
    for &set in sets {
        let colour = set_colour(set);
        let mut series: Vec<(f64, f64, f64)> = points
            .iter()
            .filter(|(_, r)| r.movement == movement && r.set == set && positive(r.mae_deg.mean))
            .map(|&(x, r)| (x, r.mae_deg.mean, r.mae_deg.sd))
            .collect();
        series.sort_by(|a, b| a.0.total_cmp(&b.0));
        if series.is_empty() {
            continue;
        }
        let lower = |m: f64, sd: f64| (m - sd).max(m * 0.1);
        let mut band: Vec<(f64, f64)> = series.iter().map(|&(x, m, sd)| (x, m + sd)).collect();
        band.extend(series.iter().rev().map(|&(x, m, sd)| (x, lower(m, sd))));
        chart.draw_series(std::iter::once(Polygon::new(band, colour.mix(0.18).filled())))?;
        for &(x, m, sd) in &series {
            chart.draw_series(LineSeries::new([(x, lower(m, sd)), (x, m + sd)], colour.mix(0.5)))?;
        }
        chart.draw_series(
            series
                .iter()
                .map(|&(x, m, _)| Circle::new((x, m), 3, colour.filled())),
        )?;
        chart.draw_series(LineSeries::new(
            series.iter().map(|&(x, m, _)| (x, m)),
            colour.stroke_width(2),
        ))?;
    }
    Ok(())
}

/// The categorical MAE chart of `rows`: one case per value (in axis order), one series per set.
fn mae_category_chart(experiment: Experiment, rows: &[&SummaryRow]) -> CategoryChart {
    let mut values: Vec<&SweepValue> = Vec::new();
    for r in rows {
        if !values.contains(&&r.value) {
            values.push(&r.value);
        }
    }
    values.sort_by(|a, b| a.axis_value().total_cmp(&b.axis_value()));
    let (movements, sets) = movements_and_sets(rows);
    let panels = movements
        .iter()
        .map(|&movement| CategoryPanel {
            caption: movement.name().to_string(),
            series: sets
                .iter()
                .map(|&set| CategorySeries {
                    label: set.cli_name().to_string(),
                    colour: set_colour(set),
                    marker: Marker::Circle,
                    points: values
                        .iter()
                        .map(|&v| {
                            rows.iter()
                                .find(|r| r.movement == movement && r.set == set && &r.value == v)
                                .map(|r| (r.mae_deg.mean, r.mae_deg.sd))
                        })
                        .collect(),
                })
                .collect(),
            reference: None,
        })
        .collect();
    CategoryChart {
        cases: values.iter().map(|v| case_label(v)).collect(),
        x_title: x_label(experiment).to_string(),
        y_title: "MAE (deg), mean ± SD over trials".to_string(),
        log_y: true,
        panels,
    }
}

/// Draws with `draw` to a temporary file next to `path` and renames it onto `path` (the SVG; its text names
/// [`FONT_FAMILY`], laid out with the embedded font's metrics and shown in the viewer's own sans-serif).
fn render_svg(path: &Path, draw: impl FnOnce(&Path) -> DrawResult) -> Result<(), PlotError> {
    register_embedded_font()?;
    let temp = temporary_path_next_to(path)?;
    match draw(&temp) {
        Ok(()) => Ok(commit_temporary(&temp, path)?),
        Err(e) => {
            let _ = std::fs::remove_file(&temp);
            Err(PlotError::Draw {
                path: path.to_path_buf(),
                message: e.to_string(),
            })
        }
    }
}

/// Size of every sweep figure, pixels.
pub const FIGURE_SIZE: (u32, u32) = (1100, 800);

/// Writes `<dir>/<name>.png` and `.svg` of `draw`; returns the paths.
pub(crate) fn write_figure(
    dir: &Path,
    name: &str,
    draw: &dyn Fn(&DrawingArea<BitMapBackend<'_>, Shift>) -> DrawResult,
    draw_svg: &dyn Fn(&DrawingArea<SVGBackend<'_>, Shift>) -> DrawResult,
) -> Result<Vec<PathBuf>, PlotError> {
    let png = dir.join(format!("{name}.png"));
    crate::plots::render_png_sized(&png, FIGURE_SIZE, draw)?;
    let svg = dir.join(format!("{name}.svg"));
    render_svg(&svg, |temp| {
        let root = SVGBackend::new(temp, FIGURE_SIZE).into_drawing_area();
        draw_svg(&root)
    })?;
    Ok(vec![png, svg])
}

/// The figures of `experiment` in `dir`, from its summary rows (and, for the closed-loop study, its `trials`):
/// `<experiment>_mae.png` and `.svg` — a line plot over a numeric parameter, a categorical chart over named cases
/// ([`AxisKind::of`]); for the sensors study also `sensors-noise_mae` (log x over the typical preset's noise
/// factor); for the closed-loop study its tracking figures instead ([`closed_loop::plot_tracking`]). Returns the
/// paths written.
pub fn plot_experiment(
    dir: &Path,
    experiment: Experiment,
    rows: &[SummaryRow],
    trials: &[super::records::TrialResult],
) -> Result<Vec<PathBuf>, PlotError> {
    let rows: Vec<&SummaryRow> = rows.iter().filter(|r| r.experiment == experiment).collect();
    let name = format!("{experiment}_mae");
    if rows.is_empty() {
        return Err(PlotError::NoData {
            path: dir.join(format!("{name}.png")),
        });
    }
    if experiment == Experiment::ClosedLoop {
        return closed_loop::plot_tracking(dir, trials);
    }
    let mut written = Vec::new();
    match AxisKind::of(experiment) {
        AxisKind::Categorical => {
            let cases: Vec<&SummaryRow> = rows
                .iter()
                .copied()
                .filter(|r| !matches!(r.value, SweepValue::Sensors { noise_scale, .. } if noise_scale != 1.0))
                .collect();
            let chart = mae_category_chart(experiment, &cases);
            written.extend(write_figure(dir, &name, &|root| chart.draw(root), &|root| {
                chart.draw(root)
            })?);
        }
        kind => {
            let points: Vec<(f64, &SummaryRow)> = rows.iter().map(|r| (r.value.axis_value(), *r)).collect();
            let log = kind == AxisKind::Log;
            let title = x_label(experiment);
            written.extend(write_figure(
                dir,
                &name,
                &|root| draw_line_panels(root, title, log, &points),
                &|root| draw_line_panels(root, title, log, &points),
            )?);
        }
    }
    if experiment == Experiment::Sensors {
        let points: Vec<(f64, &SummaryRow)> = rows
            .iter()
            .filter_map(|r| noise_scale_of(&r.value).map(|x| (x, *r)))
            .collect();
        let factors: Vec<u64> = points.iter().map(|(x, _)| x.to_bits()).collect();
        if factors.iter().any(|&f| f != factors[0]) {
            let title =
                "factor on the typical preset's quantisation, noise, bias and gain error (×0: see ideal)";
            written.extend(write_figure(
                dir,
                "sensors-noise_mae",
                &|root| draw_line_panels(root, title, true, &points),
                &|root| draw_line_panels(root, title, true, &points),
            )?);
        }
    }
    Ok(written)
}

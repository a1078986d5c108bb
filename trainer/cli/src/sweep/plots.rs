//! Sweep plots in the manner of the paper's Figs 7, 8, 11, 13 and 14: MAE on a log axis against the swept
//! parameter, mean line with a shaded ± SD band, one panel per movement, the four sets in fixed colours.
//! Written as PNG and SVG, each atomically.

use std::path::{Path, PathBuf};

use estimator::SensorySet;
use host_sim::Movement;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::plan::Experiment;
use super::summary::SummaryRow;
use crate::output::{commit_temporary, temporary_path_next_to};
use crate::plots::{register_embedded_font, PlotError, FONT_FAMILY};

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

fn x_label(experiment: Experiment) -> &'static str {
    match experiment {
        Experiment::Babbling => "babbling duration (s)",
        Experiment::Hidden => "hidden units",
        Experiment::Frequency => "movement frequency (Hz)",
        Experiment::Plant => "plant (tendon / motor damping)",
        Experiment::HighStiffness => "very-high-stiffness plant",
        Experiment::Sensors => {
            "sensors: presets 0–3 (ideal, precise, typical, harsh); 10 + typical noise factor"
        }
        Experiment::ClosedLoop => {
            "closed loop: measurement delay (samples); open-loop MAE of the same networks"
        }
    }
}

type DrawResult = Result<(), Box<dyn std::error::Error>>;

fn draw_panels<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    experiment: Experiment,
    rows: &[&SummaryRow],
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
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
    let columns = movements.len().clamp(1, 2);
    let panel_rows = movements.len().div_ceil(columns);
    let panels = root.split_evenly((panel_rows, columns));
    let positive = |v: f64| v.is_finite() && v > 0.0;
    let (mut lo, mut hi) = (f64::INFINITY, 0.0_f64);
    for r in rows {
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
    let y_range = (lo / 2.0)..(hi * 2.0);
    let xs: Vec<f64> = rows.iter().map(|r| r.value.axis_value()).collect();
    let (x_min, x_max) = xs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
        (a.min(x), b.max(x))
    });
    let pad = ((x_max - x_min) * 0.05).max(0.5);
    let x_range = (x_min - pad)..(x_max + pad);

    for (panel, &movement) in panels.iter().zip(&movements) {
        let mut chart = ChartBuilder::on(panel)
            .margin(12)
            .caption(movement.name(), (FONT_FAMILY, 20))
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(x_range.clone(), y_range.clone().log_scale())?;
        let plant_label = |x: &f64| {
            let i = x.round() as usize;
            if experiment == Experiment::Plant && (x - x.round()).abs() < 1e-9 && i < 9 {
                let t = ["L", "M", "H"][i / 3];
                let d = ["0.5x", "1x", "2x"][i % 3];
                format!("{t}/{d}")
            } else if experiment == Experiment::Plant {
                String::new()
            } else {
                format!("{x}")
            }
        };
        chart
            .configure_mesh()
            .x_desc(x_label(experiment))
            .y_desc("MAE (deg)")
            .x_label_formatter(&plant_label)
            .y_label_formatter(&|y: &f64| format!("{y:.0e}"))
            .draw()?;
        for &set in &sets {
            let colour = set_colour(set);
            let mut series: Vec<(f64, f64, f64)> = rows
                .iter()
                .filter(|r| r.movement == movement && r.set == set && positive(r.mae_deg.mean))
                .map(|r| (r.value.axis_value(), r.mae_deg.mean, r.mae_deg.sd))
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
            chart
                .draw_series(LineSeries::new(
                    series.iter().map(|&(x, m, _)| (x, m)),
                    colour.stroke_width(2),
                ))?
                .label(set.cli_name())
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 16, y)], colour.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
    }
    root.present()?;
    Ok(())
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

/// Draws `<dir>/<experiment>_mae.png` and `.svg` from the summary rows of `experiment`; returns the paths written.
pub fn plot_experiment(
    dir: &Path,
    experiment: Experiment,
    rows: &[SummaryRow],
) -> Result<Vec<PathBuf>, PlotError> {
    let rows: Vec<&SummaryRow> = rows.iter().filter(|r| r.experiment == experiment).collect();
    let png = dir.join(format!("{experiment}_mae.png"));
    if rows.is_empty() {
        return Err(PlotError::NoData { path: png });
    }
    let size = (1100, 800);
    crate::plots::render_png_sized(&png, size, |root| draw_panels(root, experiment, &rows))?;
    let svg = dir.join(format!("{experiment}_mae.svg"));
    render_svg(&svg, |temp| {
        let root = SVGBackend::new(temp, size).into_drawing_area();
        draw_panels(&root, experiment, &rows)
    })?;
    Ok(vec![png, svg])
}

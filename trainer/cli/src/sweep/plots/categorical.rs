//! A chart for a study whose axis is a list of named cases (sensor presets, plants, controllers): one panel per
//! movement, the cases side by side and labelled under the axis, each series a dot at its mean with a ± SD bar,
//! the series of a case spread across its slot so that their bars do not hide each other; no line joins two cases.

use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::plots::{linear_tick_label, log_tick_label, FONT_FAMILY};

type DrawResult = Result<(), Box<dyn std::error::Error>>;

/// A marker shape, so that series of one colour stay apart.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Marker {
    /// A filled circle.
    Circle,
    /// A filled triangle.
    Triangle,
    /// A filled square.
    Square,
    /// A hollow circle.
    Ring,
}

/// One series: a value per case (or none).
#[derive(Debug, Clone)]
pub struct CategorySeries {
    /// Its legend entry.
    pub label: String,
    /// Its colour.
    pub colour: RGBColor,
    /// Its marker.
    pub marker: Marker,
    /// Per case (in the chart's case order): the mean and SD, `None` where it has no value.
    pub points: Vec<Option<(f64, f64)>>,
}

/// One panel.
#[derive(Debug, Clone)]
pub struct CategoryPanel {
    /// Its caption (the movement).
    pub caption: String,
    /// Its series.
    pub series: Vec<CategorySeries>,
    /// A dashed horizontal reference line and its legend entry (e.g. ratio 1, or a baseline's value).
    pub reference: Option<(f64, String)>,
}

/// The whole figure.
#[derive(Debug, Clone)]
pub struct CategoryChart {
    /// The cases, in axis order.
    pub cases: Vec<String>,
    /// The axis title under the case labels.
    pub x_title: String,
    /// The value axis's title.
    pub y_title: String,
    /// A log value axis (the mean − SD bar ends clamped at a tenth of the mean).
    pub log_y: bool,
    /// The panels, laid out in two columns.
    pub panels: Vec<CategoryPanel>,
}

/// Gap between the lines of a wrapped case label, pixels.
const LABEL_LINE_PX: i32 = 15;
/// Most lines a case label wraps to.
const MAX_LABEL_LINES: usize = 3;

impl CategoryChart {
    /// The value range of every panel: the bars' ends, the reference, padded; `None` without a finite value (or a
    /// positive one on a log axis).
    fn y_range(&self) -> Option<(f64, f64)> {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        let usable = |v: f64| v.is_finite() && (!self.log_y || v > 0.0);
        for (mean, sd) in self
            .panels
            .iter()
            .flat_map(|p| &p.series)
            .flat_map(|s| s.points.iter().flatten())
        {
            if !usable(*mean) {
                continue;
            }
            let (low, high) = self.bar(*mean, *sd);
            lo = lo.min(low);
            hi = hi.max(high);
        }
        for (value, _) in self.panels.iter().filter_map(|p| p.reference.as_ref()) {
            if usable(*value) {
                lo = lo.min(*value);
                hi = hi.max(*value);
            }
        }
        if lo > hi {
            return None;
        }
        Some(if self.log_y {
            (lo / 2.0, hi * 2.0)
        } else {
            let pad = ((hi - lo) * 0.08).max(hi.abs() * 1e-3).max(1e-12);
            (lo - pad, hi + pad)
        })
    }

    /// The ends of a ± SD bar.
    fn bar(&self, mean: f64, sd: f64) -> (f64, f64) {
        let sd = if sd.is_finite() { sd } else { 0.0 };
        let low = if self.log_y {
            (mean - sd).max(mean * 0.1)
        } else {
            mean - sd
        };
        (low, mean + sd)
    }

    /// Draws the figure on `root`.
    pub fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE)?;
        let (y_lo, y_hi) = self.y_range().ok_or("no value to plot")?;
        // One legend for the figure, in a strip above the panels: it never hides a value.
        let (legend, body) = root.split_vertically(LEGEND_STRIP_PX);
        self.draw_legend(&legend)?;
        let columns = self.panels.len().clamp(1, 2);
        let rows = self.panels.len().div_ceil(columns).max(1);
        let areas = body.split_evenly((rows, columns));
        let cases = self.cases.len().max(1);
        for (area, panel) in areas.iter().zip(&self.panels) {
            let mut builder = ChartBuilder::on(area);
            builder
                .margin(12)
                .margin_right(20)
                .caption(&panel.caption, (FONT_FAMILY, 20))
                .x_label_area_size(30 + LABEL_LINE_PX as u32 * MAX_LABEL_LINES as u32)
                .y_label_area_size(70);
            let x_range = -0.5..cases as f64 - 0.5;
            // The same drawing either way; only the value axis's scale and labels differ.
            if self.log_y {
                let mut chart = builder.build_cartesian_2d(x_range, (y_lo..y_hi).log_scale())?;
                self.draw_panel(
                    root,
                    &mut chart,
                    panel,
                    (y_lo, &|v| log_tick_label(*v, y_lo, y_hi)),
                )?;
            } else {
                let mut chart = builder.build_cartesian_2d(x_range, y_lo..y_hi)?;
                self.draw_panel(
                    root,
                    &mut chart,
                    panel,
                    (y_lo, &|v| linear_tick_label(*v, y_hi - y_lo)),
                )?;
            }
        }
        root.present()?;
        Ok(())
    }

    /// The figure's legend: every series (and reference) of any panel, once, in a row centred in `area`.
    fn draw_legend<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let mut entries: Vec<(String, Swatch)> = Vec::new();
        for panel in &self.panels {
            for s in &panel.series {
                if !entries.iter().any(|(label, _)| *label == s.label) {
                    entries.push((s.label.clone(), Swatch::Marker(s.colour, s.marker)));
                }
            }
            if let Some((_, label)) = &panel.reference {
                if !entries.iter().any(|(l, _)| l == label) {
                    entries.push((label.clone(), Swatch::Dashed));
                }
            }
        }
        legend_row(area, &entries)
    }

    /// The mesh (value ticks labelled by `y_label`), the series, the reference and the case labels of one panel
    /// whose value axis starts at `y_lo`.
    fn draw_panel<'a, DB, X, Y>(
        &self,
        root: &DrawingArea<DB, Shift>,
        chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
        panel: &CategoryPanel,
        (y_lo, y_label): (f64, &dyn Fn(&f64) -> String),
    ) -> DrawResult
    where
        DB: DrawingBackend + 'a,
        DB::ErrorType: 'static,
        X: Ranged<ValueType = f64> + ValueFormatter<f64>,
        Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
    {
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(0)
            .x_desc(&self.x_title)
            .y_desc(&self.y_title)
            .y_label_formatter(y_label)
            .draw()?;
        let cases = self.cases.len().max(1);
        if let Some((value, _)) = &panel.reference {
            let value = *value;
            let dashes = (0..cases * 8).map(move |k| {
                let x0 = -0.5 + k as f64 / 8.0;
                PathElement::new([(x0, value), (x0 + 1.0 / 16.0, value)], BLACK.mix(0.6))
            });
            chart.draw_series(dashes)?;
        }
        let count = panel.series.len().max(1);
        let slot = 0.7 / count as f64;
        for (k, series) in panel.series.iter().enumerate() {
            let offset = (k as f64 - (count as f64 - 1.0) / 2.0) * slot;
            let colour = series.colour;
            let points: Vec<(f64, f64, f64)> = series
                .points
                .iter()
                .enumerate()
                .filter_map(|(i, p)| p.map(|(m, sd)| (i as f64 + offset, m, sd)))
                .filter(|&(_, m, _)| m.is_finite() && (!self.log_y || m > 0.0))
                .collect();
            for &(x, m, sd) in &points {
                let (low, high) = self.bar(m, sd);
                chart.draw_series(std::iter::once(PathElement::new(
                    [(x, low), (x, high)],
                    colour.stroke_width(2),
                )))?;
                for end in [low, high] {
                    chart.draw_series(std::iter::once(PathElement::new(
                        [(x - slot * 0.25, end), (x + slot * 0.25, end)],
                        colour.stroke_width(1),
                    )))?;
                }
            }
            let centres = points.iter().map(|&(x, m, _)| (x, m));
            match series.marker {
                Marker::Circle => chart.draw_series(centres.map(|c| Circle::new(c, 4, colour.filled())))?,
                Marker::Ring => {
                    chart.draw_series(centres.map(|c| Circle::new(c, 4, colour.stroke_width(2))))?
                }
                Marker::Triangle => {
                    chart.draw_series(centres.map(|c| TriangleMarker::new(c, 6, colour.filled())))?
                }
                Marker::Square => chart
                    .draw_series(centres.map(|c| {
                        EmptyElement::at(c) + Rectangle::new([(-4, -4), (4, 4)], colour.filled())
                    }))?,
            };
        }
        // The case labels, centred under each slot, wrapped to its width.
        let label_style =
            TextStyle::from((FONT_FAMILY, 13).into_font()).pos(Pos::new(HPos::Center, VPos::Top));
        let (left, _) = chart.backend_coord(&(-0.5, y_lo));
        let (right, bottom) = chart.backend_coord(&(cases as f64 - 0.5, y_lo));
        let width_px = (right - left) as f64 / cases as f64;
        for (i, case) in self.cases.iter().enumerate() {
            let (x, _) = chart.backend_coord(&(i as f64, y_lo));
            for (line, text) in wrap(case, width_px * 0.95, &label_style).iter().enumerate() {
                root.draw_text(text, &label_style, (x, bottom + 6 + LABEL_LINE_PX * line as i32))?;
            }
        }
        Ok(())
    }
}

/// What a legend entry shows beside its label.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Swatch {
    /// A series' marker.
    Marker(RGBColor, Marker),
    /// A series' line.
    Line(RGBColor),
    /// A dashed reference line.
    Dashed,
}

/// Height of a figure's legend strip above its panels, pixels ([`legend_row`]).
pub const LEGEND_STRIP_PX: u32 = 34;

/// A figure's legend: `entries` in one row centred in `area` (a strip above the panels, where it hides no value).
pub fn legend_row<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(String, Swatch)],
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let style = TextStyle::from((FONT_FAMILY, 14).into_font()).pos(Pos::new(HPos::Left, VPos::Center));
    let width_of = |text: &str| {
        style
            .font
            .layout_box(text)
            .map(|((x0, _), (x1, _))| x1 - x0)
            .unwrap_or(0)
    };
    const SWATCH_PX: i32 = 24;
    const GAP_PX: i32 = 24;
    let total: i32 = entries
        .iter()
        .map(|(label, _)| SWATCH_PX + width_of(label) + GAP_PX)
        .sum::<i32>()
        - GAP_PX;
    let (width, height) = area.dim_in_pixel();
    let y = height as i32 / 2;
    let mut x = (width as i32 - total).max(0) / 2;
    for (label, swatch) in entries {
        let centre = (x + 9, y);
        match *swatch {
            Swatch::Marker(colour, Marker::Circle) => area.draw(&Circle::new(centre, 5, colour.filled()))?,
            Swatch::Marker(colour, Marker::Ring) => {
                area.draw(&Circle::new(centre, 5, colour.stroke_width(2)))?
            }
            Swatch::Marker(colour, Marker::Triangle) => {
                area.draw(&TriangleMarker::new(centre, 7, colour.filled()))?
            }
            Swatch::Marker(colour, Marker::Square) => area.draw(&Rectangle::new(
                [(x + 4, y - 5), (x + 14, y + 5)],
                colour.filled(),
            ))?,
            Swatch::Line(colour) => {
                area.draw(&PathElement::new([(x, y), (x + 18, y)], colour.stroke_width(3)))?
            }
            Swatch::Dashed => {
                for k in 0..3 {
                    area.draw(&PathElement::new(
                        [(x + 6 * k, y), (x + 6 * k + 3, y)],
                        BLACK.mix(0.6),
                    ))?;
                }
            }
        }
        area.draw_text(label, &style, (x + SWATCH_PX, y))?;
        x += SWATCH_PX + width_of(label) + GAP_PX;
    }
    Ok(())
}

/// `text` in lines no wider than `width_px` in `style` (breaking after `-`, `,` or a space), at most
/// [`MAX_LABEL_LINES`]; a word wider than the width stays whole (the text check then reports the overlap).
fn wrap(text: &str, width_px: f64, style: &TextStyle<'_>) -> Vec<String> {
    let fits = |s: &str| {
        style
            .font
            .layout_box(s)
            .map(|((x0, _), (x1, _))| f64::from(x1 - x0) <= width_px)
            .unwrap_or(true)
    };
    let mut pieces: Vec<String> = Vec::new();
    let mut piece = String::new();
    for c in text.chars() {
        piece.push(c);
        if matches!(c, '-' | ',' | ' ') {
            pieces.push(std::mem::take(&mut piece));
        }
    }
    if !piece.is_empty() {
        pieces.push(piece);
    }
    let mut lines: Vec<String> = Vec::new();
    for piece in pieces {
        let joins = lines
            .last()
            .is_some_and(|line| fits(format!("{line}{piece}").trim_end()) || lines.len() >= MAX_LABEL_LINES);
        match lines.last_mut() {
            Some(line) if joins => line.push_str(&piece),
            _ => lines.push(piece),
        }
    }
    lines.into_iter().map(|l| l.trim().to_string()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_wrap_at_their_breaks_to_the_slot_width() {
        crate::plots::register_embedded_font().unwrap();
        let style = TextStyle::from((FONT_FAMILY, 13).into_font());
        assert_eq!(wrap("typical", 200.0, &style), vec!["typical"]);
        assert_eq!(wrap("typical-lp1.5ms", 60.0, &style), vec!["typical-", "lp1.5ms"]);
        assert_eq!(wrap("a-b-c-d-e", 1.0, &style).len(), MAX_LABEL_LINES);
        assert_eq!(wrap("a-b-c-d-e", 1.0, &style).concat(), "a-b-c-d-e");
    }
}

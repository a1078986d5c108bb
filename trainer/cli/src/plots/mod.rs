//! PNG plots (plotters, bitmap backend): the training curve and, per movement, estimated vs true joint angle.
//!
//! Text is drawn with DejaVu Sans, embedded in the binary ([`register_embedded_font`]; the font and its licence are
//! in `trainer/cli/assets/fonts/`) and rasterised by plotters' `ab_glyph` feature: drawing needs no system library
//! and no installed font, and a plot has the same pixels on every machine.
//!
//! Each PNG is rendered in memory, written as an 8-bit palette PNG ([`palette_of`]) to a temporary file next to the
//! destination and renamed over it when complete ([`crate::output`]), so a failed plot leaves no partial file.

use std::collections::HashMap;
use std::fmt;
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::output::{commit_temporary, temporary_path_next_to, OutputError};
use trainer::lm::EpochRecord;

pub mod text_check;
pub mod ticks;

pub use ticks::{linear_tick_label, log_tick_label};

/// A plot could not be drawn or written.
#[derive(Debug)]
#[non_exhaustive]
pub enum PlotError {
    /// Nothing to plot (no epochs, no samples, or only non-finite values).
    NoData {
        /// The plot's destination.
        path: PathBuf,
    },
    /// plotters failed to draw or encode the image.
    Draw {
        /// The plot's destination.
        path: PathBuf,
        /// plotters' message.
        message: String,
    },
    /// The embedded font could not be registered with plotters: a bug (the file is not a font plotters reads).
    Font {
        /// The font file, in `trainer/cli/assets/fonts/`.
        file: &'static str,
        /// The family it was registered as.
        family: &'static str,
    },
    /// The file could not be written.
    Output(OutputError),
}

impl fmt::Display for PlotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PlotError::NoData { path } => write!(f, "nothing to plot in {}", path.display()),
            PlotError::Draw { path, message } => write!(f, "could not draw {}: {message}", path.display()),
            PlotError::Font { file, family } => write!(
                f,
                "bug: the embedded font {file} could not be registered as font family \"{family}\""
            ),
            PlotError::Output(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for PlotError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            PlotError::Output(e) => Some(e),
            _ => None,
        }
    }
}

impl From<OutputError> for PlotError {
    fn from(e: OutputError) -> Self {
        PlotError::Output(e)
    }
}

/// Width × height of every plot (pixels).
pub const PLOT_SIZE: (u32, u32) = (1200, 800);

/// Most points drawn per series; longer series are reduced to per-bucket min and max (the envelope stays exact).
const MAX_POINTS: usize = 4000;

/// The font family every text style of the plots names: plotters' own default (a bare font size, the mesh's tick
/// labels and the legend all ask for it), registered as the embedded font.
pub(crate) const FONT_FAMILY: &str = "sans-serif";

/// The embedded font's file name in `trainer/cli/assets/fonts/` (Bitstream Vera licence in `LICENSE-DejaVu.txt`).
const FONT_FILE: &str = "DejaVuSans.ttf";

/// DejaVu Sans 2.37, the font of every plot.
static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Registers the embedded font as [`FONT_FAMILY`] with plotters, once per process; every drawing calls this first
/// (plotters finds no font otherwise: there is no system font lookup).
pub(crate) fn register_embedded_font() -> Result<(), PlotError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let registered = *REGISTERED
        .get_or_init(|| plotters::style::register_font(FONT_FAMILY, FontStyle::Normal, FONT).is_ok());
    if registered {
        Ok(())
    } else {
        Err(PlotError::Font {
            file: FONT_FILE,
            family: FONT_FAMILY,
        })
    }
}

type DrawResult = Result<(), Box<dyn std::error::Error>>;

/// Renders with `draw` into an RGB buffer, then writes it as a palette PNG ([`write_palette_png`]) to a temporary
/// file renamed onto `path`.
fn render_png(
    path: &Path,
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> DrawResult,
) -> Result<(), PlotError> {
    render_png_sized(path, PLOT_SIZE, draw)
}

/// [`render_png`] at `size` pixels.
pub(crate) fn render_png_sized(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> DrawResult,
) -> Result<(), PlotError> {
    register_embedded_font()?;
    let rgb = render_rgb(size, draw).map_err(|e| PlotError::Draw {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let temp = temporary_path_next_to(path)?;
    match write_palette_png(&temp, &rgb, size) {
        Ok(()) => Ok(commit_temporary(&temp, path)?),
        Err(e) => {
            let _ = fs::remove_file(&temp);
            Err(PlotError::Draw {
                path: path.to_path_buf(),
                message: format!("PNG encoding failed: {e}"),
            })
        }
    }
}

/// The RGB pixels (row-major, 3 bytes a pixel) of `draw` on a `size` bitmap, the embedded font registered first
/// (as [`render_png_sized`] does before, to return its error as [`PlotError::Font`]).
fn render_rgb(
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> DrawResult,
) -> Result<Vec<u8>, Box<dyn std::error::Error>> {
    register_embedded_font()?;
    let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        draw(&root)?;
        root.present()?;
    }
    Ok(rgb)
}

/// The 256-colour palette of an RGB image and each pixel's index into it: the image's colours when it has at most
/// 256, otherwise its 256 most frequent colours, each pixel mapped to the nearest of them (squared RGB distance).
/// Plots are a few flat colours plus their anti-aliased edges, so the change is invisible and the file 5–7× smaller.
pub fn palette_of(rgb: &[u8]) -> (Vec<[u8; 3]>, Vec<u8>) {
    let mut counts: HashMap<[u8; 3], usize> = HashMap::new();
    for px in rgb.chunks_exact(3) {
        *counts.entry([px[0], px[1], px[2]]).or_default() += 1;
    }
    let mut by_count: Vec<([u8; 3], usize)> = counts.into_iter().collect();
    by_count.sort_unstable_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    let palette: Vec<[u8; 3]> = by_count.iter().take(256).map(|&(c, _)| c).collect();
    let distance = |a: [u8; 3], b: [u8; 3]| -> u32 {
        a.iter()
            .zip(&b)
            .map(|(&x, &y)| (i32::from(x) - i32::from(y)).unsigned_abs().pow(2))
            .sum()
    };
    let index_of: HashMap<[u8; 3], u8> = by_count
        .iter()
        .map(|&(c, _)| {
            let nearest = (0..palette.len())
                .min_by_key(|&k| distance(c, palette[k]))
                .unwrap_or(0);
            (c, nearest as u8)
        })
        .collect();
    let indices = rgb
        .chunks_exact(3)
        .map(|px| index_of[&[px[0], px[1], px[2]]])
        .collect();
    (palette, indices)
}

/// Writes an RGB image (row-major, 3 bytes a pixel) as an 8-bit palette PNG ([`palette_of`]), best compression.
fn write_palette_png(path: &Path, rgb: &[u8], size: (u32, u32)) -> Result<(), Box<dyn std::error::Error>> {
    let (palette, indices) = palette_of(rgb);
    let file = std::io::BufWriter::new(fs::File::create(path)?);
    let mut encoder = png::Encoder::new(file, size.0, size.1);
    encoder.set_color(png::ColorType::Indexed);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_palette(palette.concat());
    encoder.set_compression(png::Compression::Best);
    encoder.set_filter(png::FilterType::NoFilter);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(&indices)?;
    writer.finish()?;
    Ok(())
}

/// Rows at the bottom of a plot of the main job (training curve, movements) that hold its x-axis title and the
/// bottom margin, and nothing else: the tick labels end above them.
pub const X_TITLE_STRIP_ROWS: u32 = 32;

/// How many pixels are darker than mid-grey in the x-axis title strip of an RGB image (row-major, 3 bytes a pixel):
/// the bottom [`X_TITLE_STRIP_ROWS`] rows, the middle half of the width (the title is centred under the plot).
/// Zero when the title is missing: nothing else is drawn there.
pub fn x_axis_title_ink(rgb: &[u8], (width, height): (u32, u32)) -> usize {
    let (width, height) = (width as usize, height as usize);
    let rows = height.saturating_sub(X_TITLE_STRIP_ROWS as usize)..height;
    let columns = width / 4..width * 3 / 4;
    rows.flat_map(|y| columns.clone().map(move |x| 3 * (y * width + x)))
        .filter(|&i| rgb[i..i + 3].iter().map(|&c| u32::from(c)).sum::<u32>() < 3 * 128)
        .count()
}

/// [`x_axis_title_ink`] of a PNG file (8-bit palette, RGB or RGBA, as the plots are written).
pub fn png_x_axis_title_ink(path: &Path) -> Result<usize, Box<dyn std::error::Error>> {
    let mut decoder = png::Decoder::new(std::io::BufReader::new(fs::File::open(path)?));
    decoder.set_transformations(png::Transformations::EXPAND);
    let mut reader = decoder.read_info()?;
    let mut pixels = vec![0; reader.output_buffer_size()];
    let frame = reader.next_frame(&mut pixels)?;
    let pixels = &pixels[..frame.buffer_size()];
    let rgb: Vec<u8> = match (frame.color_type, frame.bit_depth) {
        (png::ColorType::Rgb, png::BitDepth::Eight) => pixels.to_vec(),
        (png::ColorType::Rgba, png::BitDepth::Eight) => pixels
            .chunks_exact(4)
            .flat_map(|px| [px[0], px[1], px[2]])
            .collect(),
        (colour, depth) => return Err(format!("{}: {colour:?} {depth:?} PNG", path.display()).into()),
    };
    Ok(x_axis_title_ink(&rgb, (frame.width, frame.height)))
}

/// Draws `points` as a line in `style` and enters it in the legend as `label` (a short line in the same colour,
/// 1 px wide).
fn labelled_line<DB, CT>(
    chart: &mut ChartContext<'_, DB, CT>,
    points: impl IntoIterator<Item = (f64, f64)>,
    style: ShapeStyle,
    label: &str,
) -> DrawResult
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
    CT: CoordTranslate<From = (f64, f64)>,
{
    let colour = style.color;
    chart
        .draw_series(LineSeries::new(points, style))?
        .label(label)
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], colour));
    Ok(())
}

/// The legend box of every plot.
fn draw_legend<'a, DB, CT>(chart: &mut ChartContext<'a, DB, CT>) -> DrawResult
where
    DB: DrawingBackend + 'a,
    DB::ErrorType: 'static,
    CT: CoordTranslate,
{
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

/// Reduces `(x, y)` to at most about [`MAX_POINTS`] points: for each bucket its min and max, in x order.
fn decimate(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    if points.len() <= MAX_POINTS {
        return points.to_vec();
    }
    let bucket = points.len().div_ceil(MAX_POINTS / 2);
    let mut out = Vec::with_capacity(MAX_POINTS + 2);
    for chunk in points.chunks(bucket) {
        let (mut lo, mut hi) = (chunk[0], chunk[0]);
        for &p in chunk {
            if p.1 < lo.1 {
                lo = p;
            }
            if p.1 > hi.1 {
                hi = p;
            }
        }
        if lo.0 <= hi.0 {
            out.push(lo);
            out.push(hi);
        } else {
            out.push(hi);
            out.push(lo);
        }
    }
    out
}

/// (min, max) of the finite values, widened when degenerate.
fn finite_range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if lo > hi {
        return None;
    }
    if hi - lo <= f64::EPSILON * hi.abs().max(1.0) {
        let pad = 0.5 * hi.abs().max(1e-12);
        return Some((lo - pad, hi + pad));
    }
    let pad = 0.05 * (hi - lo);
    Some((lo - pad, hi + pad))
}

/// The training curve: train and validation MSE (rad², log scale) vs epoch, the best epoch marked.
pub fn plot_training_curve(
    path: &Path,
    title: &str,
    curve: &[EpochRecord],
    best_epoch: usize,
) -> Result<(), PlotError> {
    let plot = TrainingCurvePlot::new(curve, best_epoch).ok_or_else(|| PlotError::NoData {
        path: path.to_path_buf(),
    })?;
    render_png(path, |root| plot.draw(root, title, "epoch"))
}

/// The training curve's axes and series, ready to draw.
struct TrainingCurvePlot {
    epochs: (f64, f64),
    mse_rad2: (f64, f64),
    best_epoch: usize,
    train: Vec<(f64, f64)>,
    validation: Vec<(f64, f64)>,
}

impl TrainingCurvePlot {
    /// The axes and the (decimated) series of `curve`; `None` without an epoch or a positive finite MSE.
    fn new(curve: &[EpochRecord], best_epoch: usize) -> Option<Self> {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        let values = curve
            .iter()
            .flat_map(|p| [p.train_mse_rad2, p.validation_mse_rad2])
            .filter(|&v| positive(v));
        let (mut lo, mut hi) = (f64::INFINITY, 0.0_f64);
        for v in values {
            lo = lo.min(v);
            hi = hi.max(v);
        }
        if curve.is_empty() || lo > hi {
            return None;
        }
        let first_epoch = curve.iter().map(|p| p.epoch).min().unwrap_or(0);
        let last_epoch = curve
            .iter()
            .map(|p| p.epoch)
            .max()
            .unwrap_or(1)
            .max(first_epoch + 1);
        let series = |f: fn(&EpochRecord) -> f64| -> Vec<(f64, f64)> {
            let points: Vec<(f64, f64)> = curve
                .iter()
                .filter(|p| positive(f(p)))
                .map(|p| (p.epoch as f64, f(p)))
                .collect();
            decimate(&points)
        };
        Some(TrainingCurvePlot {
            epochs: (first_epoch as f64, last_epoch as f64),
            mse_rad2: (lo / 2.0, hi * 2.0),
            best_epoch,
            train: series(|p| p.train_mse_rad2),
            validation: series(|p| p.validation_mse_rad2),
        })
    }

    /// Draws the plot captioned `title`, its x axis titled `x_title`.
    fn draw<DB>(&self, root: &DrawingArea<DB, Shift>, title: &str, x_title: &str) -> DrawResult
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        let (y_lo, y_hi) = self.mse_rad2;
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(root)
            .margin(20)
            .caption(title, (FONT_FAMILY, 24))
            .x_label_area_size(45)
            .y_label_area_size(90)
            .build_cartesian_2d(self.epochs.0..self.epochs.1, (y_lo..y_hi).log_scale())?;
        chart
            .configure_mesh()
            .x_desc(x_title)
            .y_desc("MSE (rad²)")
            .x_label_formatter(&|v| linear_tick_label(*v, self.epochs.1 - self.epochs.0))
            .y_label_formatter(&|v| log_tick_label(*v, y_lo, y_hi))
            .draw()?;
        let best = self.best_epoch as f64;
        labelled_line(
            &mut chart,
            [(best, y_lo), (best, y_hi)],
            BLACK.mix(0.4).stroke_width(1),
            &format!("best epoch {}", self.best_epoch),
        )?;
        labelled_line(
            &mut chart,
            self.train.iter().copied(),
            BLUE.stroke_width(2),
            "training",
        )?;
        labelled_line(
            &mut chart,
            self.validation.iter().copied(),
            RED.stroke_width(2),
            "validation",
        )?;
        draw_legend(&mut chart)
    }
}

/// One movement: true and estimated angle (degrees from upright, x1 − π, SPEC §1.2) vs time on the upper panel,
/// the error (true − estimated, degrees) on the lower panel.
pub fn plot_movement(
    path: &Path,
    title: &str,
    time_s: &[f64],
    true_rad: &[f64],
    estimate_rad: &[f64],
) -> Result<(), PlotError> {
    plot_two_angles(
        path,
        title,
        time_s,
        (true_rad, estimate_rad),
        ["true", "estimated", "error (°)"],
    )
}

/// [`plot_movement`] with its own names: `labels` are the first series', the second's and the error axis's (the
/// error is first − second).
pub fn plot_two_angles(
    path: &Path,
    title: &str,
    time_s: &[f64],
    (true_rad, estimate_rad): (&[f64], &[f64]),
    labels: [&str; 3],
) -> Result<(), PlotError> {
    let plot = two_angles_plot(time_s, (true_rad, estimate_rad)).ok_or_else(|| PlotError::NoData {
        path: path.to_path_buf(),
    })?;
    render_png(path, |root| plot.draw(root, title, labels))
}

/// The axes and decimated series of [`plot_two_angles`]; `None` without a finite sample.
fn two_angles_plot(time_s: &[f64], (true_rad, estimate_rad): (&[f64], &[f64])) -> Option<TwoAnglesPlot> {
    let n = time_s.len().min(true_rad.len()).min(estimate_rad.len());
    if n == 0 {
        return None;
    }
    let from_upright_deg = |x: f64| (x - std::f64::consts::PI).to_degrees();
    let truth: Vec<(f64, f64)> = (0..n)
        .map(|i| (time_s[i], from_upright_deg(true_rad[i])))
        .collect();
    let estimate: Vec<(f64, f64)> = (0..n)
        .map(|i| (time_s[i], from_upright_deg(estimate_rad[i])))
        .collect();
    let error: Vec<(f64, f64)> = (0..n)
        .map(|i| (time_s[i], (true_rad[i] - estimate_rad[i]).to_degrees()))
        .collect();
    let (t_lo, t_hi) = finite_range(time_s[..n].iter().copied())?;
    let angle_range = finite_range(truth.iter().chain(&estimate).map(|p| p.1))?;
    let error_range = finite_range(error.iter().map(|p| p.1)).unwrap_or((-1.0, 1.0));
    Some(TwoAnglesPlot {
        time_s: (t_lo, t_hi),
        angle_deg: angle_range,
        error_deg: error_range,
        truth: decimate(&truth),
        estimate: decimate(&estimate),
        error: decimate(&error),
    })
}

/// [`plot_two_angles`]'s axes and (decimated) series, ready to draw.
struct TwoAnglesPlot {
    time_s: (f64, f64),
    angle_deg: (f64, f64),
    error_deg: (f64, f64),
    truth: Vec<(f64, f64)>,
    estimate: Vec<(f64, f64)>,
    error: Vec<(f64, f64)>,
}

impl TwoAnglesPlot {
    fn draw<DB>(&self, root: &DrawingArea<DB, Shift>, title: &str, labels: [&str; 3]) -> DrawResult
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        let (t_lo, t_hi) = self.time_s;
        let (angle_range, error_range) = (self.angle_deg, self.error_deg);
        let (truth, estimate, error) = (&self.truth, &self.estimate, &self.error);
        root.fill(&WHITE)?;
        let (upper, lower) = root.split_vertically(root.dim_in_pixel().1 * 3 / 5);
        let time_label = move |v: &f64| linear_tick_label(*v, t_hi - t_lo);
        let angle_label = move |v: &f64| linear_tick_label(*v, angle_range.1 - angle_range.0);
        let error_label = move |v: &f64| linear_tick_label(*v, error_range.1 - error_range.0);

        let mut chart = ChartBuilder::on(&upper)
            .margin(15)
            .margin_left(25)
            .caption(title, (FONT_FAMILY, 26))
            .x_label_area_size(35)
            .y_label_area_size(95)
            .build_cartesian_2d(t_lo..t_hi, angle_range.0..angle_range.1)?;
        chart
            .configure_mesh()
            .y_desc("joint angle from upright (°)")
            .x_label_formatter(&time_label)
            .y_label_formatter(&angle_label)
            .draw()?;
        labelled_line(
            &mut chart,
            truth.iter().copied(),
            BLACK.stroke_width(2),
            labels[0],
        )?;
        labelled_line(
            &mut chart,
            estimate.iter().copied(),
            RED.stroke_width(1),
            labels[1],
        )?;
        draw_legend(&mut chart)?;

        let mut chart = ChartBuilder::on(&lower)
            .margin(15)
            .margin_left(25)
            .x_label_area_size(45)
            .y_label_area_size(95)
            .build_cartesian_2d(t_lo..t_hi, error_range.0..error_range.1)?;
        chart
            .configure_mesh()
            .x_desc("time (s)")
            .y_desc(labels[2])
            .x_label_formatter(&time_label)
            .y_label_formatter(&error_label)
            .draw()?;
        chart.draw_series(LineSeries::new(error.iter().copied(), BLUE.stroke_width(1)))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests;

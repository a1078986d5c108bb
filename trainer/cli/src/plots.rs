//! PNG plots (plotters, bitmap backend): the training curve and, per movement, estimated vs true joint angle.
//!
//! Text is drawn with plotters' `ttf` feature, which finds a system font through fontconfig (DejaVu Sans on Debian:
//! `fonts-dejavu-core`). On a machine without any font the plot is still written, without text (captions, tick
//! labels and legends are left out) — a plot must never fail a run for lack of a font.
//!
//! Each PNG is rendered in memory, written as an 8-bit palette PNG ([`palette_of`]) to a temporary file next to the
//! destination and renamed over it when complete ([`crate::output`]), so a failed plot leaves no partial file.

use std::collections::HashMap;
use std::fmt;
use std::fs;
use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::output::{commit_temporary, temporary_path_next_to, OutputError};
use trainer::lm::EpochRecord;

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
    /// The file could not be written.
    Output(OutputError),
}

impl fmt::Display for PlotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PlotError::NoData { path } => write!(f, "nothing to plot in {}", path.display()),
            PlotError::Draw { path, message } => write!(f, "could not draw {}: {message}", path.display()),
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

type DrawResult = Result<(), Box<dyn std::error::Error>>;

/// Renders with `draw` into an RGB buffer, first with text and, if that fails (no font), without; then writes it
/// as a palette PNG ([`write_palette_png`]) to a temporary file renamed onto `path`.
fn render_png(
    path: &Path,
    draw: impl Fn(&DrawingArea<BitMapBackend<'_>, Shift>, bool) -> DrawResult,
) -> Result<(), PlotError> {
    render_png_sized(path, PLOT_SIZE, draw)
}

/// [`render_png`] at `size` pixels.
pub(crate) fn render_png_sized(
    path: &Path,
    size: (u32, u32),
    draw: impl Fn(&DrawingArea<BitMapBackend<'_>, Shift>, bool) -> DrawResult,
) -> Result<(), PlotError> {
    let mut last_error = String::new();
    for with_text in [true, false] {
        let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
        let drawn = {
            let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
            draw(&root, with_text).and_then(|()| root.present().map_err(|e| e.into()))
        };
        if let Err(e) = drawn {
            last_error = e.to_string();
            continue;
        }
        let temp = temporary_path_next_to(path)?;
        return match write_palette_png(&temp, &rgb, size) {
            Ok(()) => Ok(commit_temporary(&temp, path)?),
            Err(e) => {
                let _ = fs::remove_file(&temp);
                Err(PlotError::Draw {
                    path: path.to_path_buf(),
                    message: format!("PNG encoding failed: {e}"),
                })
            }
        };
    }
    Err(PlotError::Draw {
        path: path.to_path_buf(),
        message: last_error,
    })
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

/// Draws `points` as a line in `style`; with text, also enters it in the legend as `label` (a short line in the
/// same colour, 1 px wide).
fn labelled_line<DB, CT>(
    chart: &mut ChartContext<'_, DB, CT>,
    points: impl IntoIterator<Item = (f64, f64)>,
    style: ShapeStyle,
    label: &str,
    with_text: bool,
) -> DrawResult
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
    CT: CoordTranslate<From = (f64, f64)>,
{
    let series = chart.draw_series(LineSeries::new(points, style))?;
    if with_text {
        let colour = style.color;
        series
            .label(label)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], colour));
    }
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
        return Err(PlotError::NoData {
            path: path.to_path_buf(),
        });
    }
    let (y_lo, y_hi) = (lo / 2.0, hi * 2.0);
    let first_epoch = curve.iter().map(|p| p.epoch).min().unwrap_or(0);
    let last_epoch = curve
        .iter()
        .map(|p| p.epoch)
        .max()
        .unwrap_or(1)
        .max(first_epoch + 1);
    let series = |f: fn(&EpochRecord) -> f64| -> Vec<(f64, f64)> {
        curve
            .iter()
            .filter(|p| positive(f(p)))
            .map(|p| (p.epoch as f64, f(p)))
            .collect()
    };
    let train = decimate(&series(|p| p.train_mse_rad2));
    let validation = decimate(&series(|p| p.validation_mse_rad2));
    render_png(path, |root, with_text| {
        root.fill(&WHITE)?;
        let mut builder = ChartBuilder::on(root);
        builder.margin(20);
        if with_text {
            builder
                .caption(title, ("sans-serif", 24))
                .x_label_area_size(45)
                .y_label_area_size(90);
        }
        let mut chart =
            builder.build_cartesian_2d(first_epoch as f64..last_epoch as f64, (y_lo..y_hi).log_scale())?;
        let mut mesh = chart.configure_mesh();
        if with_text {
            mesh.x_desc("epoch")
                .y_desc("MSE (rad²)")
                .x_label_formatter(&|v| format!("{v:.0}"))
                .y_label_formatter(&|v| format!("{v:.0e}"));
        } else {
            mesh.x_labels(0).y_labels(0);
        }
        mesh.draw()?;
        labelled_line(
            &mut chart,
            [(best_epoch as f64, y_lo), (best_epoch as f64, y_hi)],
            BLACK.mix(0.4).stroke_width(1),
            &format!("best epoch {best_epoch}"),
            with_text,
        )?;
        labelled_line(
            &mut chart,
            train.iter().copied(),
            BLUE.stroke_width(2),
            "training",
            with_text,
        )?;
        labelled_line(
            &mut chart,
            validation.iter().copied(),
            RED.stroke_width(2),
            "validation",
            with_text,
        )?;
        if with_text {
            draw_legend(&mut chart)?;
        }
        Ok(())
    })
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
    let n = time_s.len().min(true_rad.len()).min(estimate_rad.len());
    if n == 0 {
        return Err(PlotError::NoData {
            path: path.to_path_buf(),
        });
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
    let (t_lo, t_hi) = finite_range(time_s[..n].iter().copied()).ok_or_else(|| PlotError::NoData {
        path: path.to_path_buf(),
    })?;
    let angle_range =
        finite_range(truth.iter().chain(&estimate).map(|p| p.1)).ok_or_else(|| PlotError::NoData {
            path: path.to_path_buf(),
        })?;
    let error_range = finite_range(error.iter().map(|p| p.1)).unwrap_or((-1.0, 1.0));
    let (truth, estimate, error) = (decimate(&truth), decimate(&estimate), decimate(&error));
    render_png(path, |root, with_text| {
        root.fill(&WHITE)?;
        let (upper, lower) = root.split_vertically(PLOT_SIZE.1 * 3 / 5);
        let mut builder = ChartBuilder::on(&upper);
        builder.margin(15).margin_left(25);
        if with_text {
            builder
                .caption(title, ("sans-serif", 26))
                .x_label_area_size(35)
                .y_label_area_size(95);
        }
        let mut chart = builder.build_cartesian_2d(t_lo..t_hi, angle_range.0..angle_range.1)?;
        let mut mesh = chart.configure_mesh();
        let angle_span = angle_range.1 - angle_range.0;
        let angle_label = move |v: &f64| tick_label(*v, angle_span, false);
        let error_span = error_range.1 - error_range.0;
        let error_label = move |v: &f64| tick_label(*v, error_span, true);
        if with_text {
            mesh.y_desc("joint angle from upright (°)")
                .y_label_formatter(&angle_label);
        } else {
            mesh.x_labels(0).y_labels(0);
        }
        mesh.draw()?;
        labelled_line(
            &mut chart,
            truth.iter().copied(),
            BLACK.stroke_width(2),
            labels[0],
            with_text,
        )?;
        labelled_line(
            &mut chart,
            estimate.iter().copied(),
            RED.stroke_width(1),
            labels[1],
            with_text,
        )?;
        if with_text {
            draw_legend(&mut chart)?;
        }

        let mut builder = ChartBuilder::on(&lower);
        builder.margin(15).margin_left(25);
        if with_text {
            builder.x_label_area_size(45).y_label_area_size(95);
        }
        let mut chart = builder.build_cartesian_2d(t_lo..t_hi, error_range.0..error_range.1)?;
        let mut mesh = chart.configure_mesh();
        if with_text {
            mesh.x_desc("time (s)")
                .y_desc(labels[2])
                .y_label_formatter(&error_label);
        } else {
            mesh.x_labels(0).y_labels(0);
        }
        mesh.draw()?;
        chart.draw_series(LineSeries::new(error.iter().copied(), BLUE.stroke_width(1)))?;
        Ok(())
    })
}

/// An axis tick's label: 0 for a value that is zero up to rounding of the tick arithmetic (which otherwise prints as
/// `2.2e-19`), else as many decimals as the axis span needs, or scientific notation.
fn tick_label(v: f64, span: f64, scientific: bool) -> String {
    let span = span.abs();
    if v.abs() <= span * 1e-9 {
        return "0".to_string();
    }
    if scientific {
        return format!("{v:.1e}");
    }
    let decimals = if span >= 10.0 {
        0
    } else {
        // One decimal for a span of 1–10, two for 0.1–1, …
        (1.0 - span.log10().floor()).clamp(1.0, 9.0) as usize
    };
    format!("{v:.decimals$}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_labels_show_zero_as_zero_and_enough_decimals() {
        assert_eq!(tick_label(2.2e-19, 90.0, false), "0");
        assert_eq!(tick_label(-1.3e-20, 0.004, true), "0");
        assert_eq!(tick_label(45.0, 90.0, false), "45");
        assert_eq!(tick_label(2.5, 5.0, false), "2.5");
        assert_eq!(tick_label(0.25, 0.5, false), "0.25");
        assert_eq!(tick_label(0.0015, 0.004, true), "1.5e-3");
    }

    /// The file decodes as an 8-bit palette PNG of [`PLOT_SIZE`] with more than one colour used.
    fn is_png(path: &Path) -> bool {
        let decoder = png::Decoder::new(std::io::BufReader::new(fs::File::open(path).unwrap()));
        let mut reader = decoder.read_info().unwrap();
        let mut indices = vec![0; reader.output_buffer_size()];
        let frame = reader.next_frame(&mut indices).unwrap();
        let info = reader.info();
        let used: std::collections::HashSet<u8> = indices[..frame.buffer_size()].iter().copied().collect();
        (info.width, info.height) == PLOT_SIZE
            && info.color_type == png::ColorType::Indexed
            && info.bit_depth == png::BitDepth::Eight
            && used.len() > 1
    }

    #[test]
    fn palette_is_exact_up_to_256_colours_and_nearest_beyond() {
        // 256 distinct colours, each on two pixels: every pixel keeps its colour.
        let rgb: Vec<u8> = (0..512u32)
            .flat_map(|k| {
                let c = (k % 256) as u8;
                [c, 255 - c, c / 2]
            })
            .collect();
        let (palette, indices) = palette_of(&rgb);
        assert_eq!(palette.len(), 256);
        for (px, &i) in rgb.chunks_exact(3).zip(&indices) {
            assert_eq!(palette[usize::from(i)], [px[0], px[1], px[2]]);
        }
        // One rare colour beyond 256: it maps to its nearest palette entry, the rest stay exact.
        let mut more = rgb.clone();
        more.extend_from_slice(&[1, 253, 1]);
        let (palette, indices) = palette_of(&more);
        assert_eq!(palette.len(), 256);
        assert_eq!(palette[usize::from(*indices.last().unwrap())], [2, 253, 1]);
        for (px, &i) in rgb.chunks_exact(3).zip(&indices) {
            assert_eq!(palette[usize::from(i)], [px[0], px[1], px[2]]);
        }
    }

    fn only_file(dir: &Path) -> Vec<String> {
        fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect()
    }

    #[test]
    fn training_curve_writes_a_png_and_nothing_else() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("training_curve.png");
        let curve: Vec<EpochRecord> = (1..=50)
            .map(|e| EpochRecord {
                epoch: e,
                train_mse_rad2: 1.0 / (e * e) as f64,
                validation_mse_rad2: 1.2 / (e * e) as f64,
                test_mse_rad2: 1.1 / (e * e) as f64,
                mu: 1e-3,
                gradient: 1.0,
            })
            .collect();
        plot_training_curve(&path, "curve", &curve, 44).unwrap();
        assert!(is_png(&path));
        assert_eq!(only_file(dir.path()), vec!["training_curve.png".to_string()]);
    }

    #[test]
    fn empty_curve_is_no_data_and_writes_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.png");
        assert!(matches!(
            plot_training_curve(&path, "empty", &[], 0),
            Err(PlotError::NoData { .. })
        ));
        assert!(only_file(dir.path()).is_empty());
    }

    #[test]
    fn movement_plot_handles_long_series() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("movement.png");
        let n = 20_000;
        let t: Vec<f64> = (0..n).map(|i| i as f64 * 1e-3).collect();
        let truth: Vec<f64> = t.iter().map(|t| std::f64::consts::PI + 0.7 * t.sin()).collect();
        let est: Vec<f64> = truth
            .iter()
            .enumerate()
            .map(|(i, x)| x + 1e-5 * ((i % 7) as f64 - 3.0))
            .collect();
        plot_movement(&path, "angle_sin_stiff_sin", &t, &truth, &est).unwrap();
        assert!(is_png(&path));
        assert_eq!(only_file(dir.path()).len(), 1);
    }

    #[test]
    fn decimation_keeps_the_envelope() {
        let points: Vec<(f64, f64)> = (0..100_000)
            .map(|i| (i as f64, ((i * 7919) % 1000) as f64))
            .collect();
        let reduced = decimate(&points);
        assert!(reduced.len() <= MAX_POINTS + 2);
        let max = reduced.iter().map(|p| p.1).fold(f64::MIN, f64::max);
        let min = reduced.iter().map(|p| p.1).fold(f64::MAX, f64::min);
        assert_eq!((min, max), (0.0, 999.0));
        assert!(reduced.windows(2).all(|w| w[0].0 <= w[1].0));
    }
}

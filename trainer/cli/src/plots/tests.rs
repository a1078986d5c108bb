use super::*;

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

fn falling_curve() -> Vec<EpochRecord> {
    (1..=50)
        .map(|e| EpochRecord {
            epoch: e,
            train_mse_rad2: 1.0 / (e * e) as f64,
            validation_mse_rad2: 1.2 / (e * e) as f64,
            test_mse_rad2: 1.1 / (e * e) as f64,
            mu: 1e-3,
            gradient: 1.0,
        })
        .collect()
}

#[test]
fn embedded_font_is_registered_as_the_family_plotters_defaults_to() {
    register_embedded_font().unwrap();
    assert_eq!(FontFamily::SansSerif.as_str(), FONT_FAMILY);
    let font = FontDesc::new(FontFamily::SansSerif, 20.0, FontStyle::Normal);
    let ((x0, y0), (x1, y1)) = font.layout_box("epoch").unwrap();
    assert!(x1 - x0 > 20 && y1 - y0 > 10, "{:?}", ((x0, y0), (x1, y1)));
}

#[test]
fn x_axis_title_puts_dark_pixels_in_the_title_strip_and_nothing_else_does() {
    let plot = TrainingCurvePlot::new(&falling_curve(), 44).unwrap();
    let titled = render_rgb(PLOT_SIZE, |root| plot.draw(root, "curve", "epoch")).unwrap();
    let untitled = render_rgb(PLOT_SIZE, |root| plot.draw(root, "curve", "")).unwrap();
    let ink = x_axis_title_ink(&titled, PLOT_SIZE);
    assert!(ink >= 30, "{ink} dark pixels in the x-axis title strip");
    assert_eq!(x_axis_title_ink(&untitled, PLOT_SIZE), 0);
}

#[test]
fn plots_are_the_same_pixels_every_time() {
    let plot = TrainingCurvePlot::new(&falling_curve(), 44).unwrap();
    let draw = || render_rgb(PLOT_SIZE, |root| plot.draw(root, "curve", "epoch")).unwrap();
    assert!(draw() == draw());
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
    plot_training_curve(&path, "curve", &falling_curve(), 44).unwrap();
    assert!(is_png(&path));
    assert!(png_x_axis_title_ink(&path).unwrap() >= 30);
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
    assert!(png_x_axis_title_ink(&path).unwrap() >= 30);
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

/// `draw` on an SVG of `size`, as a string.
fn svg_of(size: (u32, u32), draw: impl FnOnce(&DrawingArea<SVGBackend<'_>, Shift>) -> DrawResult) -> String {
    register_embedded_font().unwrap();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        draw(&root).unwrap();
        root.present().unwrap();
    }
    svg
}

fn assert_text_fits(what: &str, svg: &str) {
    let problems = text_check::check_svg_text(svg);
    assert!(
        problems.is_empty(),
        "{what}:\n{}",
        problems.iter().map(|p| format!("  {p}\n")).collect::<String>()
    );
}

#[test]
fn the_training_curves_text_fits_and_does_not_overlap() {
    for (curve, best) in [(falling_curve(), 44), (falling_curve()[..3].to_vec(), 2)] {
        let plot = TrainingCurvePlot::new(&curve, best).unwrap();
        let svg = svg_of(PLOT_SIZE, |root| {
            plot.draw(root, "bio-inspired, seed 0: training curve", "epoch")
        });
        assert_text_fits("training curve", &svg);
    }
}

#[test]
fn a_movement_plots_text_fits_and_does_not_overlap() {
    // Angles of ±80° (the y-axis title beside three-character labels), errors from 1e-5° to 1°.
    for error_scale in [1e-7, 1e-4, 1e-2] {
        let t: Vec<f64> = (0..20_000).map(|i| i as f64 * 1e-3).collect();
        let truth: Vec<f64> = t
            .iter()
            .map(|t| std::f64::consts::PI + 1.4 * (0.3 * t).sin())
            .collect();
        let estimate: Vec<f64> = truth
            .iter()
            .enumerate()
            .map(|(i, x)| x + error_scale * ((i % 13) as f64 - 6.0))
            .collect();
        let plot = two_angles_plot(&t, (&truth, &estimate)).unwrap();
        let svg = svg_of(PLOT_SIZE, |root| {
            plot.draw(
                root,
                "angle_step_stiff_step on the bio estimate: pd (f32), observer-40hz, typical sensors",
                ["reference x1d", "joint angle x1", "x1d − x1 (°)"],
            )
        });
        assert_text_fits(&format!("movement plot, error scale {error_scale}"), &svg);
    }
}

#[test]
fn a_clipped_title_fails_the_text_check() {
    let plot = TrainingCurvePlot::new(&falling_curve(), 44).unwrap();
    let title = "a caption far too long to fit in the width of the image: the movement, the set, the controller, its filter, \
                 the sensors, the seed and every parameter of the run, which is what the check is for";
    let svg = svg_of(PLOT_SIZE, |root| plot.draw(root, title, "epoch"));
    let problems = text_check::check_svg_text(&svg);
    assert!(
        problems
            .iter()
            .any(|p| matches!(p, text_check::TextProblem::Outside { text, .. } if text.text == title)),
        "{problems:?}"
    );
}

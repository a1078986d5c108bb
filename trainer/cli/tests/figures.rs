//! Every figure kind's text, checked as a reader sees it (`insideout_cli::plots::text_check`): inside the image,
//! no two labels over each other. The sweep figures are drawn from the committed sweeps (every study's chart, with
//! real data), and the committed figures in docs/ are checked as they are.

use std::path::{Path, PathBuf};

use insideout_cli::plots::text_check::check_svg_text;
use insideout_cli::sweep::report::write_report;

fn docs() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs")
}

fn problems_of(svg: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(svg).unwrap_or_else(|e| panic!("{}: {e}", svg.display()));
    check_svg_text(&text)
        .into_iter()
        .map(|p| format!("{}: {p}", svg.display()))
        .collect()
}

fn svgs_in(dir: &Path) -> Vec<PathBuf> {
    let mut svgs: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "svg"))
        .collect();
    svgs.sort();
    svgs
}

#[test]
fn every_sweep_figure_drawn_from_the_committed_sweeps_has_its_text_inside_and_apart() {
    let sweeps = docs().join("sweeps");
    let dirs: Vec<PathBuf> = [
        "babbling",
        "hidden",
        "frequency",
        "plant",
        "high-stiffness",
        "sensors",
        "closed-loop-sensors",
    ]
    .iter()
    .map(|d| sweeps.join(d))
    .collect();
    let dirs: Vec<&Path> = dirs.iter().map(PathBuf::as_path).collect();
    let out = tempfile::tempdir().unwrap();
    let outcome = write_report(&dirs, out.path(), None, None).unwrap();
    assert!(outcome.plot_errors.is_empty(), "{:?}", outcome.plot_errors);
    let svgs = svgs_in(out.path());
    let names: Vec<String> = svgs
        .iter()
        .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    for expected in [
        "babbling_mae",
        "hidden_mae",
        "frequency_mae",
        "plant_mae",
        "high-stiffness_mae",
        "sensors_mae",
        "sensors-noise_mae",
        "closed-loop_tracking",
        "closed-loop_ratio",
    ] {
        assert!(
            names.iter().any(|n| n == expected),
            "{expected} not drawn: {names:?}"
        );
    }
    let problems: Vec<String> = svgs.iter().flat_map(|p| problems_of(p)).collect();
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn the_committed_report_figures_have_their_text_inside_and_apart() {
    let svgs = svgs_in(&docs().join("sweeps/report"));
    assert!(!svgs.is_empty());
    let problems: Vec<String> = svgs.iter().flat_map(|p| problems_of(p)).collect();
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

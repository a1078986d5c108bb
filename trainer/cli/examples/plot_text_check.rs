//! Checks that PNG plots have their text: each file named on the command line must have dark pixels in its x-axis
//! title strip ([`insideout_cli::plots::x_axis_title_ink`]), where nothing but the title is drawn. Exits 1 if one
//! has none (or does not decode), 2 without a file. Run by `trainer/cli/check-no-system-fonts.sh`.

use std::path::Path;
use std::process::ExitCode;

use insideout_cli::plots::png_x_axis_title_ink;

/// Fewest dark pixels that count as a title: "epoch" or "time (s)" in the 12 px axis font has some 60.
const MIN_TITLE_INK: usize = 20;

fn main() -> ExitCode {
    let paths: Vec<_> = std::env::args_os().skip(1).collect();
    if paths.is_empty() {
        eprintln!("usage: plot_text_check PLOT.png...");
        return ExitCode::from(2);
    }
    let mut all_titled = true;
    for path in paths.iter().map(Path::new) {
        match png_x_axis_title_ink(path) {
            Ok(ink) if ink >= MIN_TITLE_INK => {
                println!("{}: {ink} dark pixels in the x-axis title strip", path.display());
            }
            Ok(ink) => {
                eprintln!(
                    "{}: {ink} dark pixels in the x-axis title strip (at least {MIN_TITLE_INK} expected): no text",
                    path.display()
                );
                all_titled = false;
            }
            Err(e) => {
                eprintln!("{}: {e}", path.display());
                all_titled = false;
            }
        }
    }
    if all_titled {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}

//! Our values beside the paper's (SPEC §7.2, read off its figures), and where they differ beyond reading error.

use std::fmt::Write as _;

use crate::sweep::paper::{published_curve_notes, published_values};
use crate::sweep::plan::Experiment;
use crate::sweep::summary::{format_deg, SummaryRow};

/// The table of our values beside the paper's, and the paper's all-movement values beside our means.
pub fn paper_comparison(rows: &[SummaryRow]) -> String {
    let mut out = String::new();
    let mut header_done = false;
    for p in published_values() {
        let Some(ours) = rows.iter().find(|r| {
            r.experiment == p.experiment && r.value == p.value && r.set == p.set && r.movement == p.movement
        }) else {
            continue;
        };
        if !header_done {
            out.push_str("| experiment | value | set | movement | paper MAE ° | ours MAE ° (mean ± SD, N) | ours / paper |\n");
            out.push_str("|---|---|---|---|---|---|---|\n");
            header_done = true;
        }
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} | {} ± {} ({}) | {:.2} |",
            p.experiment,
            ours.value_label,
            p.set,
            p.movement,
            format_deg(p.mae_deg),
            format_deg(ours.mae_deg.mean),
            format_deg(ours.mae_deg.sd),
            ours.trials,
            ours.mae_deg.mean / p.mae_deg
        );
    }
    let mut experiments: Vec<Experiment> = rows.iter().map(|r| r.experiment).collect();
    experiments.dedup();
    for experiment in experiments {
        let notes = published_curve_notes(experiment);
        if notes.is_empty() {
            continue;
        }
        let _ = writeln!(out, "\nPaper values given for all movements together (`{experiment}`, SPEC §7.2), beside our mean over movements:\n");
        out.push_str("| value | set | paper MAE ° | ours, mean over movements ° |\n|---|---|---|---|\n");
        for (value, set, paper) in notes {
            let ours: Vec<f64> = rows
                .iter()
                .filter(|r| r.experiment == experiment && (r.value_label == *value || *value == "*"))
                .filter(|r| set.split(" / ").any(|s| s == r.set.cli_name()))
                .map(|r| r.mae_deg.mean)
                .collect();
            let cell = if ours.is_empty() {
                "—".to_string()
            } else if *value == "*" {
                let lo = ours.iter().cloned().fold(f64::INFINITY, f64::min);
                let hi = ours.iter().cloned().fold(0.0, f64::max);
                format!("{}–{}", format_deg(lo), format_deg(hi))
            } else {
                format_deg(ours.iter().sum::<f64>() / ours.len() as f64)
            };
            let _ = writeln!(out, "| {value} | {set} | {paper} | {cell} |");
        }
    }
    out
}

/// Ours / paper beyond this factor (either way) is a difference, not figure-reading error (SPEC §7.2: ±10–30 %).
pub const DIFFERENCE_FACTOR: f64 = 1.5;

/// The paper comparisons where ours / paper lies outside [1/[`DIFFERENCE_FACTOR`], [`DIFFERENCE_FACTOR`]].
pub fn differences(rows: &[SummaryRow]) -> String {
    let mut out = String::new();
    let mut compared = 0;
    for p in published_values() {
        let Some(ours) = rows.iter().find(|r| {
            r.experiment == p.experiment && r.value == p.value && r.set == p.set && r.movement == p.movement
        }) else {
            continue;
        };
        compared += 1;
        let ratio = ours.mae_deg.mean / p.mae_deg;
        if (1.0 / DIFFERENCE_FACTOR..=DIFFERENCE_FACTOR).contains(&ratio) {
            continue;
        }
        let _ = writeln!(
            out,
            "- {} {} {} {}: ours {} ± {} (N = {}) vs the paper's {}: {:.2}×",
            p.experiment,
            ours.value_label,
            p.set,
            p.movement,
            format_deg(ours.mae_deg.mean),
            format_deg(ours.mae_deg.sd),
            ours.trials,
            format_deg(p.mae_deg),
            ratio
        );
    }
    if compared == 0 {
        return "(no value of the paper to compare with yet)\n".to_string();
    }
    if out.is_empty() {
        let _ = writeln!(
            out,
            "All {compared} compared values lie within {DIFFERENCE_FACTOR}× of the paper's."
        );
    } else {
        out.insert_str(
            0,
            &format!(
                "Of {compared} values compared, these lie more than {DIFFERENCE_FACTOR}× from the paper's (beyond the \
                 ±10–30 % of reading its figures):\n\n"
            ),
        );
    }
    out
}

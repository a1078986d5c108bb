//! `docs/results.md`: the report written as Markdown.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use estimator::StopReason;

use super::claims::claims;
use super::compare::{differences, paper_comparison};
use super::runs::RunRecord;
use crate::sweep::paper::PUBLISHED_BEST_EPOCHS;
use crate::sweep::plan::{Experiment, SweepValue};
use crate::sweep::records::{NetworkResult, TrialResult};
use crate::sweep::summary::{summary_markdown, SummaryRow};

/// Per experiment: trials merged, the mean trial time, and the projected wall time of the full-N sweep; then the
/// same from the trials of the current engine ([`trainer::lm::ENGINE`]) alone, with what is left to run at its pace.
fn time_table(trials: &[TrialResult], runs: &[RunRecord]) -> String {
    let parallel = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut out = format!(
        "| experiment | trials merged | of the full N | mean trial time (s) | projected full-N wall time on {parallel} cores | \
         trials of {engine} (mean s) | full N at that pace | left to run at that pace | CPU s a trial (runs that \
         recorded it) | left to run at that cost |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
        engine = trainer::lm::ENGINE
    );
    let hours =
        |seconds_per_trial: f64, count: usize| seconds_per_trial * count as f64 / parallel as f64 / 3600.0;
    for experiment in Experiment::ALL {
        let of_experiment: Vec<&TrialResult> = trials
            .iter()
            .filter(|t| t.plan.experiment == experiment)
            .collect();
        if of_experiment.is_empty() {
            continue;
        }
        let times: Vec<f64> = of_experiment.iter().map(|t| t.seconds).collect();
        let current: Vec<f64> = of_experiment
            .iter()
            .filter(|t| t.engine == trainer::lm::ENGINE)
            .map(|t| t.seconds)
            .collect();
        let full = experiment.default_trials() * experiment.default_values().len();
        let mean = times.iter().sum::<f64>() / times.len() as f64;
        // Trial times were measured with `jobs` trials sharing the cores, so they are wall times of one slot.
        let projected_h = hours(mean, full);
        let at_current_pace = if current.is_empty() {
            "— | — | —".to_string()
        } else {
            let pace = current.iter().sum::<f64>() / current.len() as f64;
            format!(
                "{} ({pace:.0}) | {:.1} h | {:.1} h",
                current.len(),
                hours(pace, full),
                hours(pace, full.saturating_sub(times.len()))
            )
        };
        // CPU time is what a trial costs whatever else shared the machine: the load-free pace.
        let (cpu, ran) = runs
            .iter()
            .filter(|r| r.plan.settings.experiment == experiment)
            .filter_map(|r| r.cpu_seconds.map(|c| (c, r.ran)))
            .fold((0.0, 0usize), |(c, n), (rc, rn)| (c + rc, n + rn));
        let at_cpu_cost = if ran == 0 {
            "— | —".to_string()
        } else {
            let cost = cpu / ran as f64;
            format!(
                "{cost:.0} ({ran} trials) | {:.1} h",
                cost * full.saturating_sub(times.len()) as f64 / parallel as f64 / 3600.0
            )
        };
        let _ = writeln!(
            out,
            "| {experiment} | {} | {full} | {mean:.0} | {projected_h:.1} h | {at_current_pace} | {at_cpu_cost} |",
            times.len()
        );
    }
    out
}

/// Whether a trial trained on the paper's main configuration: 15 s of babbling on the default plant, 15 hidden units.
fn main_configuration(t: &TrialResult) -> bool {
    let (babbling_s, hidden) = match t.value {
        SweepValue::BabblingSeconds(s) => (s, t.plan.hidden),
        SweepValue::Hidden(h) => (t.plan.babbling_seconds, h),
        SweepValue::FrequencyHz(_)
        | SweepValue::ClosedLoop {
            sensors: host_sim::SensorPreset::Ideal,
            ..
        } => (t.plan.babbling_seconds, t.plan.hidden),
        // Real sensors train on other data; the plant-effects sweep keeps its numbers (ideal included) in its own
        // section.
        SweepValue::Plant { .. }
        | SweepValue::VeryHighStiffness
        | SweepValue::Sensors { .. }
        | SweepValue::ClosedLoop { .. }
        | SweepValue::PlantEffects(_) => return false,
    };
    babbling_s == 15.0 && hidden == 15
}

/// Best-validation epochs and stop reasons per set over the trials of the main configuration, beside SPEC §6.9.
pub fn training_statistics(trials: &[TrialResult]) -> String {
    let main: Vec<&TrialResult> = trials.iter().filter(|t| main_configuration(t)).collect();
    if main.is_empty() {
        return "(no trial of the main configuration yet)\n".to_string();
    }
    let mut out = format!(
        "Trials at 15 s of babbling, 15 hidden units, default plant ({} trials, from every experiment that has \
         them):\n\n| set | networks | best epoch, ours (mean ± SD) | paper (SPEC §6.9) | stop reasons (ours) |\n\
         |---|---|---|---|---|\n",
        main.len()
    );
    for (set, paper_mean, paper_sd) in PUBLISHED_BEST_EPOCHS {
        let networks: Vec<&NetworkResult> = main
            .iter()
            .flat_map(|t| t.networks.iter().filter(|n| n.set == set))
            .collect();
        if networks.is_empty() {
            continue;
        }
        let epochs: Vec<f64> = networks.iter().map(|n| n.best_epoch as f64).collect();
        let mean = epochs.iter().sum::<f64>() / epochs.len() as f64;
        let sd = (epochs.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / epochs.len() as f64).sqrt();
        let mut reasons: Vec<(StopReason, usize)> = Vec::new();
        for n in &networks {
            match reasons.iter_mut().find(|(r, _)| *r == n.stop_reason) {
                Some((_, count)) => *count += 1,
                None => reasons.push((n.stop_reason, 1)),
            }
        }
        reasons.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.name().cmp(b.0.name())));
        let reasons: Vec<String> = reasons.iter().map(|(r, c)| format!("{r} {c}")).collect();
        let _ = writeln!(
            out,
            "| {set} | {} | {mean:.0} ± {sd:.0} | {paper_mean:.0} ± {paper_sd:.0} | {} |",
            networks.len(),
            reasons.join(", ")
        );
    }
    out
}

/// The whole results file: commands and wall times, time table, claims, differences (with the person's notes),
/// comparison with the paper, training statistics, summary tables and plots.
pub fn results_markdown(
    rows: &[SummaryRow],
    trials: &[TrialResult],
    runs: &[RunRecord],
    plots: &[PathBuf],
    md_dir: &Path,
    notes: Option<&str>,
) -> String {
    let mut out = String::from("# Reproduced results\n\nWritten by `insideout report`. Values are MAE in degrees of the f32 estimator (the code that runs on the MCU), mean ± population SD over trials (SPEC §6.11, §9.22). The paper's values were read off its figures (SPEC §7.2, ±10–30 %).\n\n");
    out.push_str("## Commands and wall times\n\n");
    if runs.is_empty() {
        out.push_str("(no run records found)\n");
    }
    for r in runs {
        let left = match (r.not_started, r.interrupted) {
            (0, _) => String::new(),
            (n, true) => format!(", {n} left by an interrupt"),
            (n, false) => format!(", {n} left by the time limit"),
        };
        let killed = if r.in_progress {
            " by its last finished trial: killed, or still running"
        } else {
            ""
        };
        let _ = writeln!(
            out,
            "- `{}` — shard {}, {} jobs: {} trials run, {} skipped, {} failed{left}, {:.0} s wall{killed}{cpu}",
            r.command,
            r.shard,
            r.jobs,
            r.ran,
            r.skipped,
            r.failed,
            r.seconds,
            cpu = r
                .cpu_seconds
                .map_or(String::new(), |c| format!(", {c:.0} CPU-s"))
        );
    }
    let engines = crate::sweep::records::engine_counts(trials);
    let listed: Vec<String> = engines
        .iter()
        .map(|(engine, n, known)| {
            let note = if *known {
                ""
            } else {
                ", UNKNOWN to the build that wrote this page"
            };
            format!("`{engine}` {n}{note}")
        })
        .collect();
    let _ = writeln!(
        out,
        "\nTrials by numerical engine (`trainer::lm::ENGINE`; `unrecorded`: files from before trial files named it): {}.",
        listed.join(", ")
    );
    let cpu: f64 = trials.iter().map(|t| t.seconds).sum();
    let _ = writeln!(
        out,
        "\n{} trials merged; {:.0} s of trial time in total ({:.1} s per trial).\n",
        trials.len(),
        cpu,
        cpu / trials.len().max(1) as f64
    );
    out.push_str(&time_table(trials, runs));
    out.push_str("\n## The paper's claims, checked\n\n");
    let checks = claims(rows);
    if checks.is_empty() {
        out.push_str("(not enough data for any claim)\n");
    }
    for c in checks {
        let _ = writeln!(out, "- {}", c.text);
    }
    out.push_str("\n## Where the reproduction differs\n\n");
    out.push_str(&differences(rows));
    if let Some(notes) = notes {
        out.push('\n');
        out.push_str(notes.trim_end());
        out.push('\n');
    }
    out.push_str("\n## Beside the paper\n\n");
    out.push_str(&paper_comparison(rows));
    out.push_str("\n## Training statistics\n\n");
    out.push_str(&training_statistics(trials));
    out.push_str("\n## Summary tables\n\n");
    out.push_str(&summary_markdown(rows));
    if !plots.is_empty() {
        out.push_str("## Plots\n\n");
        for p in plots.iter().filter(|p| p.extension().is_some_and(|e| e == "png")) {
            let shown = relative_to(p, md_dir);
            let _ = writeln!(
                out,
                "![{}]({})\n",
                p.file_stem().map(|s| s.to_string_lossy()).unwrap_or_default(),
                shown
            );
        }
    }
    out
}

/// The plots a person put in `<dir>/plots/` (PNG, by name) beside a sweep's trials, under the text of
/// `<dir>/plots/README.md` (how they were made), linked relative to `md_dir`; `None` without PNGs there.
pub fn representative_plots(dir: &Path, md_dir: &Path) -> Option<String> {
    let plots_dir = dir.join("plots");
    let mut pngs: Vec<PathBuf> = std::fs::read_dir(&plots_dir)
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "png"))
        .collect();
    if pngs.is_empty() {
        return None;
    }
    pngs.sort();
    let mut out = format!(
        "### Plots: {}

",
        relative_to(&plots_dir, md_dir)
    );
    if let Ok(readme) = std::fs::read_to_string(plots_dir.join("README.md")) {
        out.push_str(readme.trim_end());
        out.push_str("\n\n");
    }
    for p in &pngs {
        let _ = writeln!(
            out,
            "![{}]({})\n",
            p.file_stem().map(|s| s.to_string_lossy()).unwrap_or_default(),
            relative_to(p, md_dir)
        );
    }
    Some(out)
}

/// `path` relative to `base` when it lies below it, otherwise as given.
fn relative_to(path: &Path, base: &Path) -> String {
    let canon = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
    let (p, b) = (canon(path), canon(base));
    p.strip_prefix(&b)
        .map(|r| r.display().to_string())
        .unwrap_or_else(|_| path.display().to_string())
}

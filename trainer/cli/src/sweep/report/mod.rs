//! `insideout report DIR…`: merges the trial files of one or more sweep directories (shards) into the per-trial
//! CSV, the summary table (CSV and Markdown), the plots, and optionally `docs/results.md` beside the paper's values.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::paper::{published_curve_notes, published_values, PUBLISHED_BEST_EPOCHS};
use super::plan::{Experiment, Shard, SweepError, SweepPlan, SweepValue, TrialResult};
use super::plots::plot_experiment;
use super::run::{collect_trials, SweepOutcome};
use super::summary::{format_deg, summarise, summary_csv, summary_markdown, trials_csv, SummaryRow};
use crate::output::{prepare_output_dir, write_atomic};

/// The record of one `insideout sweep` invocation, written to `<dir>/runs/…json` so the report can cite the exact
/// command and its wall time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// The command line, as typed.
    pub command: String,
    /// The plan.
    pub plan: SweepPlan,
    /// The shard.
    pub shard: Shard,
    /// Trials run in parallel.
    pub jobs: usize,
    /// Trials skipped as finished.
    pub skipped: usize,
    /// Trials run.
    pub ran: usize,
    /// Trials failed.
    pub failed: usize,
    /// Trials left for a rerun because the run stopped early (`--time-limit`); 0 in records from before it.
    #[serde(default)]
    pub not_started: usize,
    /// Whether an interrupt (Ctrl-C, SIGTERM) stopped the run early; false in records from before it.
    #[serde(default)]
    pub interrupted: bool,
    /// Whether the run had not returned when this record was written: a run killed outright leaves it true, with
    /// the counts and wall time as of its last finished trial.
    #[serde(default)]
    pub in_progress: bool,
    /// Wall time (s).
    pub seconds: f64,
}

impl RunRecord {
    /// The record of a run so far (or, once it has returned, of the whole run).
    pub fn new(command: String, plan: &SweepPlan, shard: Shard, jobs: usize, outcome: &SweepOutcome) -> Self {
        RunRecord {
            command,
            plan: plan.clone(),
            shard,
            jobs,
            skipped: outcome.skipped,
            ran: outcome.ran,
            failed: outcome.failed.len(),
            not_started: outcome.not_started,
            interrupted: outcome.cancelled,
            in_progress: false,
            seconds: outcome.seconds,
        }
    }
}

/// The file under `<dir>/runs/` that holds one invocation's [`RunRecord`]. It is rewritten (atomically) as the run
/// goes, so a run killed outright still leaves its command and wall time up to its last finished trial.
#[derive(Debug, Clone)]
pub struct RunRecordFile {
    path: PathBuf,
}

impl RunRecordFile {
    /// Creates `dir/runs/` and names this invocation's file after the current time and the shard.
    pub fn create(dir: &Path, shard: Shard) -> Result<Self, SweepError> {
        let runs = dir.join("runs");
        prepare_output_dir(&runs).map_err(SweepError::Output)?;
        let stamp = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_millis())
            .unwrap_or(0);
        Ok(RunRecordFile {
            path: runs.join(format!(
                "run-{stamp}-shard-{}-of-{}.json",
                shard.index, shard.count
            )),
        })
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes `record`, replacing the previous version whole.
    pub fn write(&self, record: &RunRecord) -> Result<(), SweepError> {
        let json = serde_json::to_vec_pretty(record).map_err(|e| SweepError::BadResultFile {
            path: self.path.clone(),
            detail: e.to_string(),
        })?;
        write_atomic(&self.path, &json).map_err(SweepError::Output)
    }
}

/// Writes the record of a finished sweep invocation under `dir/runs/`.
pub fn write_run_record(
    dir: &Path,
    command: String,
    plan: &SweepPlan,
    shard: Shard,
    jobs: usize,
    outcome: &SweepOutcome,
) -> Result<PathBuf, SweepError> {
    let file = RunRecordFile::create(dir, shard)?;
    file.write(&RunRecord::new(command, plan, shard, jobs, outcome))?;
    Ok(file.path)
}

fn read_run_records(dir: &Path) -> Vec<RunRecord> {
    let Ok(entries) = std::fs::read_dir(dir.join("runs")) else {
        return Vec::new();
    };
    let mut paths: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| !crate::output::is_temporary_file_name(&n.to_string_lossy()))
        })
        .collect();
    paths.sort();
    paths
        .into_iter()
        .filter_map(|p| {
            std::fs::read_to_string(p)
                .ok()
                .and_then(|t| serde_json::from_str(&t).ok())
        })
        .collect()
}

/// What `insideout report` wrote.
#[derive(Debug, Clone)]
pub struct ReportOutcome {
    /// Trials merged.
    pub trials: usize,
    /// The summary rows.
    pub rows: Vec<SummaryRow>,
    /// Files written.
    pub written: Vec<PathBuf>,
    /// Plots that could not be drawn (with why); the tables are written regardless.
    pub plot_errors: Vec<String>,
}

fn find<'a>(rows: &'a [SummaryRow], value: &str, set: &str, movement: &str) -> Option<&'a SummaryRow> {
    rows.iter()
        .find(|r| r.value_label == value && r.set == set && r.movement == movement)
}

/// Worst (largest) tension-set MAE and best (smallest) motor-only MAE at one value and movement, and their ratio.
fn gap(rows: &[SummaryRow], value: &str, movement: &str) -> Option<(f64, f64, f64)> {
    let tension = ["all", "bio"]
        .iter()
        .filter_map(|s| find(rows, value, s, movement))
        .map(|r| r.mae_deg.mean);
    let motor = ["motor-pos-vel", "all-motor"]
        .iter()
        .filter_map(|s| find(rows, value, s, movement));
    let worst_tension = tension.fold(f64::NAN, f64::max);
    let best_motor = motor.map(|r| r.mae_deg.mean).fold(f64::NAN, f64::min);
    (worst_tension.is_finite() && best_motor.is_finite())
        .then(|| (worst_tension, best_motor, best_motor / worst_tension))
}

/// The qualitative claims of SPEC §7.2, checked one by one on whatever the rows hold.
pub fn claims(rows: &[SummaryRow]) -> Vec<String> {
    let mut out = Vec::new();
    let of_experiment = |experiment: Experiment| -> Vec<SummaryRow> {
        rows.iter()
            .filter(|r| r.experiment == experiment)
            .cloned()
            .collect()
    };
    let movements = |experiment: Experiment| {
        let mut m: Vec<String> = Vec::new();
        for r in rows.iter().filter(|r| r.experiment == experiment) {
            if !m.contains(&r.movement) {
                m.push(r.movement.clone());
            }
        }
        m
    };
    for (experiment, value) in [
        (Experiment::Babbling, "babble-15s"),
        (Experiment::Hidden, "hidden-15"),
    ] {
        let of_exp = of_experiment(experiment);
        for movement in movements(experiment) {
            if let Some((t, m, ratio)) = gap(&of_exp, value, &movement) {
                let verdict = if ratio >= 100.0 { "holds" } else { "does NOT hold" };
                out.push(format!(
                    "{experiment} {value}, {movement}: tension sets ≤ {} °, motor-only ≥ {} °: {:.0}× (claim ≥ 100×: \
                     {verdict})",
                    format_deg(t),
                    format_deg(m),
                    ratio
                ));
            }
        }
    }
    // Plateaus: the tension sets' error at the plateau's start is within 2× of its end, and nothing later is more
    // than 2× better (SPEC §7.2: babbling 10–15 s, hidden units 9–15).
    for (experiment, what, start, end, later) in [
        (
            Experiment::Babbling,
            "babbling plateau",
            ("babble-10s", "10 s"),
            ("babble-15s", "15 s"),
            &["babble-20s", "babble-25s"][..],
        ),
        (
            Experiment::Hidden,
            "hidden-unit plateau",
            ("hidden-9", "9 units"),
            ("hidden-15", "15 units"),
            &["hidden-17", "hidden-19"][..],
        ),
    ] {
        let of_exp = of_experiment(experiment);
        for movement in movements(experiment) {
            for set in ["all", "bio"] {
                // (start, end, best later) of one statistic, and whether they make a plateau.
                let plateau_of = |stat: &dyn Fn(&SummaryRow) -> f64| {
                    let at = |v: &str| find(&of_exp, v, set, &movement).map(stat);
                    let (first, last) = (at(start.0)?, at(end.0)?);
                    let best_later = later.iter().filter_map(|v| at(v)).fold(last, f64::min);
                    let holds = last <= 2.0 * first && best_later >= last / 2.0;
                    Some((first, last, best_later, holds))
                };
                let Some((first, last, best_later, holds)) = plateau_of(&|r| r.mae_deg.mean) else {
                    continue;
                };
                let verdict = match plateau_of(&|r| r.mae_median_deg) {
                    Some((m_first, m_last, m_later, m_holds)) if m_holds != holds => format!(
                        "{} on the means; {} on the medians ({} {} °, {} {} °, best later {} °): outlier trials",
                        if holds { "holds" } else { "does NOT hold" },
                        if m_holds { "holds" } else { "does NOT hold" },
                        start.1,
                        format_deg(m_first),
                        end.1,
                        format_deg(m_last),
                        format_deg(m_later)
                    ),
                    _ => (if holds { "holds" } else { "does NOT hold" }).to_string(),
                };
                out.push(format!(
                    "{what}, {set} on {movement}: {} {} °, {} {} °, best later {} ° (claim: flat from {} to {} \
                     within 2×: {verdict})",
                    start.1,
                    format_deg(first),
                    end.1,
                    format_deg(last),
                    format_deg(best_later),
                    start.1,
                    end.1,
                ));
            }
        }
    }
    let stiff = of_experiment(Experiment::HighStiffness);
    for movement in movements(Experiment::HighStiffness) {
        if let Some((t, m, ratio)) = gap(&stiff, "very-high", &movement) {
            let verdict = if (3.0..=30.0).contains(&ratio) {
                "holds"
            } else {
                "does NOT hold"
            };
            out.push(format!(
                "very-high stiffness, {movement}: tension ≤ {} °, motor-only ≥ {} °: {:.1}× (claim ≈ 10×, accepted \
                 3–30×: {verdict})",
                format_deg(t),
                format_deg(m),
                ratio
            ));
        }
    }
    let freq = of_experiment(Experiment::Frequency);
    let mut values: Vec<(f64, String)> = Vec::new();
    for r in &freq {
        if !values.iter().any(|(_, l)| *l == r.value_label) {
            values.push((r.value.axis_value(), r.value_label.clone()));
        }
    }
    values.sort_by(|a, b| a.0.total_cmp(&b.0));
    if let (Some(first), Some(last)) = (values.first(), values.last()) {
        if values.len() >= 2 {
            for movement in movements(Experiment::Frequency) {
                if let (Some((_, _, g0)), Some((_, _, g1))) =
                    (gap(&freq, &first.1, &movement), gap(&freq, &last.1, &movement))
                {
                    out.push(format!(
                        "frequency, {movement}: gap {:.0}× at {} Hz, {:.0}× at {} Hz (claim: narrows: {})",
                        g0,
                        first.0,
                        g1,
                        last.0,
                        if g1 < g0 { "holds" } else { "does NOT hold" }
                    ));
                }
            }
        }
    }
    plant_claims(rows, &mut out);
    out
}

/// Exp 4 (SPEC §7.2): on every plant the tension sets stay far ahead of the motor-only ones, and their error rises
/// with tendon stiffness (low → medium → high) at each motor damping. Errors are means over the movements.
fn plant_claims(rows: &[SummaryRow], out: &mut Vec<String>) {
    let plant: Vec<&SummaryRow> = rows
        .iter()
        .filter(|r| r.experiment == Experiment::Plant)
        .collect();
    let mean_over_movements = |label: &str, sets: &[&str]| -> Option<f64> {
        let values: Vec<f64> = plant
            .iter()
            .filter(|r| r.value_label == label && sets.contains(&r.set.as_str()))
            .map(|r| r.mae_deg.mean)
            .collect();
        (!values.is_empty()).then(|| values.iter().sum::<f64>() / values.len() as f64)
    };
    let mut labels: Vec<&str> = Vec::new();
    for r in &plant {
        if !labels.contains(&r.value_label.as_str()) {
            labels.push(&r.value_label);
        }
    }
    for label in &labels {
        if let (Some(tension), Some(motor)) = (
            mean_over_movements(label, &["all", "bio"]),
            mean_over_movements(label, &["motor-pos-vel", "all-motor"]),
        ) {
            let ratio = motor / tension;
            out.push(format!(
                "plant {label}: tension sets {} °, motor-only {} ° (means over sets and movements): {ratio:.0}× \
                 (claim: tension sets far ahead on every plant, ≥ 10×: {})",
                format_deg(tension),
                format_deg(motor),
                if ratio >= 10.0 { "holds" } else { "does NOT hold" }
            ));
        }
    }
    for damping in ["0.5x", "1x", "2x"] {
        let errors: Vec<Option<f64>> = ["low", "medium", "high"]
            .iter()
            .map(|tendon| mean_over_movements(&format!("plant-{tendon}-{damping}"), &["all", "bio"]))
            .collect();
        if let [Some(low), Some(medium), Some(high)] = errors[..] {
            out.push(format!(
                "plant, damping {damping}: tension-set error low {} °, medium {} °, high {} ° tendon stiffness \
                 (claim: rises with stiffness: {})",
                format_deg(low),
                format_deg(medium),
                format_deg(high),
                if low <= medium && medium <= high {
                    "holds"
                } else {
                    "does NOT hold"
                }
            ));
        }
    }
}

fn paper_comparison(rows: &[SummaryRow]) -> String {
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
                .filter(|r| set.split(" / ").any(|s| s == r.set))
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
const DIFFERENCE_FACTOR: f64 = 1.5;

/// The paper comparisons where ours / paper lies outside [1/[`DIFFERENCE_FACTOR`], [`DIFFERENCE_FACTOR`]].
fn differences(rows: &[SummaryRow]) -> String {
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

/// Per experiment: trials merged, the mean trial time, and the projected wall time of the full-N sweep.
fn time_table(trials: &[TrialResult]) -> String {
    let parallel = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut out = format!(
        "| experiment | trials merged | of the full N | mean trial time (s) | projected full-N wall time on {parallel} cores |\n\
         |---|---|---|---|---|\n"
    );
    for experiment in Experiment::ALL {
        let times: Vec<f64> = trials
            .iter()
            .filter(|t| t.plan.experiment == experiment)
            .map(|t| t.seconds)
            .collect();
        if times.is_empty() {
            continue;
        }
        let full = experiment.default_trials() * experiment.default_values().len();
        let mean = times.iter().sum::<f64>() / times.len() as f64;
        // Trial times were measured with `jobs` trials sharing the cores, so they are wall times of one slot.
        let projected_h = mean * full as f64 / parallel as f64 / 3600.0;
        let _ = writeln!(
            out,
            "| {experiment} | {} | {full} | {mean:.0} | {projected_h:.1} h |",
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
        SweepValue::FrequencyHz(_) => (t.plan.babbling_seconds, t.plan.hidden),
        SweepValue::Plant { .. } | SweepValue::VeryHighStiffness => return false,
    };
    babbling_s == 15.0 && hidden == 15
}

/// Best-validation epochs and stop reasons per set over the trials of the main configuration, beside SPEC §6.9.
fn training_statistics(trials: &[TrialResult]) -> String {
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
        let networks: Vec<&super::plan::NetworkResult> = main
            .iter()
            .flat_map(|t| t.networks.iter().filter(|n| n.set == set))
            .collect();
        if networks.is_empty() {
            continue;
        }
        let epochs: Vec<f64> = networks.iter().map(|n| n.best_epoch as f64).collect();
        let mean = epochs.iter().sum::<f64>() / epochs.len() as f64;
        let sd = (epochs.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / epochs.len() as f64).sqrt();
        let mut reasons: Vec<(String, usize)> = Vec::new();
        for n in &networks {
            match reasons.iter_mut().find(|(r, _)| *r == n.stop_reason) {
                Some((_, count)) => *count += 1,
                None => reasons.push((n.stop_reason.clone(), 1)),
            }
        }
        reasons.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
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

fn results_markdown(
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
            "- `{}` — shard {}, {} jobs: {} trials run, {} skipped, {} failed{left}, {:.0} s wall{killed}",
            r.command, r.shard, r.jobs, r.ran, r.skipped, r.failed, r.seconds
        );
    }
    let cpu: f64 = trials.iter().map(|t| t.seconds).sum();
    let _ = writeln!(
        out,
        "\n{} trials merged; {:.0} s of trial time in total ({:.1} s per trial).\n",
        trials.len(),
        cpu,
        cpu / trials.len().max(1) as f64
    );
    out.push_str(&time_table(trials));
    out.push_str("\n## The paper's claims, checked\n\n");
    let checks = claims(rows);
    if checks.is_empty() {
        out.push_str("(not enough data for any claim)\n");
    }
    for c in checks {
        let _ = writeln!(out, "- {c}");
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

/// `path` relative to `base` when it lies below it, otherwise as given.
fn relative_to(path: &Path, base: &Path) -> String {
    let canon = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
    let (p, b) = (canon(path), canon(base));
    p.strip_prefix(&b)
        .map(|r| r.display().to_string())
        .unwrap_or_else(|_| path.display().to_string())
}

/// Merges the trials below `dirs` and writes `trials.csv`, `summary.csv`, `summary.md` and the plots to `out`;
/// with `results_md`, also that Markdown file (plots referenced relative to it), with `notes` (Markdown written by
/// a person: why the reproduction differs) under its differences.
pub fn write_report(
    dirs: &[&Path],
    out: &Path,
    results_md: Option<&Path>,
    notes: Option<&str>,
) -> Result<ReportOutcome, SweepError> {
    let trials = collect_trials(dirs)?;
    if trials.is_empty() {
        let list: Vec<String> = dirs.iter().map(|d| d.display().to_string()).collect();
        return Err(SweepError::InvalidPlan(format!(
            "no trial files (trials/*/trial-*.json) below {}",
            list.join(", ")
        )));
    }
    prepare_output_dir(out).map_err(SweepError::Output)?;
    let rows = summarise(&trials);
    let mut written = Vec::new();
    for (name, text) in [
        ("trials.csv", trials_csv(&trials)),
        ("summary.csv", summary_csv(&rows)),
        ("summary.md", summary_markdown(&rows)),
    ] {
        let path = out.join(name);
        write_atomic(&path, text.as_bytes()).map_err(SweepError::Output)?;
        written.push(path);
    }
    let mut experiments: Vec<Experiment> = rows.iter().map(|r| r.experiment).collect();
    experiments.dedup();
    let mut plots = Vec::new();
    let mut plot_errors = Vec::new();
    for e in experiments {
        match plot_experiment(out, e, &rows) {
            Ok(paths) => plots.extend(paths),
            Err(err) => plot_errors.push(err.to_string()),
        }
    }
    written.extend(plots.iter().cloned());
    if let Some(md) = results_md {
        let md_dir = md
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        prepare_output_dir(md_dir).map_err(SweepError::Output)?;
        let runs: Vec<RunRecord> = dirs.iter().flat_map(|d| read_run_records(d)).collect();
        let text = results_markdown(&rows, &trials, &runs, &plots, md_dir, notes);
        write_atomic(md, text.as_bytes()).map_err(SweepError::Output)?;
        written.push(md.to_path_buf());
    }
    Ok(ReportOutcome {
        trials: trials.len(),
        rows,
        written,
        plot_errors,
    })
}

/// Parses a comma-separated `--values` list for `experiment`: seconds, hidden units, Hz, or `tendon-damping`
/// plant names (`low-1x`, `high-0.5x`, …).
pub fn parse_values(experiment: Experiment, text: &str) -> Result<Vec<SweepValue>, SweepError> {
    let bad = |item: &str, what: &str| SweepError::InvalidPlan(format!("--values: {item:?} is not {what}"));
    text.split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|item| match experiment {
            Experiment::Babbling => item
                .trim_end_matches('s')
                .parse()
                .map(SweepValue::BabblingSeconds)
                .map_err(|_| bad(item, "a duration in seconds")),
            Experiment::Hidden => item
                .parse()
                .map(SweepValue::Hidden)
                .map_err(|_| bad(item, "a hidden-unit count")),
            Experiment::Frequency => item
                .trim_end_matches("hz")
                .trim_end_matches("Hz")
                .parse()
                .map(SweepValue::FrequencyHz)
                .map_err(|_| bad(item, "a frequency in Hz")),
            Experiment::Plant => {
                let (t, d) = item
                    .split_once('-')
                    .ok_or_else(|| bad(item, "tendon-damping, e.g. low-1x"))?;
                let tendon =
                    host_sim::TendonPreset::from_name(t).ok_or_else(|| bad(t, "low, medium or high"))?;
                let damping =
                    host_sim::MotorDampingPreset::from_name(d).ok_or_else(|| bad(d, "0.5x, 1x or 2x"))?;
                Ok(SweepValue::Plant { tendon, damping })
            }
            Experiment::HighStiffness => {
                Err(bad(item, "accepted: the high-stiffness experiment has one value"))
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::plan::{NetworkResult, PlanFingerprint};
    use crate::sweep::summary::MeanSd;

    fn trial(value: SweepValue, networks: &[(&str, usize, &str)]) -> TrialResult {
        TrialResult {
            plan: PlanFingerprint {
                experiment: Experiment::Babbling,
                seed: 0,
                epochs: 10000,
                mode: "trainlm".into(),
                hidden: 15,
                babbling_seconds: 15.0,
                sets: networks.iter().map(|n| n.0.to_string()).collect(),
            },
            value,
            value_label: String::new(),
            trial: 0,
            trial_seed: 1,
            movement_seed: 2,
            babbling_retries: 0,
            networks: networks
                .iter()
                .map(|&(set, best_epoch, stop)| NetworkResult {
                    set: set.into(),
                    hidden: 15,
                    epochs: best_epoch + 6,
                    best_epoch,
                    stop_reason: stop.into(),
                    best_val_mse: 1e-9,
                    seconds: 1.0,
                    movements: Vec::new(),
                })
                .collect(),
            seconds: 10.0,
            version: "test".into(),
        }
    }

    fn row(experiment: Experiment, value: SweepValue, label: &str, set: &str, mae_deg: f64) -> SummaryRow {
        row_with_median(experiment, value, label, set, mae_deg, mae_deg)
    }

    fn row_with_median(
        experiment: Experiment,
        value: SweepValue,
        label: &str,
        set: &str,
        mae_deg: f64,
        mae_median_deg: f64,
    ) -> SummaryRow {
        let m = |mean| MeanSd { mean, sd: 0.0 };
        SummaryRow {
            experiment,
            value,
            value_label: label.into(),
            set: set.into(),
            movement: "angle_sin_stiff_sin".into(),
            trials: 5,
            mae_deg: m(mae_deg),
            mae_median_deg,
            rmse_deg: m(mae_deg),
            max_abs_deg: m(mae_deg),
            epochs: m(100.0),
            best_epoch: m(90.0),
        }
    }

    #[test]
    fn claims_check_the_gap_and_both_plateaus() {
        let h = |units: usize, set: &str, mae| {
            row(
                Experiment::Hidden,
                SweepValue::Hidden(units),
                &format!("hidden-{units}"),
                set,
                mae,
            )
        };
        let mut rows = vec![
            h(9, "bio", 4e-4),
            h(15, "bio", 3e-4),
            h(19, "bio", 2e-4),
            h(9, "all", 4e-4),
            h(15, "all", 3e-4),
            // 19 units are 3× better than 15: no plateau for this set.
            h(19, "all", 1e-4),
            h(15, "motor-pos-vel", 0.9),
            h(15, "all-motor", 0.8),
        ];
        let checks = claims(&rows);
        let find = |prefix: &str| {
            checks
                .iter()
                .find(|c| c.starts_with(prefix))
                .cloned()
                .unwrap_or_default()
        };
        assert!(find("hidden hidden-15").contains("2667×") && find("hidden hidden-15").ends_with("holds)"));
        assert!(
            find("hidden-unit plateau, bio").ends_with(": holds)"),
            "{checks:?}"
        );
        assert!(
            find("hidden-unit plateau, all").ends_with("does NOT hold)"),
            "{checks:?}"
        );
        // One outlier trial drags the 15-unit bio mean 3× above 9 units; its median still plateaus.
        let mut outlier = rows.clone();
        outlier.retain(|r| !(r.set == "bio" && r.value_label == "hidden-15"));
        outlier.push(row_with_median(
            Experiment::Hidden,
            SweepValue::Hidden(15),
            "hidden-15",
            "bio",
            1.2e-3,
            3e-4,
        ));
        let checks = claims(&outlier);
        let bio = checks
            .iter()
            .find(|c| c.starts_with("hidden-unit plateau, bio"))
            .unwrap();
        assert!(
            bio.contains(
                "does NOT hold on the means; holds on the medians (9 units 4.00e-4 °, 15 units 3.00e-4 °"
            ),
            "{bio}"
        );
        assert!(
            find("hidden-unit plateau, all").ends_with("does NOT hold)"),
            "medians shown only where they differ"
        );
        // A motor-only set only 50× worse: the gap claim fails.
        rows.push(h(15, "all-motor", 0.015));
        rows.retain(|r| !(r.set == "all-motor" && r.mae_deg.mean == 0.8));
        assert!(claims(&rows)
            .iter()
            .any(|c| c.starts_with("hidden hidden-15") && c.contains("does NOT hold")));
    }

    #[test]
    fn plant_claims_check_the_gap_per_plant_and_the_rise_with_stiffness() {
        let p = |tendon: &str, damping: &str, set: &str, mae| {
            // plant_claims goes by the label; the value is not looked at.
            row(
                Experiment::Plant,
                SweepValue::VeryHighStiffness,
                &format!("plant-{tendon}-{damping}"),
                set,
                mae,
            )
        };
        let mut rows = Vec::new();
        for (tendon, tension) in [("low", 1e-4), ("medium", 1e-3), ("high", 1e-2)] {
            rows.push(p(tendon, "1x", "bio", tension));
            rows.push(p(tendon, "1x", "motor-pos-vel", 0.9));
        }
        let checks = claims(&rows);
        assert!(
            checks
                .iter()
                .any(|c| c.starts_with("plant plant-high-1x") && c.contains(": 90×")),
            "{checks:?}"
        );
        assert!(
            checks
                .iter()
                .any(|c| c.starts_with("plant, damping 1x") && c.ends_with("holds)")),
            "{checks:?}"
        );
        rows[2].mae_deg.mean = 1e-5;
        let checks = claims(&rows);
        assert!(checks
            .iter()
            .any(|c| c.starts_with("plant, damping 1x") && c.ends_with("does NOT hold)")));
    }

    #[test]
    fn training_statistics_pool_the_main_configuration_only() {
        let trials = [
            trial(
                SweepValue::BabblingSeconds(15.0),
                &[("bio", 1000, "min_gradient")],
            ),
            trial(
                SweepValue::BabblingSeconds(15.0),
                &[("bio", 3000, "validation_failures")],
            ),
            // Not the main configuration: left out.
            trial(SweepValue::BabblingSeconds(5.0), &[("bio", 9000, "epoch_limit")]),
        ];
        let table = training_statistics(&trials);
        assert!(table.contains("(2 trials"), "{table}");
        assert!(
            table.contains("| bio | 2 | 2000 ± 1000 | 2900 ± 1600 | min_gradient 1, validation_failures 1 |"),
            "{table}"
        );
        assert!(!table.contains("| all |"), "{table}");
        assert!(training_statistics(&trials[2..]).contains("no trial of the main configuration"));
    }

    #[test]
    fn values_parse_per_experiment_and_bad_ones_are_named() {
        assert_eq!(
            parse_values(Experiment::Babbling, "1, 2.5s").unwrap(),
            vec![SweepValue::BabblingSeconds(1.0), SweepValue::BabblingSeconds(2.5)]
        );
        assert_eq!(parse_values(Experiment::Hidden, "3,5").unwrap().len(), 2);
        assert_eq!(
            parse_values(Experiment::Frequency, "4hz").unwrap(),
            vec![SweepValue::FrequencyHz(4.0)]
        );
        assert_eq!(
            parse_values(Experiment::Plant, "high-2x").unwrap(),
            vec![SweepValue::Plant {
                tendon: host_sim::TendonPreset::High,
                damping: host_sim::MotorDampingPreset::Double
            }]
        );
        let err = parse_values(Experiment::Plant, "stiff-1x")
            .unwrap_err()
            .to_string();
        assert!(err.contains("stiff"), "{err}");
        assert!(parse_values(Experiment::Hidden, "three")
            .unwrap_err()
            .to_string()
            .contains("three"));
    }
}

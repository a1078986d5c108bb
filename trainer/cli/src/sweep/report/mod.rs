//! `insideout report DIR…`: merges the trial files of one or more sweep directories (shards) into the per-trial
//! CSV, the summary table (CSV and Markdown), the plots, and optionally `docs/results.md` beside the paper's values.
//!
//! - [`runs`]: the run records sweeps leave; [`claims`](mod@claims): the paper's claims checked; [`compare`]: our values beside
//!   the paper's; [`markdown`]: the results file.

pub mod claims;
pub mod compare;
pub mod markdown;
pub mod runs;

use std::path::{Path, PathBuf};

use crate::output::{prepare_output_dir, write_atomic};
use crate::sweep::plan::{Experiment, SweepError};
use crate::sweep::plots::plot_experiment;
use crate::sweep::run::collect_trials;
use crate::sweep::summary::{summarise, summary_csv, summary_markdown, trials_csv, SummaryRow};

pub use claims::{claims, Claim};
pub use runs::{write_run_record, RunRecord, RunRecordFile};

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
    /// Trials per numerical engine (name, trials, known to this build), in name order.
    pub engines: Vec<(String, usize, bool)>,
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
        (
            "summary.md",
            [
                crate::sweep::summary::sensors_markdown(&trials),
                crate::sweep::summary::closed_loop_markdown(&trials),
                crate::sweep::plant_effects_summary::plant_effects_markdown(&trials),
            ]
            .into_iter()
            .flatten()
            .fold(summary_markdown(&rows), |text, table| format!("{text}\n{table}")),
        ),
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
        match plot_experiment(out, e, &rows, &trials) {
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
        let runs: Vec<RunRecord> = dirs.iter().flat_map(|d| runs::read_run_records(d)).collect();
        let mut text = markdown::results_markdown(&rows, &trials, &runs, &plots, md_dir, notes);
        for table in [
            crate::sweep::summary::sensors_markdown(&trials),
            crate::sweep::summary::closed_loop_markdown(&trials),
            crate::sweep::plant_effects_summary::plant_effects_markdown(&trials),
        ]
        .into_iter()
        .flatten()
        {
            text.push('\n');
            text.push_str(&table);
        }
        for dir in dirs {
            if let Some(section) = markdown::representative_plots(dir, md_dir) {
                text.push('\n');
                text.push_str(&section);
            }
        }
        write_atomic(md, text.as_bytes()).map_err(SweepError::Output)?;
        written.push(md.to_path_buf());
    }
    Ok(ReportOutcome {
        trials: trials.len(),
        engines: crate::sweep::records::engine_counts(&trials),
        rows,
        written,
        plot_errors,
    })
}

#[cfg(test)]
mod tests {
    use super::markdown::training_statistics;
    use super::*;
    use crate::sweep::plan::{PlanFingerprint, SweepValue};
    use crate::sweep::records::{NetworkResult, TrialResult};
    use crate::sweep::summary::MeanSd;
    use estimator::SensorySet;
    use host_sim::Movement;
    use trainer::lm::LmMode;

    /// The claims' texts, each checked to end in the verdict its `holds` gives.
    fn claim_texts(rows: &[SummaryRow]) -> Vec<String> {
        claims(rows)
            .into_iter()
            .map(|c| {
                let verdict = if c.holds { "holds)" } else { "does NOT hold)" };
                assert!(
                    c.text.ends_with(verdict) || c.text.contains(verdict.trim_end_matches(')')),
                    "{c:?}"
                );
                c.text
            })
            .collect()
    }

    /// The first claim whose text starts with `prefix`.
    fn claim_starting(rows: &[SummaryRow], prefix: &str) -> String {
        let checks = claim_texts(rows);
        checks
            .iter()
            .find(|c| c.starts_with(prefix))
            .cloned()
            .unwrap_or_else(|| panic!("no claim starts with {prefix:?}: {checks:?}"))
    }

    fn trial(value: SweepValue, networks: &[(&str, usize, &str)]) -> TrialResult {
        TrialResult {
            plan: PlanFingerprint {
                experiment: Experiment::Babbling,
                seed: 0,
                epochs: 10000,
                mode: LmMode::TrainLm,
                hidden: 15,
                babbling_seconds: 15.0,
                sets: networks.iter().map(|n| n.0.parse().unwrap()).collect(),
                layout: Default::default(),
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
                    set: set.parse().unwrap(),
                    hidden: 15,
                    epochs: best_epoch + 6,
                    best_epoch,
                    stop_reason: stop.parse().unwrap(),
                    best_val_mse: 1e-9,
                    seconds: 1.0,
                    movements: Vec::new(),
                    closed_loop: Vec::new(),
                })
                .collect(),
            seconds: 10.0,
            version: "test".into(),
            engine: trainer::lm::ENGINE.to_string(),
            plant_effects: None,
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
            set: set.parse().unwrap(),
            movement: Movement::AngleSinStiffSin,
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
        let checks = claim_texts(&rows);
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
        outlier.retain(|r| !(r.set == SensorySet::BioInspired && r.value_label == "hidden-15"));
        outlier.push(row_with_median(
            Experiment::Hidden,
            SweepValue::Hidden(15),
            "hidden-15",
            "bio",
            1.2e-3,
            3e-4,
        ));
        let bio = claim_starting(&outlier, "hidden-unit plateau, bio");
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
        rows.retain(|r| !(r.set == SensorySet::AllMotor && r.mae_deg.mean == 0.8));
        assert!(claim_texts(&rows)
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
        let checks = claim_texts(&rows);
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
        // One early-stopped network lifts the low tendons' mean above the medium ones'; the medians still rise.
        let mut outlier = rows.clone();
        outlier[0] = row_with_median(
            Experiment::Plant,
            SweepValue::VeryHighStiffness,
            "plant-low-1x",
            "bio",
            2e-3,
            1e-4,
        );
        let rise = claim_starting(&outlier, "plant, damping 1x");
        assert!(
            rise.contains(
                "does NOT hold on the means; holds on the medians (low 1.00e-4 °, medium 1.00e-3 °, high 0.010 °): \
                 outlier trials"
            ),
            "{rise}"
        );
        // Medium below low on the medians too: the claim fails, and no medians are shown.
        rows[2].mae_deg.mean = 1e-5;
        rows[2].mae_median_deg = 1e-5;
        let checks = claim_texts(&rows);
        assert!(
            checks
                .iter()
                .any(|c| c.starts_with("plant, damping 1x") && c.ends_with("does NOT hold)")),
            "{checks:?}"
        );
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
    fn trials_are_counted_by_engine_and_unknown_engines_are_flagged_on_the_results_page() {
        let mut trials = vec![
            trial(
                SweepValue::BabblingSeconds(15.0),
                &[("bio", 1000, "min_gradient")],
            ),
            trial(
                SweepValue::BabblingSeconds(15.0),
                &[("bio", 1000, "min_gradient")],
            ),
        ];
        // A file from before the field reads as `unrecorded`.
        let mut json = serde_json::to_value(&trials[0]).unwrap();
        json.as_object_mut().unwrap().remove("engine");
        let old: TrialResult = serde_json::from_value(json).unwrap();
        assert_eq!(old.engine, trainer::lm::ENGINE_UNRECORDED);
        trials.push(old);
        trials[1].engine = "future-engine-9".into();
        let counts = crate::sweep::records::engine_counts(&trials);
        let mut expected = vec![
            (trainer::lm::ENGINE.to_string(), 1, true),
            ("future-engine-9".to_string(), 1, false),
            (trainer::lm::ENGINE_UNRECORDED.to_string(), 1, true),
        ];
        expected.sort();
        assert_eq!(counts, expected);
        trials[1].engine = trainer::lm::JtjEngine::Blocked.name().into();
        let counts = crate::sweep::records::engine_counts(&trials);
        assert!(counts.iter().all(|(_, _, known)| *known), "{counts:?}");
        trials[1].engine = "future-engine-9".into();
        let page = markdown::results_markdown(&[], &trials, &[], &[], Path::new("."), None);
        assert!(page.contains("`future-engine-9` 1, UNKNOWN"), "{page}");
        assert!(page.contains(&format!("`{}` 1", trainer::lm::ENGINE)), "{page}");
    }

    #[test]
    fn representative_plots_are_linked_under_their_readme() {
        let dir = tempfile::tempdir().unwrap();
        let sweep = dir.path().join("closed-loop");
        assert!(markdown::representative_plots(&sweep, dir.path()).is_none());
        std::fs::create_dir_all(sweep.join("plots")).unwrap();
        std::fs::write(sweep.join("plots/notes.txt"), "not a plot").unwrap();
        assert!(markdown::representative_plots(&sweep, dir.path()).is_none());
        std::fs::write(sweep.join("plots/b-run.png"), b"png").unwrap();
        std::fs::write(sweep.join("plots/a-run.png"), b"png").unwrap();
        std::fs::write(
            sweep.join("plots/README.md"),
            "Made by `insideout closed-loop`.\n",
        )
        .unwrap();
        let md = markdown::representative_plots(&sweep, dir.path()).unwrap();
        assert!(
            md.starts_with("### Plots: closed-loop/plots\n\nMade by `insideout closed-loop`."),
            "{md}"
        );
        let a = md
            .find("![a-run](closed-loop/plots/a-run.png)")
            .expect("a linked");
        let b = md
            .find("![b-run](closed-loop/plots/b-run.png)")
            .expect("b linked");
        assert!(a < b, "by name");
        assert!(!md.contains("notes.txt"));
    }
}

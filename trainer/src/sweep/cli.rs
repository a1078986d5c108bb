//! The `insideout sweep` and `insideout report` subcommands (their arguments and what they print).

use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use estimator::SensorySet;
use indicatif::{ProgressBar, ProgressStyle};

use super::plan::{Experiment, Shard, SweepError, SweepPlan};
use super::report::{parse_values, write_report, RunRecord, RunRecordFile};
use super::run::{run_sweep, SweepOutcome, SweepProgress, SweepRun};

/// `insideout sweep <experiment>`.
#[derive(Debug, Clone, clap::Args)]
pub struct SweepArgs {
    /// babbling | hidden | frequency | plant | high-stiffness (SPEC §7.1).
    #[arg(value_parser = parse_experiment)]
    pub experiment: Experiment,
    /// Trials per parameter value (default: the paper's N: 25, 10, 50, 50, 50).
    #[arg(long)]
    pub trials: Option<usize>,
    /// Parameter values, comma-separated: seconds (babbling), units (hidden), Hz (frequency), or tendon-damping
    /// plant names such as low-1x,high-0.5x (plant). Default: the paper's list.
    #[arg(long)]
    pub values: Option<String>,
    /// Experiment seed: trial seeds and the movement realisation derive from it.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// LM epoch limit.
    #[arg(long, default_value_t = 10_000)]
    pub epochs: usize,
    /// LM mode: trainlm (the paper's rules) or fast.
    #[arg(long, default_value = "trainlm", value_parser = ["trainlm", "fast"])]
    pub mode: String,
    /// Hidden units where the experiment does not vary them.
    #[arg(long, default_value_t = 15)]
    pub hidden: usize,
    /// Babbling seconds where the experiment does not vary them.
    #[arg(long, default_value_t = 15.0)]
    pub babbling_seconds: f64,
    /// Sensory sets to train, comma-separated (all,bio,motor-pos-vel,all-motor).
    #[arg(long, default_value = "all,bio,motor-pos-vel,all-motor")]
    pub sets: String,
    /// Run only shard i of n (e.g. 2/4): tasks k with k mod n = i − 1.
    #[arg(long, default_value = "1/1")]
    pub shard: Shard,
    /// Trials run at once (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Output directory (default: out/sweep-<experiment>). Rerunning into it skips the finished trials.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Start no new trial after this much wall time (e.g. 90m, 2h30m, 3600s); the trials in flight finish, the
    /// run record is written, and rerunning the same command continues. For batch jobs with a time limit.
    #[arg(long, value_parser = parse_duration)]
    pub time_limit: Option<std::time::Duration>,
}

/// Parses a wall time such as `90m`, `2h30m`, `45s` or `1h` (units h, m, s; whole numbers).
pub fn parse_duration(text: &str) -> Result<std::time::Duration, String> {
    let bad =
        || format!("invalid duration {text:?}: use whole numbers with units h, m, s, e.g. 90m or 2h30m");
    let mut seconds: u64 = 0;
    let mut number = String::new();
    for c in text.trim().chars() {
        if c.is_ascii_digit() {
            number.push(c);
            continue;
        }
        let unit = match c {
            'h' => 3600,
            'm' => 60,
            's' => 1,
            _ => return Err(bad()),
        };
        let value: u64 = number.parse().map_err(|_| bad())?;
        seconds = value
            .checked_mul(unit)
            .and_then(|v| seconds.checked_add(v))
            .ok_or_else(bad)?;
        number.clear();
    }
    if !number.is_empty() || seconds == 0 {
        return Err(bad());
    }
    Ok(std::time::Duration::from_secs(seconds))
}

fn parse_experiment(text: &str) -> Result<Experiment, String> {
    Experiment::from_name(text).ok_or_else(|| {
        let names: Vec<&str> = Experiment::ALL.iter().map(|e| e.name()).collect();
        format!("unknown experiment {text:?}; use one of {}", names.join(", "))
    })
}

impl SweepArgs {
    /// The plan these arguments describe.
    pub fn plan(&self) -> Result<SweepPlan, SweepError> {
        let mut plan = SweepPlan::published(self.experiment, self.seed);
        if let Some(values) = &self.values {
            plan.values = parse_values(self.experiment, values)?;
        }
        if let Some(trials) = self.trials {
            plan.trials = trials;
        }
        plan.epochs = self.epochs;
        plan.mode = self.mode.clone();
        plan.hidden = self.hidden;
        plan.babbling_seconds = self.babbling_seconds;
        plan.sets = self
            .sets
            .split(',')
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(|s| {
                SensorySet::from_cli_name(s).ok_or_else(|| {
                    SweepError::InvalidPlan(format!(
                        "--sets: unknown set {s:?} (all, bio, motor-pos-vel, all-motor)"
                    ))
                })
            })
            .collect::<Result<_, _>>()?;
        plan.validate()?;
        Ok(plan)
    }

    /// The output directory.
    pub fn out_dir(&self) -> PathBuf {
        self.out
            .clone()
            .unwrap_or_else(|| PathBuf::from(format!("out/sweep-{}", self.experiment)))
    }
}

/// Makes the first interrupt (Ctrl-C, SIGTERM, SIGHUP) set `cancel`, so no new trial starts and the run record is
/// written; a second one exits at once (the trials in flight are lost, every finished one is kept).
fn stop_on_interrupt(cancel: &Arc<AtomicBool>) {
    let cancel = Arc::clone(cancel);
    let interrupts = AtomicUsize::new(0);
    let installed = ctrlc::set_handler(move || {
        if interrupts.fetch_add(1, Ordering::SeqCst) == 0 {
            cancel.store(true, Ordering::SeqCst);
            eprintln!(
                "\ninterrupted: no new trial starts; the trials in flight finish and are written \
                 (interrupt again to abandon them)"
            );
        } else {
            eprintln!("\nabandoned the trials in flight; every finished trial is kept");
            std::process::exit(130);
        }
    });
    if let Err(e) = installed {
        eprintln!("warning: cannot catch interrupts ({e}); an interrupt loses the trials in flight");
    }
}

/// Runs `insideout sweep`; prints progress (unless `quiet`) and a closing line. Failed trials make it an error
/// after all others have run, and so does an interrupt, after the trials in flight have finished.
pub fn sweep_command(args: &SweepArgs, quiet: bool) -> Result<(), SweepError> {
    let plan = args.plan()?;
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    let run = SweepRun {
        plan: plan.clone(),
        out_dir: args.out_dir(),
        shard: args.shard,
        jobs,
        stop_after: None,
        time_limit: args.time_limit,
        cancel: Some(Arc::new(AtomicBool::new(false))),
    };
    if let Some(cancel) = &run.cancel {
        stop_on_interrupt(cancel);
    }
    // Recorded as `insideout …` whatever the binary's path, so the results file shows a command a user can type.
    let command = std::iter::once("insideout".to_string())
        .chain(std::env::args().skip(1))
        .collect::<Vec<_>>()
        .join(" ");
    let record_file = RunRecordFile::create(&run.out_dir, args.shard)?;
    let so_far = Mutex::new(SweepOutcome::default());
    let warned = AtomicBool::new(false);
    let record_so_far = |update: &dyn Fn(&mut SweepOutcome)| {
        let mut outcome = so_far.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        update(&mut outcome);
        let record = RunRecord {
            in_progress: true,
            ..RunRecord::new(command.clone(), &plan, args.shard, jobs, &outcome)
        };
        if let Err(e) = record_file.write(&record) {
            if !warned.swap(true, Ordering::SeqCst) {
                eprintln!("warning: cannot update the run record: {e}");
            }
        }
    };
    let bar = if quiet || !std::io::stderr().is_terminal() {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(0)
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{prefix} [{bar:30}] {pos}/{len} trials, {elapsed} elapsed, ETA {eta} {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    bar.set_prefix(format!("sweep {}", plan.experiment));
    let progress = |event: &SweepProgress| match event {
        SweepProgress::Start { pending, skipped } => {
            record_so_far(&|o| o.skipped = *skipped);
            bar.set_length(*pending as u64);
            if !quiet {
                eprintln!(
                    "sweep {}: shard {}, {pending} trials to run, {skipped} already finished, {jobs} at once",
                    plan.experiment, args.shard
                );
            }
        }
        SweepProgress::TrialDone {
            value,
            trial,
            failed,
            elapsed_s,
        } => {
            record_so_far(&|o| {
                if *failed {
                    o.failed.push(format!("trial {trial} of {value}"));
                } else {
                    o.ran += 1;
                }
                o.seconds = *elapsed_s;
            });
            bar.inc(1);
            bar.set_message(format!(
                "last: {value} #{trial}{}",
                if *failed { " FAILED" } else { "" }
            ));
        }
    };
    let outcome = run_sweep(&run, &progress)?;
    bar.finish_and_clear();
    record_file.write(&RunRecord::new(command, &plan, args.shard, jobs, &outcome))?;
    if !quiet {
        eprintln!(
            "sweep {}: {} trials run, {} skipped, {} failed in {:.1} s; results in {}",
            plan.experiment,
            outcome.ran,
            outcome.skipped,
            outcome.failed.len(),
            outcome.seconds,
            run.out_dir.join("trials").display()
        );
    }
    if outcome.cancelled {
        return Err(SweepError::Interrupted {
            not_started: outcome.not_started,
        });
    }
    if outcome.not_started > 0 && !quiet {
        eprintln!(
            "sweep {}: time limit reached; {} trials not started: rerun the same command to run them",
            plan.experiment, outcome.not_started
        );
    }
    if !outcome.failed.is_empty() {
        return Err(SweepError::Trial {
            value: format!("{} trials", outcome.failed.len()),
            trial: 0,
            detail: format!(
                "{}; rerun the same command to retry them",
                outcome.failed.join("; ")
            ),
        });
    }
    Ok(())
}

/// `insideout report DIR…`.
#[derive(Debug, Clone, clap::Args)]
pub struct ReportArgs {
    /// Sweep directories (e.g. the shards' --out directories) to merge.
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Where the tables and plots go (default: <first DIR>/report).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Also write this Markdown file with the tables beside the paper's values (e.g. docs/results.md).
    #[arg(long)]
    pub results_md: Option<PathBuf>,
    /// Markdown to put under the results file's "Where the reproduction differs" (the why, written by a person;
    /// e.g. docs/results-notes.md).
    #[arg(long, requires = "results_md")]
    pub notes: Option<PathBuf>,
}

/// Runs `insideout report`; prints what it wrote (unless `quiet`).
pub fn report_command(args: &ReportArgs, quiet: bool) -> Result<(), SweepError> {
    let out = args.out.clone().unwrap_or_else(|| args.dirs[0].join("report"));
    let dirs: Vec<&std::path::Path> = args.dirs.iter().map(PathBuf::as_path).collect();
    let notes = match &args.notes {
        Some(path) => Some(
            std::fs::read_to_string(path).map_err(|e| SweepError::BadResultFile {
                path: path.clone(),
                detail: format!("cannot read the --notes file: {e}"),
            })?,
        ),
        None => None,
    };
    let outcome = write_report(&dirs, &out, args.results_md.as_deref(), notes.as_deref())?;
    if !quiet {
        println!(
            "{} trials merged into {} rows",
            outcome.trials,
            outcome.rows.len()
        );
        for path in &outcome.written {
            println!("wrote {}", path.display());
        }
        for e in &outcome.plot_errors {
            eprintln!("warning: {e}");
        }
    }
    Ok(())
}

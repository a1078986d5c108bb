//! What each subcommand does: the calls into `trainer` and `insideout_cli`, progress display and printed output.
//! Errors are `anyhow` here, with the context a user needs; the libraries below return typed errors.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use host_sim::{PlantParams, SignalTable};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use insideout_cli::export::ExportedModel;
use insideout_cli::job::{check_output_file_dir, JobRequest, JobResult};
use insideout_cli::job_report::{summary_table, PlantEffectsReport};
use insideout_cli::output::write_atomic;
use insideout_cli::sweep::plan::parse_values;
use insideout_cli::sweep::report::{write_report, RunRecord, RunRecordFile};
use insideout_cli::sweep::run::{run_sweep, SweepOutcome, SweepProgress, SweepRun};
use insideout_cli::sweep::{SweepError, SweepPlan};
use trainer::evaluate::{evaluate_segments, EvalData};
use trainer::lm::EpochRecord;
use trainer::metrics::MovementReport;
use trainer::{pipeline, F64Network, HostModel};

use crate::args::{EvaluateArgs, ExportArgs, ExportFormat, ReportArgs, SweepArgs};

/// Progress reporting: an indicatif bar on a terminal, a line every 500 epochs otherwise, nothing with `--quiet`.
struct Progress {
    bar: Option<ProgressBar>,
    lines: bool,
}

impl Progress {
    const LINE_EVERY_EPOCHS: usize = 500;

    fn new(epochs: usize, quiet: bool) -> Progress {
        if quiet {
            return Progress {
                bar: None,
                lines: false,
            };
        }
        if !std::io::stderr().is_terminal() {
            return Progress {
                bar: None,
                lines: true,
            };
        }
        let bar = ProgressBar::with_draw_target(Some(epochs as u64), ProgressDrawTarget::stderr());
        bar.set_style(
            ProgressStyle::with_template(
                "{spinner} training [{bar:30}] {pos}/{len} epochs {msg} ({elapsed})",
            )
            .expect("a valid template")
            .progress_chars("=> "),
        );
        Progress {
            bar: Some(bar),
            lines: false,
        }
    }

    fn epoch(&self, r: &EpochRecord) {
        if let Some(bar) = &self.bar {
            bar.set_position(r.epoch as u64);
            if r.epoch.is_multiple_of(10) || r.epoch < 10 {
                bar.set_message(format!(
                    "MSE {:.3e} val {:.3e} μ {:.1e}",
                    r.train_mse_rad2, r.validation_mse_rad2, r.mu
                ));
            }
        } else if self.lines && r.epoch > 0 && r.epoch.is_multiple_of(Self::LINE_EVERY_EPOCHS) {
            eprintln!(
                "epoch {:>6}  MSE {:.3e} rad²  validation {:.3e} rad²  μ {:.1e}",
                r.epoch, r.train_mse_rad2, r.validation_mse_rad2, r.mu
            );
        }
    }

    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

/// Runs the main job with a progress display and prints its summary.
pub fn run_job(job: &JobRequest, quiet: bool) -> Result<()> {
    let started = Instant::now();
    let progress = Progress::new(job.train.lm.epochs, quiet);
    let result = insideout_cli::job::run_job(job, &mut |r| progress.epoch(r));
    progress.finish();
    let JobResult { report, written, .. } =
        result.with_context(|| format!("the run wrote nothing to {}", job.out_dir.display()))?;
    if !quiet {
        let t = &report.training;
        let data = match &report.training_data {
            None => format!("{} s babbling", report.babbling_seconds),
            Some(log) => format!(
                "log {} ({} of {} rows; {} outside the hard stops, {} flagged)",
                log.file, log.rows_used, log.rows, log.excluded_out_of_bounds, log.excluded_flagged
            ),
        };
        println!(
            "{} network, H = {}, {data}, seed {}, {}: {} epochs, best {} ({}), best validation MSE {:.3e} rad², \
             training {:.1} s",
            report.sensory_set,
            report.hidden,
            report.seed,
            report.mode,
            t.epochs,
            t.best_epoch,
            t.stop_reason,
            t.best_val_mse,
            t.seconds
        );
        if let Some(log) = &report.training_data {
            for note in log_report_notes(log) {
                println!("note: {note}");
            }
            println!("no test movement simulated for a log: score the model with `insideout evaluate --data FILE.csv`");
        } else {
            print!("{}", summary_table(&report.movements));
        }
        println!("wrote:");
        for path in &written {
            println!("  {}", path.display());
        }
        println!("total {:.1} s", started.elapsed().as_secs_f64());
    }
    Ok(())
}

/// What reading a log did to its rows, one sentence each: the resampling, the gaps filled, the segments, the
/// segments left out.
fn log_notes(
    file: &str,
    grid: &trainer::recorded::TimeGrid,
    dropped: &[trainer::recorded::DroppedSegment],
) -> Vec<String> {
    let mut notes = Vec::new();
    if grid.resampled {
        notes.push(format!(
            "{file}: resampled onto a uniform grid every {} ms (the median step is {} ms), every column linearly \
             interpolated",
            grid.period_s * 1e3,
            grid.median_step_s * 1e3
        ));
    }
    if grid.interpolated > 0 {
        notes.push(format!(
            "{file}: {} missing samples in gaps of up to {} samples filled by linear interpolation (they carry the \
             derived rates and filters across the gap; training leaves them out of the fit)",
            grid.interpolated,
            trainer::recorded::MAX_INTERPOLATED_GAP
        ));
    }
    if !grid.gaps.is_empty() {
        let lines: Vec<String> = grid
            .gaps
            .iter()
            .map(|g| format!("line {} ({} samples, {} s)", g.line, g.missed, g.step_s))
            .collect();
        notes.push(format!(
            "{file}: {} longer gaps split the log into {} segments, each used on its own (no derived rate or \
             filter runs across a gap): before {}",
            grid.gaps.len(),
            grid.gaps.len() + 1,
            lines.join(", ")
        ));
    }
    for d in dropped {
        notes.push(format!(
            "{file}: the segment from line {} has {} rows, fewer than the {} the rate derivation needs: left out",
            d.line, d.rows, d.needed
        ));
    }
    notes
}

/// [`log_notes`] of a log as `train --data` read it.
fn log_report_notes(log: &insideout_cli::job_report::LogReport) -> Vec<String> {
    let grid = trainer::recorded::TimeGrid {
        period_s: log.sample_period_s,
        median_step_s: log.median_step_s,
        resampled: log.resampled,
        interpolated: log.interpolated_samples,
        gaps: log.gaps.clone(),
        segments: Vec::new(),
        segment_lines: Vec::new(),
        filled: Vec::new(),
    };
    log_notes(&log.file, &grid, &log.dropped_segments)
}

/// `, inputs low-passed at τ = … ms` for a network with an input filter, else nothing.
fn input_filter_note(filter: Option<&estimator::InputLowPass>) -> String {
    filter.map_or_else(String::new, |f| {
        format!(
            ", inputs low-passed at τ = {} ms (T = {} ms)",
            f.time_constant_s * 1e3,
            f.sample_period_s * 1e3
        )
    })
}

pub(crate) fn read_model(path: &Path) -> Result<(Vec<u8>, HostModel)> {
    let bytes = std::fs::read(path)
        .with_context(|| format!("cannot read the weight blob {} (check the path)", path.display()))?;
    let model: HostModel = estimator::decode(&bytes).map_err(|e| {
        anyhow::anyhow!(
            "{} is not a valid insideout weight blob: {e} (re-create it with `insideout train`)",
            path.display()
        )
    })?;
    Ok((bytes, model))
}

pub fn run_evaluate(args: &EvaluateArgs, quiet: bool) -> Result<()> {
    for out in args.json.iter().chain(&args.estimates) {
        check_output_file_dir(out)?;
    }
    let (_, model) = read_model(&args.model)?;
    let f64_network = F64Network::from_network(&model.network);
    let mut results: std::collections::BTreeMap<String, MovementReport> = Default::default();
    // Every scored sample's estimate, for --estimates, in the order evaluated.
    let mut estimates = String::from("movement,time_s,estimated_joint_angle_rad\n");
    let mut add_estimates = |name: &str, e: &trainer::evaluate::Evaluation| {
        if args.estimates.is_some() {
            for (t, y) in e.time_s.iter().zip(&e.estimate_rad) {
                estimates.push_str(&format!("{name},{t},{y}\n"));
            }
        }
    };
    let mut grid_json = serde_json::Value::Null;
    match &args.data {
        Some(csv) => {
            let text = std::fs::read_to_string(csv)
                .with_context(|| format!("cannot read {} (check the --data path)", csv.display()))?;
            let map = args
                .map
                .as_deref()
                .map(insideout_cli::job::read_column_map)
                .transpose()?;
            // As `train --data`: only the columns the model reads must hold numbers.
            let read = trainer::recorded::columns_read(model.sensory_set, map.as_ref());
            let mut table =
                SignalTable::from_csv_text_checking(&text, csv, |name| read.iter().any(|r| r == name))
                    .with_context(|| format!("cannot read {}", csv.display()))?;
            if let (Some(map), Some(map_path)) = (&map, &args.map) {
                table = map.apply(map_path, csv, &table)?;
            }
            // The rates the log lacks, derived as `train --data` derives them (and its time column checked, its
            // gaps filled or split and the log resampled the same way), so a model trained on a log is scored on
            // a log like it.
            let options = trainer::recorded::LogOptions {
                resample: args.resample.map(|r| r.0),
            };
            let prepared = trainer::recorded::with_derived_inputs(csv, model.sensory_set, &table, &options)?;
            if !quiet {
                for note in log_notes(
                    &csv.display().to_string(),
                    &prepared.grid,
                    &prepared.dropped_segments,
                ) {
                    eprintln!("note: {note}");
                }
            }
            grid_json = serde_json::json!({
                "sample_period_s": prepared.grid.period_s,
                "median_step_s": prepared.grid.median_step_s,
                "resampled": prepared.grid.resampled,
                "interpolated_samples": prepared.grid.interpolated,
                "segments": prepared.grid.segments.iter().map(|r| r.len()).collect::<Vec<_>>(),
                "gaps": prepared.grid.gaps,
                "dropped_segments": prepared.dropped_segments,
            });
            let (table, derived) = (prepared.table, prepared.derived);
            if !derived.is_empty() && !quiet {
                eprintln!(
                    "note: {} has no {}; derived from the angles/tensions by the estimator's filter, as in training",
                    csv.display(),
                    derived.iter().map(|d| format!("`{d}`")).collect::<Vec<_>>().join(", ")
                );
            }
            let data = EvalData::from_table(csv, model.sensory_set, &table)?;
            let starts: Vec<usize> = prepared.grid.segments.iter().map(|r| r.start).collect();
            let e = evaluate_segments(
                &model.network,
                Some(&f64_network),
                model.input_filter.as_ref(),
                &data,
                &starts,
            )?;
            if data.joint_angle_rad.is_none() && !quiet {
                eprintln!(
                    "note: {} has no `{}` column, so only the extrapolation fraction is known",
                    csv.display(),
                    estimator::JOINT_ANGLE_COLUMN
                );
            }
            add_estimates(&csv.display().to_string(), &e);
            results.insert(csv.display().to_string(), e.report);
        }
        None => {
            let plant = PlantParams {
                effects: args.plant_effects.0,
                ..blob_plant(&model)
            };
            let movements = pipeline::simulate_test_movements(&plant, args.movement_seed, args.sensors.0)?;
            for (movement, e) in pipeline::evaluate_model(&model, Some(&f64_network), &movements)? {
                add_estimates(movement.name(), &e);
                results.insert(movement.name().to_string(), e.report);
            }
        }
    }
    if let Some(json) = &args.json {
        let mut value = serde_json::json!({
            "version": env!("CARGO_PKG_VERSION"),
            "model": args.model.display().to_string(),
            "data": args.data.as_ref().map(|p| p.display().to_string()),
            "data_grid": grid_json,
            "movement_seed": args.data.is_none().then_some(args.movement_seed),
            "sensory_set": model.sensory_set,
            "input_lowpass_time_constant_s": model.input_filter.map(|f| f.time_constant_s),
            "f64_note": "f64 = the blob's f32 weights evaluated in f64 arithmetic",
            "movements": results,
        });
        // Only with effects, so the ideal plant's files stay as they were.
        if let Some(report) = PlantEffectsReport::of(&args.plant_effects.0) {
            value["plant_effects"] = serde_json::to_value(report)?;
        }
        let mut text = serde_json::to_string_pretty(&value)?;
        text.push('\n');
        write_atomic(json, text.as_bytes())?;
    }
    if let Some(path) = &args.estimates {
        write_atomic(path, estimates.as_bytes())?;
    }
    if !quiet {
        println!(
            "{} ({} network, {} inputs, {} hidden{}); f64 = the stored weights in f64 arithmetic",
            args.model.display(),
            model.sensory_set.cli_name(),
            model.network.inputs(),
            model.network.hidden(),
            input_filter_note(model.input_filter.as_ref())
        );
    }
    // The table is the command's output: print it even with --quiet.
    print!("{}", summary_table(&results));
    Ok(())
}

/// `insideout flash-update`: the blob to the firmware over its link, with a progress bar.
pub fn run_flash_update(args: &crate::args::FlashUpdateArgs, quiet: bool) -> Result<()> {
    if !(args.timeout.is_finite() && args.timeout > 0.0) {
        bail!("--timeout {} must be a positive number of seconds", args.timeout);
    }
    let bar = if quiet || !std::io::stderr().is_terminal() {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(0)
    };
    bar.set_style(
        ProgressStyle::with_template("flash-update [{bar:30}] {pos}/{len} requests {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    let outcome = insideout_cli::flash_update::flash_update(
        &args.port,
        &args.file,
        std::time::Duration::from_secs_f64(args.timeout),
        &mut |done, total| {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
        },
    )?;
    bar.finish_and_clear();
    if !quiet {
        use insideout_cli::flash_update::describe_model;
        println!(
            "{} is the firmware's model now: slot {} (sequence {}), {} requests sent ({} replies lost and resent), \
             {:.2} s",
            args.file.display(),
            ["A", "B"][usize::from(outcome.slot.min(1))],
            outcome.sequence,
            outcome.requests_sent,
            outcome.lost_replies,
            outcome.seconds
        );
        let build = &outcome.build;
        println!(
            "firmware: {} board, tanh {}, protocol {}",
            build.board.name(),
            build.tanh.name(),
            build.protocol_version
        );
        println!("old model: {}", describe_model(&outcome.before));
        match &outcome.after {
            Some(after) => println!("new model: {}", describe_model(after)),
            None => println!(
                "new model: (the status after the commit went unanswered; ask with a status request)"
            ),
        }
    }
    Ok(())
}

pub fn run_inspect(file: &Path) -> Result<()> {
    let bytes = std::fs::read(file)
        .with_context(|| format!("cannot read the weight blob {} (check the path)", file.display()))?;
    let header = estimator::inspect(&bytes)
        .map_err(|e| anyhow::anyhow!("{} is not a readable insideout weight blob: {e}", file.display()))?;
    let p = &header.provenance;
    println!("file:             {}", file.display());
    println!("format version:   {}", header.format_version);
    println!(
        "bytes:            {} (encoded length {})",
        bytes.len(),
        header.encoded_len
    );
    match &header.signature {
        Some(t) => println!(
            "signature:        Ed25519 by key {}…, rollback version {} (check it: insideout verify --key KEY {})",
            trainer::signing::hex(&t.key_id),
            t.rollback_version,
            file.display()
        ),
        None => println!("signature:        none (unsigned)"),
    }
    println!(
        "CRC-32:           stored {:08x}, computed {:08x}: {}",
        header.crc_stored,
        header.crc_computed,
        if header.crc_ok() { "OK" } else { "MISMATCH" }
    );
    println!(
        "sensory set:      {} ({})",
        header.sensory_set.cli_name(),
        header.sensory_set.paper_name()
    );
    let columns: Vec<&str> = header
        .sensory_set
        .signals()
        .iter()
        .map(|s| s.column_name())
        .collect();
    println!("inputs:           {} ({})", header.inputs, columns.join(", "));
    println!("hidden units:     {}", header.hidden);
    println!("parameters:       {}", header.parameter_count());
    println!(
        "target range:     [{}, {}] rad",
        header.target_min_rad, header.target_max_rad
    );
    for (i, (lo, hi)) in header.input_min.iter().zip(&header.input_max).enumerate() {
        println!(
            "input range {i:>2}:   [{lo}, {hi}] {}",
            columns.get(i).copied().unwrap_or("")
        );
    }
    match &header.input_filter {
        Some(f) => println!(
            "input low-pass:   τ = {} ms at T = {} ms (α = {}), on every input",
            f.time_constant_s * 1e3,
            f.sample_period_s * 1e3,
            f.alpha
        ),
        None => println!("input low-pass:   none (the inputs as measured)"),
    }
    println!("provenance:");
    println!("  seed:             {}", p.seed);
    println!("  babbling seconds: {}", p.babbling_seconds);
    println!("  plant preset:     {}", p.plant_preset.as_str());
    println!("  training MSE:     {:e} rad²", p.training_mse_rad2);
    println!("  validation MSE:   {:e} rad²", p.validation_mse_rad2);
    println!("  test MSE:         {:e} rad²", p.test_mse_rad2);
    println!("  epochs run:       {} (best {})", p.epochs_run, p.best_epoch);
    println!("  stop reason:      {:?}", p.stop_reason);
    println!(
        "  training mode:    {} (bit 0 fast LM, bit 1 Nguyen–Widrow, bit 2 summed gradient)",
        p.training_mode
    );
    if !header.crc_ok() {
        bail!(
            "{}: CRC mismatch, the blob is corrupt; re-export it from the training run",
            file.display()
        );
    }
    Ok(())
}

pub fn run_export(args: &ExportArgs) -> Result<()> {
    if let Some(out) = &args.out {
        check_output_file_dir(out)?;
    }
    let (bytes, model) = read_model(&args.file)?;
    let exported = ExportedModel::new(bytes, &model);
    let source = args
        .file
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let text = match args.format {
        ExportFormat::Json => exported.to_json(),
        ExportFormat::CHeader => exported.to_c_header(&source, &args.prefix),
        ExportFormat::C => exported.to_c_estimator(&source, &args.prefix),
    };
    match &args.out {
        Some(out) => write_atomic(out, text.as_bytes())?,
        None => print!("{text}"),
    }
    Ok(())
}

/// The plant a blob was trained on, from its provenance label (the default plant, with a note, if it names none).
pub(crate) fn blob_plant(model: &HostModel) -> PlantParams {
    pipeline::blob_plant(model).unwrap_or_else(|| {
        eprintln!(
            "note: the blob's plant preset `{}` is not a preset; simulating the default plant",
            model.provenance.plant_preset.as_str()
        );
        PlantParams::default()
    })
}

/// The plan `insideout sweep` arguments describe.
pub fn sweep_plan(args: &SweepArgs) -> Result<SweepPlan, SweepError> {
    let mut plan = SweepPlan::published(args.experiment, args.seed);
    if let Some(values) = &args.values {
        plan.values = parse_values(args.experiment, values)?;
    }
    if let Some(trials) = args.trials {
        plan.trials = trials;
    }
    plan.settings.epochs = args.epochs;
    plan.settings.mode = args.mode.0;
    plan.settings.hidden = args.hidden;
    plan.settings.babbling_seconds = args.babbling_seconds;
    plan.settings.sets = args.sets.iter().map(|s| s.0).collect();
    plan.validate()?;
    Ok(plan)
}

/// The sweep's output directory (default `out/sweep-<experiment>`).
pub fn sweep_out_dir(args: &SweepArgs) -> PathBuf {
    args.out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("out/sweep-{}", args.experiment)))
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
    let plan = sweep_plan(args)?;
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    let run = SweepRun {
        plan: plan.clone(),
        out_dir: sweep_out_dir(args),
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
    let cpu_at_start = insideout_cli::sweep::report::runs::process_cpu_seconds();
    let cpu_since_start = || {
        insideout_cli::sweep::report::runs::process_cpu_seconds()
            .zip(cpu_at_start)
            .map(|(now, start)| now - start)
    };
    let so_far = Mutex::new(SweepOutcome::default());
    let warned = AtomicBool::new(false);
    let record_so_far = |update: &dyn Fn(&mut SweepOutcome)| {
        let mut outcome = so_far.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        update(&mut outcome);
        let record = RunRecord {
            in_progress: true,
            cpu_seconds: cpu_since_start(),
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
    bar.set_prefix(format!("sweep {}", plan.settings.experiment));
    let progress = |event: &SweepProgress| match event {
        SweepProgress::Start { pending, skipped } => {
            record_so_far(&|o| o.skipped = *skipped);
            bar.set_length(*pending as u64);
            if !quiet {
                eprintln!(
                    "sweep {}: shard {}, {pending} trials to run, {skipped} already finished, {jobs} at once",
                    plan.settings.experiment, args.shard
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
        SweepProgress::TakenElsewhere { value, trial } => {
            record_so_far(&|o| o.taken_elsewhere += 1);
            bar.inc(1);
            bar.set_message(format!("{value} #{trial}: another worker has it"));
        }
    };
    let outcome = run_sweep(&run, &progress)?;
    bar.finish_and_clear();
    record_file.write(&RunRecord {
        cpu_seconds: cpu_since_start(),
        ..RunRecord::new(command, &plan, args.shard, jobs, &outcome)
    })?;
    if !quiet {
        eprintln!(
            "sweep {}: {} trials run, {} skipped{}, {} failed in {:.1} s; results in {}",
            plan.settings.experiment,
            outcome.ran,
            outcome.skipped,
            match outcome.taken_elsewhere {
                0 => String::new(),
                n => format!(", {n} taken by another worker"),
            },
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
            plan.settings.experiment, outcome.not_started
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
        let engines: Vec<String> = outcome
            .engines
            .iter()
            .map(|(engine, n, _)| format!("{engine} ({n})"))
            .collect();
        println!("engines: {}", engines.join(", "));
    }
    for (engine, n, _) in outcome.engines.iter().filter(|(_, _, known)| !known) {
        eprintln!(
            "warning: {n} trials were computed by engine `{engine}`, unknown to this build (which computes `{}`); \
             they are merged, and the results page says so",
            trainer::lm::ENGINE
        );
    }
    Ok(())
}

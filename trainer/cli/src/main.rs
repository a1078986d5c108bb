//! `insideout`: simulate, babble, train, evaluate and export joint-angle estimators.
//!
//! Without a subcommand it runs the main job on built-in defaults (bio-inspired set, 15 hidden units, 15 s of
//! babbling, trainlm, up to 10 000 epochs) and writes `out/`. Every error ends the process with a non-zero exit code
//! and a message saying what to do.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use estimator::SensorySet;
use host_sim::{BabblingConfig, Movement, MovementConfig, PlantParams, SignalTable};
use trainer::evaluate::{evaluate, EvalData, F64Network, HostModel};
use trainer::export::{ExportedModel, EXPORT_FORMAT_VERSION};
use trainer::init::Initialisation;
use trainer::lm::{EpochRecord, LmConfig, LmMode};
use trainer::output::write_atomic;
use trainer::pipeline::{self, JobRequest, JobResult, TrainRequest};
use trainer::report::{summary_table, MovementReport};

#[derive(Parser, Debug)]
#[command(
    name = "insideout",
    version,
    about = "Estimate a tendon-driven joint's angle without a joint sensor (insideOut, Hagen et al. 2021)",
    long_about = "Without a subcommand: babble 15 s, train the bio-inspired 15-unit network, evaluate it on the four \
                  test movements and write out/model.postcard, out/report.json, out/training_curve.csv and PNG plots.",
    args_conflicts_with_subcommands = true
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// Output directory of the main job.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Seed of the main job (babbling, split and initialisation derive from it).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// No progress bar and no summary table (errors are still printed).
    #[arg(long, short, global = true)]
    quiet: bool,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Babble, train one network, evaluate it on the four test movements, write the outputs.
    Train(TrainArgs),
    /// Evaluate a weight blob on the four test movements or on a CSV with the simulator's column names.
    Evaluate(EvaluateArgs),
    /// Print a weight blob's header, provenance, dimensions and CRC status.
    Inspect {
        /// The weight blob (e.g. out/model.postcard).
        file: PathBuf,
    },
    /// Export a weight blob as JSON or as a C header.
    Export(ExportArgs),
    /// Write simulator data as CSV (one row per 1 ms sample; the columns `evaluate --data` reads).
    #[command(subcommand)]
    Simulate(SimulateCommand),
    /// Run one of the paper's five experiments (resumable; shardable with --shard i/n).
    Sweep(trainer::sweep::cli::SweepArgs),
    /// Merge sweep directories into tables, plots and (optionally) docs/results.md.
    Report(trainer::sweep::cli::ReportArgs),
}

#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
enum SetArg {
    All,
    Bio,
    MotorPosVel,
    AllMotor,
}

impl SetArg {
    fn set(self) -> SensorySet {
        match self {
            SetArg::All => SensorySet::AllAvailable,
            SetArg::Bio => SensorySet::BioInspired,
            SetArg::MotorPosVel => SensorySet::MotorPosVel,
            SetArg::AllMotor => SensorySet::AllMotor,
        }
    }
}

#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
enum ModeArg {
    /// MATLAB trainlm rules (SPEC §6.7–6.8), for parity with the paper.
    Trainlm,
    /// The faster damping update.
    Fast,
}

#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
enum InitArg {
    /// U[−1, 1] for every weight and bias (SPEC §9.1).
    Uniform,
    /// Nguyen–Widrow (SPEC §6.6).
    NguyenWidrow,
}

#[derive(Args, Debug)]
struct TrainArgs {
    /// Sensory set the network reads.
    #[arg(long, value_enum, default_value = "bio")]
    set: SetArg,
    /// Hidden units.
    #[arg(long, default_value_t = 15)]
    hidden: usize,
    /// Motor babbling duration (s).
    #[arg(long, visible_alias = "babbling-seconds", default_value_t = 15.0)]
    babble_seconds: f64,
    /// Seed (babbling, split and initialisation derive from it).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// LM variant.
    #[arg(long, value_enum, default_value = "trainlm")]
    mode: ModeArg,
    /// Epoch limit.
    #[arg(long, default_value_t = 10_000)]
    epochs: usize,
    /// Weight initialisation.
    #[arg(long, value_enum, default_value = "uniform")]
    init: InitArg,
    /// Seed of the test movements' reference trajectories.
    #[arg(long, default_value_t = 0)]
    movement_seed: u64,
    /// Tendon preset of the plant (SPEC §1.7): low (the paper's default), medium, high, very-high.
    #[arg(long, default_value = "low")]
    tendon: String,
    /// Motor damping preset: 0.5x, 1x (default), 2x.
    #[arg(long, default_value = "1x")]
    motor_damping: String,
    /// Integration sub-steps per 1 kHz babbling sample: 1, or 50 for the 20 µs babbling of the plant sweeps.
    #[arg(long, default_value_t = 1)]
    babbling_sub_steps: u32,
    /// Output directory.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Skip the PNG plots.
    #[arg(long)]
    no_plots: bool,
}

#[derive(Args, Debug)]
struct EvaluateArgs {
    /// The weight blob.
    #[arg(long)]
    model: PathBuf,
    /// A CSV with the simulator's column names; without it the four built-in test movements are used.
    #[arg(long)]
    data: Option<PathBuf>,
    /// Seed of the built-in movements' reference trajectories.
    #[arg(long, default_value_t = 0)]
    movement_seed: u64,
    /// Also write the evaluation as JSON to this file.
    #[arg(long)]
    json: Option<PathBuf>,
}

#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
enum ExportFormat {
    /// Every weight, the normalisation and the provenance.
    Json,
    /// A C header: `static const float` arrays, `#define`s for the dimensions, the blob as `uint8_t`.
    CHeader,
}

#[derive(Args, Debug)]
struct ExportArgs {
    /// The weight blob.
    file: PathBuf,
    /// Output format.
    #[arg(long, value_enum)]
    format: ExportFormat,
    /// Write to this file instead of standard output.
    #[arg(long, short)]
    out: Option<PathBuf>,
    /// Identifier prefix of the C header.
    #[arg(long, default_value = "insideout")]
    prefix: String,
}

#[derive(Subcommand, Debug)]
enum SimulateCommand {
    /// Motor babbling (SPEC §4), with hard stops.
    Babble {
        /// Duration (s).
        #[arg(long, default_value_t = 15.0)]
        seconds: f64,
        /// Seed of the babbling signal.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output CSV.
        #[arg(long)]
        out: PathBuf,
    },
    /// One feedback-linearised test movement (SPEC §3.5), its scored window.
    Movement {
        /// angle-sin-stiff-sin, angle-sin-stiff-step, angle-step-stiff-sin or angle-step-stiff-step.
        movement: String,
        /// Seed of the reference trajectory.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output CSV.
        #[arg(long)]
        out: PathBuf,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("insideout: error: {e:#}");
            if let Some(hint) = hint(&e) {
                eprintln!("hint: {hint}");
            }
            ExitCode::FAILURE
        }
    }
}

/// What to try next, for the errors whose message alone does not say it.
fn hint(e: &anyhow::Error) -> Option<&'static str> {
    use trainer::pipeline::PipelineError;
    match e.downcast_ref::<PipelineError>()? {
        PipelineError::Sim(host_sim::SimError::BabblingRetriesExhausted { .. }) => {
            Some("babbling that reaches both hard stops is rare for short runs: try a longer --babble-seconds or another --seed")
        }
        PipelineError::Sim(_) => Some("the simulator stopped; try another --seed or --movement-seed, or the default plant"),
        PipelineError::Data(_) => Some("the babbling data cannot be trained on; try another --seed or a longer --babble-seconds"),
        PipelineError::Train(_) => Some("try another --seed, --mode fast or --init nguyen-widrow"),
        _ => None,
    }
}

fn run(cli: Cli) -> Result<()> {
    let quiet = cli.quiet;
    match cli.command {
        None => {
            let job = JobRequest {
                train: TrainRequest {
                    seed: cli.seed,
                    ..TrainRequest::default()
                },
                out_dir: cli.out,
                ..JobRequest::default()
            };
            run_job(&job, quiet)
        }
        Some(Command::Train(args)) => {
            let label = format!("{}/{}", args.tendon, args.motor_damping);
            let Some(plant) = pipeline::plant_from_preset_label(&label) else {
                bail!(
                    "unknown plant preset --tendon {} --motor-damping {}; use --tendon low|medium|high|very-high \
                     and --motor-damping 0.5x|1x|2x",
                    args.tendon,
                    args.motor_damping
                );
            };
            let lm = LmConfig {
                mode: match args.mode {
                    ModeArg::Trainlm => LmMode::TrainLm,
                    ModeArg::Fast => LmMode::Fast,
                },
                epochs: args.epochs,
                ..LmConfig::default()
            };
            let job = JobRequest {
                train: TrainRequest {
                    sensory_set: args.set.set(),
                    hidden: args.hidden,
                    babbling_seconds: args.babble_seconds,
                    seed: args.seed,
                    plant,
                    babbling_sub_steps: args.babbling_sub_steps,
                    lm,
                    initialisation: match args.init {
                        InitArg::Uniform => Initialisation::Uniform,
                        InitArg::NguyenWidrow => Initialisation::NguyenWidrow,
                    },
                },
                movement_seed: args.movement_seed,
                out_dir: args.out,
                plots: !args.no_plots,
            };
            run_job(&job, quiet)
        }
        Some(Command::Evaluate(args)) => run_evaluate(&args, quiet),
        Some(Command::Inspect { file }) => run_inspect(&file),
        Some(Command::Export(args)) => run_export(&args),
        Some(Command::Simulate(cmd)) => run_simulate(cmd, quiet),
        Some(Command::Sweep(args)) => Ok(trainer::sweep::cli::sweep_command(&args, quiet)?),
        Some(Command::Report(args)) => Ok(trainer::sweep::cli::report_command(&args, quiet)?),
    }
}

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
            if r.epoch % 10 == 0 || r.epoch < 10 {
                bar.set_message(format!(
                    "MSE {:.3e} val {:.3e} μ {:.1e}",
                    r.train_mse_rad2, r.validation_mse_rad2, r.mu
                ));
            }
        } else if self.lines && r.epoch > 0 && r.epoch % Self::LINE_EVERY_EPOCHS == 0 {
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

fn run_job(job: &JobRequest, quiet: bool) -> Result<()> {
    let started = Instant::now();
    let progress = Progress::new(job.train.lm.epochs, quiet);
    let result = pipeline::run_job(job, &mut |r| progress.epoch(r));
    progress.finish();
    let JobResult { report, written, .. } =
        result.with_context(|| format!("the run wrote nothing to {}", job.out_dir.display()))?;
    if !quiet {
        let t = &report.training;
        println!(
            "{} network, H = {}, {} s babbling, seed {}, {}: {} epochs, best {} ({}), best validation MSE {:.3e} rad², \
             training {:.1} s",
            report.sensory_set,
            report.hidden,
            report.babbling_seconds,
            report.seed,
            report.mode,
            t.epochs,
            t.best_epoch,
            t.stop_reason,
            t.best_val_mse,
            t.seconds
        );
        print!("{}", summary_table(&report.movements));
        println!("wrote:");
        for path in &written {
            println!("  {}", path.display());
        }
        println!("total {:.1} s", started.elapsed().as_secs_f64());
    }
    Ok(())
}

fn read_model(path: &Path) -> Result<(Vec<u8>, HostModel)> {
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

fn run_evaluate(args: &EvaluateArgs, quiet: bool) -> Result<()> {
    if let Some(json) = &args.json {
        pipeline::check_output_file_dir(json)?;
    }
    let (_, model) = read_model(&args.model)?;
    let f64_network = F64Network::from_network(&model.network);
    let mut results: std::collections::BTreeMap<String, MovementReport> = Default::default();
    match &args.data {
        Some(csv) => {
            let table =
                SignalTable::read_csv(csv).with_context(|| format!("cannot read {}", csv.display()))?;
            let data = EvalData::from_table(csv, model.sensory_set, &table)?;
            let e = evaluate(&model.network, Some(&f64_network), &data)?;
            if data.joint_angle_rad.is_none() && !quiet {
                eprintln!(
                    "note: {} has no `{}` column, so only the extrapolation fraction is known",
                    csv.display(),
                    estimator::JOINT_ANGLE_COLUMN
                );
            }
            results.insert(csv.display().to_string(), e.report);
        }
        None => {
            let label = model.provenance.plant_preset.as_str();
            let plant = pipeline::plant_from_preset_label(label).unwrap_or_else(|| {
                eprintln!(
                    "note: the blob's plant preset `{label}` is not a preset; simulating the default plant"
                );
                PlantParams::default()
            });
            let movements = pipeline::simulate_test_movements(&plant, args.movement_seed)?;
            for (name, e) in pipeline::evaluate_model(&model, Some(&f64_network), &movements)? {
                results.insert(name, e.report);
            }
        }
    }
    if let Some(json) = &args.json {
        let mut text = serde_json::to_string_pretty(&serde_json::json!({
            "version": env!("CARGO_PKG_VERSION"),
            "model": args.model.display().to_string(),
            "data": args.data.as_ref().map(|p| p.display().to_string()),
            "movement_seed": args.data.is_none().then_some(args.movement_seed),
            "sensory_set": model.sensory_set.cli_name(),
            "f64_note": "f64 = the blob's f32 weights evaluated in f64 arithmetic",
            "movements": results,
        }))?;
        text.push('\n');
        write_atomic(json, text.as_bytes())?;
    }
    if !quiet {
        println!(
            "{} ({} network, {} inputs, {} hidden); f64 = the stored weights in f64 arithmetic",
            args.model.display(),
            model.sensory_set.cli_name(),
            model.network.inputs(),
            model.network.hidden()
        );
    }
    // The table is the command's output: print it even with --quiet.
    print!("{}", summary_table(&results));
    Ok(())
}

fn run_inspect(file: &Path) -> Result<()> {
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

fn exported_model(bytes: Vec<u8>, model: &HostModel) -> Result<ExportedModel> {
    let net = &model.network;
    let (t_min, t_max) = net.target_range_rad();
    let mut w1 = Vec::with_capacity(net.inputs() * net.hidden());
    for j in 0..net.hidden() {
        w1.extend_from_slice(&net.w1_row(j).context("hidden row out of range")?);
    }
    let crc = estimator::inspect(&bytes)
        .ok()
        .map(|h| format!("{:08x}", h.crc_stored));
    Ok(ExportedModel {
        export_format_version: EXPORT_FORMAT_VERSION,
        sensory_set: model.sensory_set.cli_name().to_string(),
        sensory_set_code: model.sensory_set.code(),
        input_columns: model
            .sensory_set
            .signals()
            .iter()
            .map(|s| s.column_name().to_string())
            .collect(),
        inputs: net.inputs(),
        hidden: net.hidden(),
        input_min: net.input_min().to_vec(),
        input_max: net.input_max().to_vec(),
        target_min_rad: t_min,
        target_max_rad: t_max,
        w1,
        b1: net.b1().to_vec(),
        w2: net.w2().to_vec(),
        b2: net.b2(),
        provenance: serde_json::to_value(&model.provenance)?,
        blob_len: bytes.len(),
        blob: bytes,
        blob_crc32: crc,
    })
}

fn run_export(args: &ExportArgs) -> Result<()> {
    if let Some(out) = &args.out {
        pipeline::check_output_file_dir(out)?;
    }
    let (bytes, model) = read_model(&args.file)?;
    let exported = exported_model(bytes, &model)?;
    let source = args
        .file
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let text = match args.format {
        ExportFormat::Json => exported.to_json(),
        ExportFormat::CHeader => exported.to_c_header(&source, &args.prefix),
    };
    match &args.out {
        Some(out) => write_atomic(out, text.as_bytes())?,
        None => print!("{text}"),
    }
    Ok(())
}

fn run_simulate(cmd: SimulateCommand, quiet: bool) -> Result<()> {
    let (table, out, what) = match cmd {
        SimulateCommand::Babble { seconds, seed, out } => {
            pipeline::check_output_file_dir(&out)?;
            let config = BabblingConfig {
                duration_s: seconds,
                seed,
                ..BabblingConfig::default()
            };
            let babbling = host_sim::babble(&config).context("babbling failed")?;
            let what = format!(
                "{} samples of {seconds} s babbling, seed {seed}, {} retries",
                babbling.recording.len(),
                babbling.retries
            );
            (babbling.recording.to_table(), out, what)
        }
        SimulateCommand::Movement { movement, seed, out } => {
            let names: Vec<&str> = Movement::ALL.iter().map(|m| m.cli_name()).collect();
            let Some(m) = Movement::from_cli_name(&movement) else {
                bail!("unknown movement `{movement}`; use one of: {}", names.join(", "));
            };
            pipeline::check_output_file_dir(&out)?;
            let run = host_sim::simulate_movement(&MovementConfig::main(m, seed))
                .with_context(|| format!("simulating {movement} failed"))?;
            let what = format!(
                "{} scored samples of {movement}, seed {seed}, {} excluded out of bounds",
                run.recording.len(),
                run.excluded_out_of_bounds
            );
            (run.recording.to_table(), out, what)
        }
    };
    table
        .write_csv(&out)
        .with_context(|| format!("cannot write {}", out.display()))?;
    if !quiet {
        println!("wrote {} ({what})", out.display());
    }
    Ok(())
}

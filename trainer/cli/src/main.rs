//! `insideout`: simulate, babble, train, evaluate and export joint-angle estimators, and run the paper's experiments.
//!
//! Without a subcommand it runs the main job on built-in defaults (bio-inspired set, 15 hidden units, 15 s of
//! babbling, trainlm, up to 10 000 epochs) and writes `out/`. Every error ends the process with a non-zero exit code
//! and a message saying what to do.

mod args;
mod closed_loop_command;
mod commands;
mod signing_commands;
mod simulate_command;

use std::process::ExitCode;

use anyhow::Result;
use clap::parser::ValueSource;
use clap::{CommandFactory, FromArgMatches};
use host_sim::{PlantPreset, SimError};
use insideout_cli::job::{JobError, JobRequest};
use trainer::lm::LmConfig;
use trainer::pipeline::{PipelineError, TrainRequest};

use args::{Cli, Command};

fn main() -> ExitCode {
    let cli = parse_cli();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("insideout: error: {}", error_message(&e));
            if let Some(hint) = hint(&e) {
                eprintln!("hint: {hint}");
            }
            ExitCode::FAILURE
        }
    }
}

/// The command line. `--out` and `--seed` before a subcommand are the main job's and conflict with it; the global
/// `--quiet` goes anywhere (clap's `args_conflicts_with_subcommands` would refuse `insideout --quiet evaluate`, so
/// the conflict is checked here).
fn parse_cli() -> Cli {
    let mut command = Cli::command();
    let matches = command.get_matches_mut();
    if let Some((name, _)) = matches.subcommand() {
        for flag in ["out", "seed"] {
            if matches.value_source(flag) == Some(ValueSource::CommandLine) {
                command
                    .error(
                        clap::error::ErrorKind::ArgumentConflict,
                        format!(
                            "--{flag} before a subcommand is the main job's; give it after `{name}` (`insideout \
                             {name} --{flag} …`)"
                        ),
                    )
                    .exit();
            }
        }
    }
    Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit())
}

/// The error and its causes, `: `-separated, leaving out a cause whose text the message already holds (most of our
/// errors embed their source in their own text).
fn error_message(e: &anyhow::Error) -> String {
    let mut message = e.to_string();
    for cause in e.chain().skip(1) {
        let text = cause.to_string();
        if !message.contains(&text) {
            message.push_str(": ");
            message.push_str(&text);
        }
    }
    message
}

/// What to try next, for the errors whose message alone does not say it.
fn hint(e: &anyhow::Error) -> Option<&'static str> {
    let pipeline = match e.downcast_ref::<JobError>() {
        Some(JobError::Pipeline(p)) => p,
        _ => e.downcast_ref::<PipelineError>()?,
    };
    match pipeline {
        PipelineError::Sim(SimError::BabblingRetriesExhausted { .. }) => Some(
            "babbling that reaches both hard stops is rare for short runs: try a longer --babble-seconds or another \
             --seed",
        ),
        PipelineError::Sim(_) => {
            Some("the simulator stopped; try another --seed or --movement-seed, or the default plant")
        }
        PipelineError::Data(_) => {
            Some("the babbling data cannot be trained on; try another --seed or a longer --babble-seconds")
        }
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
            commands::run_job(&job, quiet)
        }
        Some(Command::Train(args)) => {
            let plant = PlantPreset {
                tendon: args.tendon.0,
                damping: args.motor_damping.0,
            };
            let job = JobRequest {
                train: TrainRequest {
                    sensory_set: args.set.0,
                    hidden: args.hidden,
                    babbling_seconds: args.babble_seconds,
                    seed: args.seed,
                    plant: host_sim::PlantParams {
                        effects: args.plant_effects.0,
                        ..plant.params()
                    },
                    babbling_sub_steps: args.babbling_sub_steps,
                    lm: LmConfig {
                        mode: args.mode.0,
                        epochs: args.epochs,
                        jtj: args.engine.0,
                        ..LmConfig::default()
                    },
                    initialisation: args.init.0,
                    sensors: args.sensors.0,
                    input_filter: args.input_lowpass.0,
                },
                movement_seed: args.movement_seed,
                out_dir: args.out,
                plots: !args.no_plots,
                data: args.data,
                map: args.map,
                resample: args.resample.map(|r| r.0),
            };
            commands::run_job(&job, quiet)?;
            if let Some(key) = &args.sign_key {
                let model = job.out_dir.join("model.postcard");
                let version = signing_commands::sign_file(key, &model, args.rollback_version, None)?;
                if !quiet {
                    println!("signed {} at rollback version {version}", model.display());
                }
            }
            Ok(())
        }
        Some(Command::Keygen(args)) => signing_commands::run_keygen(&args, quiet),
        Some(Command::Sign(args)) => signing_commands::run_sign(&args, quiet),
        Some(Command::Verify(args)) => signing_commands::run_verify(&args, quiet),
        Some(Command::Evaluate(args)) => commands::run_evaluate(&args, quiet),
        Some(Command::Inspect { file }) => commands::run_inspect(&file),
        Some(Command::Export(args)) => commands::run_export(&args),
        Some(Command::FlashUpdate(args)) => commands::run_flash_update(&args, quiet),
        Some(Command::Simulate(cmd)) => simulate_command::run_simulate(cmd, quiet),
        Some(Command::ClosedLoop(args)) => closed_loop_command::run_closed_loop(&args, quiet),
        Some(Command::Sweep(args)) => Ok(commands::sweep_command(&args, quiet)?),
        Some(Command::Report(args)) => Ok(commands::report_command(&args, quiet)?),
    }
}

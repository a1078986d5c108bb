//! `insideout simulate`: babbling, a test movement or a babbling plan written as CSV, with a provenance JSON beside
//! it when the plant has effects (and always for a plan).

use anyhow::{bail, Context, Result};
use host_sim::{BabblingConfig, MovementConfig, PlantParams, PlantPreset, SignalTable};
use insideout_cli::job::check_output_file_dir;
use insideout_cli::job_report::PlantEffectsReport;
use insideout_cli::output::write_atomic;

use crate::args::{PlanArgs, SimulateCommand};

/// `insideout simulate`.
pub fn run_simulate(cmd: SimulateCommand, quiet: bool) -> Result<()> {
    let (table, out, what, effects) = match cmd {
        SimulateCommand::Plan(args) => return run_plan(&args, quiet),
        SimulateCommand::Babble {
            seconds,
            seed,
            sensors,
            plant_effects,
            out,
        } => {
            check_output_file_dir(&out)?;
            let config = BabblingConfig {
                duration_s: seconds,
                seed,
                plant: PlantParams {
                    effects: plant_effects.0,
                    ..PlantParams::default()
                },
                ..BabblingConfig::default()
            };
            let effects = PlantEffectsReport::of(&plant_effects.0).map(|r| {
                r.provenance_json(serde_json::json!({
                    "babbling_seconds": seconds, "seed": seed, "sensors": sensors.0, "plant": config.plant,
                }))
            });
            let babbling = host_sim::babble(&config).context("babbling failed")?;
            let what = format!(
                "{} samples of {seconds} s babbling, seed {seed}, {} retries, {} sensors",
                babbling.recording.len(),
                babbling.retries,
                sensors.0
            );
            let measured = sensors
                .0
                .model()
                .apply(&babbling.recording, trainer::seeds::Seeds::derive(seed).sensors)?;
            (measured.to_table(), out, what, effects)
        }
        SimulateCommand::Movement {
            movement,
            seed,
            plant_effects,
            out,
        } => {
            let (m, movement) = (movement.0, movement.0.cli_name());
            check_output_file_dir(&out)?;
            let config = MovementConfig {
                plant: PlantParams {
                    effects: plant_effects.0,
                    ..PlantParams::default()
                },
                ..MovementConfig::main(m, seed)
            };
            let run = host_sim::simulate_movement(&config)
                .with_context(|| format!("simulating {movement} failed"))?;
            let effects = PlantEffectsReport::of(&plant_effects.0).map(|r| {
                r.provenance_json(serde_json::json!({
                    "movement": movement, "seed": seed, "plant": config.plant,
                    "max_angle_error_rad": run.max_angle_error_rad,
                }))
            });
            let what = format!(
                "{} scored samples of {movement}, seed {seed}, {} excluded out of bounds",
                run.recording.len(),
                run.excluded_out_of_bounds
            );
            (run.recording.to_table(), out, what, effects)
        }
    };
    table
        .write_csv(&out)
        .with_context(|| format!("cannot write {}", out.display()))?;
    if let Some(provenance) = effects {
        let json = out.with_extension("json");
        write_atomic(&json, provenance.as_bytes())?;
        if !quiet {
            println!(
                "wrote {} (the plant effects and the simulation's parameters)",
                json.display()
            );
        }
    }
    if !quiet {
        println!("wrote {} ({what})", out.display());
    }
    Ok(())
}

/// `insideout simulate plan`: the torque schedule of an accepted babbling run, in N·m and in the robot's command
/// units, and a JSON file with every parameter and the acceptance on the simulated plant.
fn run_plan(args: &PlanArgs, quiet: bool) -> Result<()> {
    if !(args.scale.is_finite() && args.scale != 0.0) {
        bail!("--scale {} must be a finite, non-zero number", args.scale);
    }
    if !args.offset.is_finite() {
        bail!("--offset {} must be a finite number", args.offset);
    }
    let json_path = args.out.with_extension("json");
    if json_path == args.out {
        bail!(
            "--out {} must not end in .json: the parameters go to that name",
            args.out.display()
        );
    }
    check_output_file_dir(&args.out)?;
    let plant = PlantPreset {
        tendon: args.tendon.0,
        damping: args.motor_damping.0,
    };
    let config = BabblingConfig {
        duration_s: args.seconds,
        seed: args.seed,
        plant: plant.params(),
        ..BabblingConfig::default()
    };
    let babbling = host_sim::babble(&config).context(
        "no babbling run with this seed met the acceptance rule on the simulated plant (SPEC §4.4); try another \
         --seed or a longer --seconds",
    )?;
    let rec = &babbling.recording;
    let command = |motor: usize| -> Vec<f64> {
        rec.motor_torque_nm(motor)
            .iter()
            .map(|t| t * args.scale + args.offset)
            .collect()
    };
    let table = SignalTable::from_columns(vec![
        ("time_s".to_string(), rec.time_s().to_vec()),
        ("motor1_torque_nm".to_string(), rec.motor_torque_nm(0).to_vec()),
        ("motor2_torque_nm".to_string(), rec.motor_torque_nm(1).to_vec()),
        ("motor1_command".to_string(), command(0)),
        ("motor2_command".to_string(), command(1)),
    ])?;
    let mut text = serde_json::to_string_pretty(&serde_json::json!({
        "version": env!("CARGO_PKG_VERSION"),
        "what": "babbling plan: apply motorN_command from each time_s on (zero-order hold); SPEC §4",
        "plan": args.out.display().to_string(),
        "samples": rec.len(),
        "sample_period_s": config.plant.dt_s,
        "babbling": config,
        "plant_preset": plant.to_string(),
        "accepted_on_simulated_plant": true,
        "rejected_attempts_before": babbling.retries,
        "slack_rejections": babbling.slack_rejections,
        "range_rejections": babbling.range_rejections,
        "fraction_of_samples_at_hard_stops": babbling.fraction_at_hard_stops(),
        "command": {"scale": args.scale, "offset": args.offset, "unit": args.unit, "from": "torque_nm"},
    }))?;
    text.push('\n');
    // Both or neither: a plan never stands without its parameters.
    table
        .write_csv(&args.out)
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    if let Err(e) = write_atomic(&json_path, text.as_bytes()) {
        let _ = std::fs::remove_file(&args.out);
        return Err(e).context(format!("{} was removed again", args.out.display()));
    }
    if !quiet {
        println!(
            "wrote {} ({} samples, {} s, seed {}: accepted on the simulated {plant} plant after {} rejected \
             attempts) and {}",
            args.out.display(),
            rec.len(),
            args.seconds,
            args.seed,
            babbling.retries,
            json_path.display()
        );
    }
    Ok(())
}

//! `insideout closed-loop`: the movement on the blob's estimate (the host's estimator, a firmware's estimates, or a
//! firmware's whole control loop) beside the true state; prints the tracking errors and what the link did.

use anyhow::{bail, Context, Result};
use insideout_cli::closed_loop::Source;
use insideout_cli::firmware_link::{self, FirmwareController, FirmwareEstimator};

use crate::args::ClosedLoopArgs;
use crate::commands::{blob_plant, read_model};

/// `insideout closed-loop`: the movement on the blob's estimate and on the true state; prints both tracking errors.
pub fn run_closed_loop(args: &ClosedLoopArgs, quiet: bool) -> Result<()> {
    if !(args.torque_limit.is_finite() && args.torque_limit > 0.0) {
        bail!(
            "--torque-limit {} must be a positive number of N·m",
            args.torque_limit
        );
    }
    let (_, model) = read_model(&args.model)?;
    let plant = host_sim::PlantParams {
        effects: args.plant_effects.0,
        ..blob_plant(&model)
    };
    let feedback = args.feedback(model.sensory_set);
    let mut request = trainer::closed_loop::ClosedLoopRequest {
        movement: args.movement.0,
        movement_seed: args.movement_seed,
        seconds: args.seconds,
        feedback,
        torque_limit_nm: args.torque_limit,
        sensors: args.sensors.0,
        sensor_seed: args.sensor_seed,
        controller: args.portable_controller(),
    };
    let timeout = std::time::Duration::from_secs_f64(args.reply_timeout);
    if args.port.is_some() && !(args.reply_timeout.is_finite() && args.reply_timeout > 0.0) {
        bail!(
            "--reply-timeout {} must be a positive number of seconds",
            args.reply_timeout
        );
    }
    // With --port: the firmware estimates (the paper's controller on the host), or estimates and controls (a
    // portable controller: the firmware's control loop, no delay: it estimates the sample it is sent).
    let mut firmware: Option<FirmwareEstimator<'_, Box<dyn std::io::Write + Send>>> = None;
    let mut firmware_controller: Option<FirmwareController<'_, Box<dyn std::io::Write + Send>>> = None;
    if let Some(port) = &args.port {
        let (reader, writer) = firmware_link::open_link(port)
            .with_context(|| format!("cannot open the firmware link {port}"))?;
        let replies = firmware_link::spawn_replies(reader);
        let mut estimator = FirmwareEstimator::new(writer, replies, &model, timeout);
        estimator
            .check()
            .with_context(|| format!("the firmware on {port}"))?;
        match (args.controller.kind(), &mut request.controller) {
            (Some(kind), Some(_)) => {
                request.feedback.delay_samples = 0;
                let controller = FirmwareController::start(
                    estimator.into_link(),
                    &model,
                    kind,
                    request.feedback.filter,
                    args.link_timeout,
                    timeout,
                )
                .with_context(|| format!("the firmware on {port}"))?;
                firmware_controller = Some(controller);
            }
            _ => firmware = Some(estimator),
        }
    }
    let source = match (&mut firmware, &mut firmware_controller) {
        (Some(f), _) => Source::Estimator(f),
        (_, Some(c)) => Source::Controller(c),
        _ => Source::Host,
    };
    let mut outcome =
        insideout_cli::closed_loop::run_closed_loop(&model, &plant, &request, source, &args.out)?;
    if let Some(report) = insideout_cli::job_report::PlantEffectsReport::of(&plant.effects) {
        let json = args
            .out
            .join(format!("closed_loop_{}.json", args.movement.0.name()));
        let provenance = report.provenance_json(serde_json::json!({
            "model": args.model.display().to_string(),
            "movement": args.movement.0.cli_name(),
            "movement_seed": args.movement_seed,
            "sensors": args.sensors.0,
            "sensor_seed": args.sensor_seed,
            "plant": plant,
        }));
        insideout_cli::output::write_atomic(&json, provenance.as_bytes())?;
        outcome.written.push(json);
    }
    let feedback = request.feedback;
    let (comparison, written) = (&outcome.comparison, &outcome.written);
    let movement = args.movement.0.name();
    let describe = |what: &str, run: &host_sim::ClosedLoopRun| {
        let tracking = match run.tracking_error_deg() {
            Some((rms, max)) => format!("tracking RMS {rms:.4}°, max {max:.4}°"),
            None => "no sample in the scored window".to_string(),
        };
        let end = match &run.ended_early {
            Some(e) => format!("; ENDED at step {} ({:.3} s): {}", e.step, e.time_s, e.reason),
            None => String::new(),
        };
        format!("{what}: {} steps, {tracking}{end}", run.time_s.len())
    };
    // The comparison is the command's output: print it even with --quiet.
    let controller = match &request.controller {
        None => "the paper's controller (f64)".to_string(),
        Some(c) => format!(
            "the {} controller ({})",
            c.settings.kind().name(),
            c.precision.name()
        ),
    };
    println!(
        "{movement}, {} network, {controller}, {}, {} sensors:",
        model.sensory_set,
        feedback.label(),
        args.sensors.0
    );
    println!("  {}", describe("estimate feedback  ", &comparison.estimated));
    println!(
        "  {}",
        describe(
            "true-state feedback, the paper's controller",
            &comparison.true_state
        )
    );
    if let Some(same) = &comparison.same_controller {
        println!("  {}", describe("true joint state, same controller", same));
    }
    if let (Some((est, _)), Some((truth, _))) = (
        comparison.estimated.tracking_error_deg(),
        comparison.true_state.tracking_error_deg(),
    ) {
        println!("  RMS ratio estimate / true state: {:.3}", est / truth);
        if let Some((same, _)) = comparison
            .same_controller
            .as_ref()
            .and_then(|r| r.tracking_error_deg())
        {
            println!(
                "  RMS ratio estimate / true joint state, same controller: {:.3}",
                est / same
            );
        }
    }
    if !quiet {
        let (flagged, total) = comparison.extrapolating;
        println!(
            "  {flagged} of {total} estimates flagged extrapolating; {:.0} control steps/s",
            comparison.steps_per_s
        );
        for path in written {
            println!("wrote {}", path.display());
        }
    }
    if let (Some(firmware), Some(port)) = (&firmware, &args.port) {
        let st = &firmware.stats;
        println!(
            "  firmware on {port}: {} requests, {} answered, {} lost, {} late, {} refused",
            st.requests, st.answered, st.lost, st.late, st.refused
        );
        match st.first_difference {
            None => println!("  every estimate bit-identical to the host's f32 estimator"),
            Some((n, fw, host)) => println!(
                "  {} estimates differ from the host's f32 estimator; the first, request {n}: firmware {fw:e} rad, \
                 host {host:e} rad",
                st.differing
            ),
        }
        if let Some(failure) = &st.failure {
            println!("  {failure}");
        }
    }
    if let (Some(controller), Some(port)) = (&firmware_controller, &args.port) {
        let st = &controller.stats;
        println!(
            "  firmware on {port} (its control loop): {} requests, {} answered, {} lost, {} late, {} refused",
            st.requests, st.answered, st.lost, st.late, st.refused
        );
        match st.first_difference {
            None => println!("  every torque bit-identical to the host's copy of the control loop"),
            Some((n, fw, host)) => println!(
                "  {} steps' torques differ from the host's copy of the control loop; the first, request {n}: \
                 motor 1 firmware {fw:e} N·m, host {host:e} N·m",
                st.differing
            ),
        }
        if let Some(failure) = &comparison.estimated.remote_failure {
            println!("  {failure}");
        }
    }
    if comparison.estimated.ended_early.is_some() {
        bail!("the closed loop on the estimate ended early (see above); the outputs hold the samples up to then");
    }
    Ok(())
}

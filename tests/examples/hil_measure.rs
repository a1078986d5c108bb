//! Measures the firmware under QEMU, on every core: instructions per 6-15-1 estimate (`-icount` + SysTick,
//! calibrated), the estimate path's stack, the peak stack since boot,
//! the control task's worst case (the RTIC firmware) on estimate frames and on control frames of each controller in
//! closed loop, and frames per second through the HIL link. Prints markdown tables (firmware-example/README.md,
//! Measurements).
//!
//! ```sh
//! cargo run --release -p insideout-tests --example hil_measure
//! ```
//! The harness builds every firmware it runs (`Firmware::build`). The model is the HIL tests' 6-15-1
//! bio-inspired fixture (the paper's default size, briefly trained).

use std::time::{Duration, Instant};

use estimator::SensorySet;
use firmware_example::protocol::ControlFilter;
use firmware_example::{ControllerKind, Reply, Request};
use host_sim::{ClosedLoopConfig, Movement, MovementConfig, SensorPreset};
use insideout_tests::control::run_in_firmware;
use insideout_tests::fixtures;
use insideout_tests::{Firmware, FirmwareSpec, HarnessError, HilBoard, QemuOptions, QemuSession};

/// QEMU `-icount shift=3`: 8 ns of virtual time per instruction.
const ICOUNT_SHIFT: u8 = 3;
const REPETITIONS: u16 = 200;
const STREAM_FRAMES: usize = 2_000;

/// One core to measure: a label, the board whose image it runs, and a machine override.
struct Core {
    label: &'static str,
    board: HilBoard,
    machine: Option<(&'static str, Option<&'static str>)>,
}

const CORES: [Core; 5] = [
    Core {
        label: "Cortex-M0 (microbit, soft-float)",
        board: HilBoard::Microbit,
        machine: None,
    },
    Core {
        label: "Cortex-M4F (mps2-an386)",
        board: HilBoard::Mps2An386,
        machine: None,
    },
    Core {
        label: "Cortex-M4F (netduinoplus2, STM32F405)",
        board: HilBoard::NetduinoPlus2,
        machine: None,
    },
    Core {
        label: "Cortex-M33 (mps2-an505)",
        board: HilBoard::Mps2An505,
        machine: None,
    },
    Core {
        label: "Cortex-M7 (mps2-an500, the mps2-an386 image)",
        board: HilBoard::Mps2An386,
        machine: Some(("mps2-an500", Some("cortex-m7"))),
    },
];

fn options(
    firmware: &Firmware,
    blob: &std::path::Path,
    machine: Option<(&'static str, Option<&'static str>)>,
) -> QemuOptions {
    let mut options = QemuOptions::new(firmware);
    options.blob = Some(blob.to_path_buf());
    options.timeout = Duration::from_secs(300);
    options.icount_shift = Some(ICOUNT_SHIFT);
    options.machine_override = machine;
    options
}

fn main() -> Result<(), HarnessError> {
    let seed = 2021;
    let (blob, _) = fixtures::trained_blob(SensorySet::BioInspired, 15, 3.0, 100, seed).expect("training");
    let blob_path = blob.write_to(&std::env::temp_dir().join("insideout-hil-measure.blob"))?;
    let windows = fixtures::movement_windows(500, seed);
    let inputs: Vec<Vec<f32>> = windows
        .iter()
        .flat_map(|w| w.sensor_rows(SensorySet::BioInspired).into_iter().step_by(100))
        .collect();

    println!("| core | instructions per estimate: mean (min–max) over {} inputs | estimate stack (B) | peak stack (B) | peak stack after 200 control steps (B) |", inputs.len());
    println!("|---|---|---|---|---|");
    let control_blob = fixtures::with_input_lowpass(&blob, 1.5e-3);
    let control_blob_path =
        control_blob.write_to(&std::env::temp_dir().join("insideout-hil-measure-control.blob"))?;
    let control_config = ClosedLoopConfig {
        seconds: Some(0.2),
        sensors: SensorPreset::Typical.model(),
        sensor_seed: 7,
        ..ClosedLoopConfig::new(MovementConfig::main(Movement::AngleSinStiffSin, seed))
    };
    // `INSIDEOUT_MEASURE_CORES=M4F` measures only the cores whose label contains it.
    let only = std::env::var("INSIDEOUT_MEASURE_CORES").ok();
    for core in CORES
        .iter()
        .filter(|c| only.as_deref().is_none_or(|o| c.label.contains(o)))
    {
        {
            let spec = FirmwareSpec {
                board: core.board,
                control_task: false,
                sensory_set: SensorySet::BioInspired,
                signed: false,
            };
            let firmware = Firmware::build(spec)?;
            // The deepest stack of the control path (a ControlStart, then PD steps) on the filtered network.
            let control_peak = {
                let mut control =
                    QemuSession::start_with(&options(&firmware, &control_blob_path, core.machine))?;
                let run = run_in_firmware(
                    &mut control,
                    &control_blob.model,
                    &control_config,
                    ControllerKind::Pd,
                    ControlFilter::Predictor,
                    10_000,
                )?;
                assert!(run.mismatches.is_empty(), "{:?}", run.mismatches);
                let peak = match control.request(&Request::Profile {
                    seq: 1,
                    sensors: heapless::Vec::from_slice(&inputs[0]).expect("6 values"),
                    repetitions: 1,
                })? {
                    Reply::Profile(report) => report.peak_stack_bytes,
                    other => panic!("unexpected reply {other:?}"),
                };
                control.stop();
                peak
            };
            let mut qemu = QemuSession::start_with(&options(&firmware, &blob_path, core.machine))?;
            let mut per_estimate = Vec::new();
            let (mut stack, mut peak) = (0, 0);
            let mut repetitions = REPETITIONS;
            for row in &inputs {
                let sensors: heapless::Vec<f32, 12> = heapless::Vec::from_slice(row).expect("6 values");
                let report = loop {
                    match qemu.request(&Request::Profile {
                        seq: 0,
                        sensors: sensors.clone(),
                        repetitions,
                    })? {
                        Reply::Profile(report) => break report,
                        // A slow core (soft-float): as many as SysTick's 24 bits can time.
                        Reply::Error {
                            error: firmware_example::FrameError::ProfileTooLong { max_repetitions },
                            ..
                        } if max_repetitions < repetitions => repetitions = max_repetitions,
                        other => panic!("{}: unexpected reply {other:?}", core.label),
                    }
                };
                per_estimate.push(report.instructions_per_estimate());
                stack = stack.max(report.estimate_stack_bytes);
                peak = peak.max(report.peak_stack_bytes);
            }
            qemu.stop();
            let n = per_estimate.len() as f64;
            let mean = per_estimate.iter().sum::<f64>() / n;
            let min = per_estimate.iter().copied().fold(f64::INFINITY, f64::min);
            let max = per_estimate.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            println!(
                "| {} | {mean:.0} ({min:.0}–{max:.0}) | {stack} | {peak} | {control_peak} |",
                core.label
            );
        }
    }

    if only.is_some() {
        return Ok(());
    }
    // The control task (RTIC, 1 kHz) on the M4F: its worst run over a stream of sensor frames.
    println!();
    println!(
        "| firmware | frames | control task, worst run with a frame (instructions) | without a frame | peak stack (B) |"
    );
    println!("|---|---|---|---|---|");
    {
        let board = HilBoard::Mps2An386;
        let spec = FirmwareSpec {
            board,
            control_task: true,
            sensory_set: SensorySet::BioInspired,
            signed: false,
        };
        let firmware = Firmware::build(spec)?;
        let mut qemu = QemuSession::start_with(&options(&firmware, &blob_path, None))?;
        let rows: Vec<Vec<f32>> = windows
            .iter()
            .flat_map(|w| w.sensor_rows(SensorySet::BioInspired))
            .take(400)
            .collect();
        let replies = qemu.estimate_stream(0, &rows, 4)?;
        assert!(replies.iter().all(|r| matches!(r, Reply::Estimate { .. })));
        let Reply::TaskStats(stats) = qemu.request(&Request::TaskStats { seq: 1 })? else {
            panic!("no task stats")
        };
        // The deepest stack since boot, the control and receive interrupts included.
        let peak = match qemu.request(&Request::Profile {
            seq: 2,
            sensors: heapless::Vec::from_slice(&rows[0]).expect("6 values"),
            repetitions: 1,
        })? {
            Reply::Profile(report) => report.peak_stack_bytes,
            other => panic!("unexpected reply {other:?}"),
        };
        qemu.stop();
        let idle = f64::from(stats.idle_worst_ticks) * f64::from(stats.calibration_instructions)
            / f64::from(stats.calibration_ticks.max(1));
        println!(
            "| {} control (RTIC, {} µs period) | {} | {:.0} | {idle:.0} | {peak} |",
            board.name(),
            stats.period_us,
            stats.frames,
            stats.worst_instructions()
        );
    }

    // The control task with the controller: each controller in closed loop (one movement, 1 s; PD and sliding mode on
    // typical sensors, FBL on ideal ones, as hil_control runs them) on the same network behind a 1.5 ms input
    // low-pass, a fresh session each so that the worst run is a control frame's.
    println!();
    println!(
        "| firmware | controller | control frames | control task, worst run (instructions) | peak stack (B) |"
    );
    println!("|---|---|---|---|---|");
    {
        let spec = FirmwareSpec {
            board: HilBoard::Mps2An386,
            control_task: true,
            sensory_set: SensorySet::BioInspired,
            signed: false,
        };
        let firmware = Firmware::build(spec)?;
        for kind in ControllerKind::ALL {
            let mut qemu = QemuSession::start_with(&options(&firmware, &control_blob_path, None))?;
            let sensors = if kind == ControllerKind::Fbl {
                SensorPreset::Ideal
            } else {
                SensorPreset::Typical
            };
            let config = ClosedLoopConfig {
                seconds: Some(1.0),
                sensors: sensors.model(),
                sensor_seed: 7,
                ..ClosedLoopConfig::new(MovementConfig::main(Movement::AngleSinStiffSin, seed))
            };
            let run = run_in_firmware(
                &mut qemu,
                &control_blob.model,
                &config,
                kind,
                ControlFilter::Predictor,
                10_000,
            )?;
            assert!(run.mismatches.is_empty(), "{:?}", run.mismatches);
            let Reply::TaskStats(stats) = qemu.request(&Request::TaskStats { seq: 1 })? else {
                panic!("no task stats")
            };
            let peak = match qemu.request(&Request::Profile {
                seq: 2,
                sensors: heapless::Vec::from_slice(&[0.0; 6]).expect("6 values"),
                repetitions: 1,
            })? {
                Reply::Profile(report) => report.peak_stack_bytes,
                other => panic!("unexpected reply {other:?}"),
            };
            qemu.stop();
            println!(
                "| mps2-an386 control | {} ({sensors} sensors{}) | {} | {:.0} | {peak} |",
                kind.name(),
                if run.run.ended_early.is_some() {
                    ", ended early"
                } else {
                    ""
                },
                stats.control_frames,
                stats.worst_instructions()
            );
        }
    }

    // Throughput: no icount (QEMU runs as fast as it can), the default board's one-loop firmware.
    println!();
    let firmware = Firmware::locate()?;
    let mut qemu = QemuSession::start(&firmware, Some(&blob_path), Duration::from_secs(120))?;
    let rows: Vec<Vec<f32>> = windows
        .iter()
        .flat_map(|w| w.sensor_rows(SensorySet::BioInspired))
        .cycle()
        .take(STREAM_FRAMES)
        .collect();
    for window in [1usize, 8] {
        let start = Instant::now();
        let replies = qemu.estimate_stream(0, &rows, window)?;
        let seconds = start.elapsed().as_secs_f64();
        assert!(replies.iter().all(|r| matches!(r, Reply::Estimate { .. })));
        println!(
            "HIL link ({}): {STREAM_FRAMES} estimate frames with {window} in flight in {seconds:.2} s = {:.0} frames/s",
            firmware.spec.label(),
            STREAM_FRAMES as f64 / seconds
        );
    }
    qemu.stop();
    Ok(())
}

//! Closed loop with the controller in the firmware under QEMU: the host simulates the plant and its sensors (the
//! typical preset's encoders and load cells, a fixed noise seed), sends one `Request::Control` a 1 ms step and
//! applies the torques the firmware answers. Every torque must be the host's own `ControlLoop<f32>`'s on the same
//! inputs, bit for bit, and the whole trajectory `host_sim::simulate_with_controller`'s. Then the supervisor through
//! the link: a non-finite input, and (the control task's watchdog) control frames that stop arriving.
//!
//! The firmware is the one `Firmware::locate` gives (`INSIDEOUT_HIL_BOARD`, `INSIDEOUT_HIL_CONTROL=1` for the RTIC
//! control-task firmware). `INSIDEOUT_HIL_CONTROLLERS=pd,sliding-mode,fbl` picks the controllers (all by default),
//! `INSIDEOUT_HIL_CONTROL_SECONDS` shortens each movement (2 s by default).

use std::path::PathBuf;
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use estimator::SensorySet;
use firmware_example::control::LINK_TIMEOUT_MS;
use firmware_example::protocol::{ControlFilter, FrameError, REFERENCE_LEN};
use firmware_example::{ControllerKind, Reply, Request, SafeReason};
use host_sim::control::{ControlSettings, PAPER_PLANT};
use host_sim::{
    simulate_with_controller, ClosedLoopConfig, ClosedLoopRun, ControllerTensions, Feedback, Movement,
    MovementConfig, PlantParams, PortableController, Precision, SensorPreset,
};
use insideout_tests::control::{host_filter, run_in_firmware, safe_reason, HostEstimator};
use insideout_tests::fixtures::{self, BlobFixture};
use insideout_tests::{Firmware, QemuSession};

const SEED: u64 = 2021;
const SENSOR_SEED: u64 = 7;
/// The bit-identity runs' link watchdog: long enough that a busy host (a reply later than 20 ms is common on a
/// loaded CI machine) never trips it; the watchdog test uses the documented 20 ms.
const PATIENT_LINK_TIMEOUT_MS: u16 = 10_000;

struct Setup {
    firmware: Firmware,
    /// The HIL suite's network (3 s of babbling, 100 epochs: on the typical sensors PD and sliding mode track
    /// within 1 % of what the HIL closed loop's 15 s, 1 500-epoch network gives) behind a 1.5 ms input low-pass, the
    /// recipe for typical sensors.
    blob: BlobFixture,
    blob_path: PathBuf,
}

fn setup() -> &'static Setup {
    static SETUP: OnceLock<Setup> = OnceLock::new();
    SETUP.get_or_init(|| {
        if !insideout_tests::qemu_available() {
            panic!("{}", insideout_tests::HarnessError::QemuMissing);
        }
        let firmware = Firmware::locate().unwrap_or_else(|e| panic!("{e}"));
        let (trained, _) = fixtures::trained_blob(SensorySet::BioInspired, 15, 3.0, 100, SEED)
            .unwrap_or_else(|e| panic!("training the HIL model: {e}"));
        let blob = fixtures::with_input_lowpass(&trained, 1.5e-3);
        let blob_path = blob
            .write_to(
                &PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
                    .join("hil-control")
                    .join("bio-lowpass.blob"),
            )
            .expect("write blob");
        Setup {
            firmware,
            blob,
            blob_path,
        }
    })
}

fn start_session(timeout: Duration) -> QemuSession {
    let s = setup();
    QemuSession::start(&s.firmware, Some(&s.blob_path), timeout).unwrap_or_else(|e| panic!("{e}"))
}

fn seconds() -> f64 {
    std::env::var("INSIDEOUT_HIL_CONTROL_SECONDS")
        .ok()
        .map_or(2.0, |s| {
            s.parse().expect("INSIDEOUT_HIL_CONTROL_SECONDS: seconds")
        })
}

/// The controllers `INSIDEOUT_HIL_CONTROLLERS` names (every one by default).
fn controllers() -> Vec<ControllerKind> {
    match std::env::var("INSIDEOUT_HIL_CONTROLLERS") {
        Err(_) => ControllerKind::ALL.to_vec(),
        Ok(names) => names
            .split(',')
            .map(|name| {
                ControllerKind::from_name(name.trim()).unwrap_or_else(|| {
                    panic!("INSIDEOUT_HIL_CONTROLLERS: {name} is none of fbl, pd, sliding-mode")
                })
            })
            .collect(),
    }
}

fn assert_same_trajectory(what: &str, host: &ClosedLoopRun, firmware: &ClosedLoopRun) {
    assert_eq!(host.ended_early, firmware.ended_early, "{what}");
    assert_eq!(host.time_s.len(), firmware.time_s.len(), "{what}");
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(
        bits(&host.joint_angle_rad),
        bits(&firmware.joint_angle_rad),
        "{what}: x1"
    );
    assert_eq!(
        bits(&host.estimated_angle_rad),
        bits(&firmware.estimated_angle_rad),
        "{what}: estimates"
    );
    assert_eq!(
        bits(&host.fed_back_angle_rad),
        bits(&firmware.fed_back_angle_rad),
        "{what}: fed-back angle"
    );
    for m in 0..2 {
        assert_eq!(
            bits(&host.torque_nm[m]),
            bits(&firmware.torque_nm[m]),
            "{what}: τ{}",
            m + 1
        );
    }
}

#[test]
fn the_host_simulators_plant_is_the_one_the_firmware_controls() {
    // The firmware's loop runs on PAPER_PLANT; simulate_with_controller on the movement's plant: the same bits.
    assert_eq!(
        host_sim::closed_loop::plant_constants(&PlantParams::default()),
        PAPER_PLANT
    );
    assert_eq!(
        MovementConfig::main(Movement::AngleSinStiffSin, SEED).plant,
        PlantParams::default()
    );
}

/// The controllers the firmware runs: PD and sliding mode on the typical sensors (the predictor and the observer),
/// the paper's feedback linearisation on ideal ones (on typical ones it loses the movement within a second).
const RUNS: [(ControllerKind, ControlFilter, SensorPreset); 3] = [
    (
        ControllerKind::Pd,
        ControlFilter::Predictor,
        SensorPreset::Typical,
    ),
    (
        ControllerKind::SlidingMode,
        ControlFilter::Observer { bandwidth_hz: 10.0 },
        SensorPreset::Typical,
    ),
    (ControllerKind::Fbl, ControlFilter::Predictor, SensorPreset::Ideal),
];

#[test]
fn the_firmwares_controller_is_the_hosts_bit_for_bit_on_every_movement() {
    let s = setup();
    let seconds = seconds();
    let mut qemu = start_session(Duration::from_secs(900));
    let started = Instant::now();
    let mut frames = 0;
    let chosen = controllers();
    for (kind, filter, sensors) in RUNS.into_iter().filter(|(kind, ..)| chosen.contains(kind)) {
        for movement in Movement::ALL {
            let what = format!(
                "{} ({filter:?}, {sensors} sensors) on {}",
                kind.name(),
                movement.cli_name()
            );
            let config = ClosedLoopConfig {
                seconds: Some(seconds),
                sensors: sensors.model(),
                sensor_seed: SENSOR_SEED,
                ..ClosedLoopConfig::new(MovementConfig::main(movement, SEED))
            };
            let through = run_in_firmware(
                &mut qemu,
                &s.blob.model,
                &config,
                kind,
                filter,
                PATIENT_LINK_TIMEOUT_MS,
            )
            .unwrap_or_else(|e| panic!("{what}: {e}"));
            assert!(through.mismatches.is_empty(), "{what}: {:#?}", through.mismatches);
            let host = simulate_with_controller(
                &config,
                &PortableController {
                    settings: ControlSettings::recommended(kind),
                    precision: Precision::F32,
                },
                Feedback::Estimated {
                    estimator: &mut HostEstimator::new(&s.blob.model),
                    delay_samples: 0,
                    filter: host_filter(filter),
                    tensions: ControllerTensions::MeasuredWithRates,
                },
            )
            .expect("the host's run");
            assert_same_trajectory(&what, &host, &through.run);
            let steps = (seconds / 1e-3).round() as usize + 1;
            assert_eq!(through.run.ended_early, None, "{what}: tracked to the end");
            assert_eq!(through.run.time_s.len(), steps, "{what}");
            frames += through.frames;
            eprintln!(
                "{what}: {} steps through the firmware, tracking RMS {:.3}°",
                through.frames,
                through.run.tracking_error_deg().map_or(f64::NAN, |e| e.0)
            );
        }
    }
    let elapsed = started.elapsed().as_secs_f64();
    eprintln!(
        "{frames} control frames in {elapsed:.1} s: {:.0} steps/s ({})",
        frames as f64 / elapsed,
        s.firmware.spec.label()
    );
    qemu.stop();
}

/// Control frames of one of the test movements' recorded samples (open loop: the controller tracks, it is not the
/// plant's), the reference at the recorded angle.
fn open_loop_frames(count: usize) -> Vec<(Vec<f32>, [f32; REFERENCE_LEN])> {
    let window = &fixtures::movement_windows(count, SEED)[0];
    let rows = window.sensor_rows(SensorySet::BioInspired);
    rows.into_iter()
        .zip(window.recording.joint_angle_rad())
        .map(|(row, &angle)| (row, [angle as f32, 0.0, 0.0, 0.0, 0.0, 30.0, 0.0, 0.0]))
        .collect()
}

fn control(qemu: &mut QemuSession, seq: u32, sensors: &[f32], reference: [f32; REFERENCE_LEN]) -> Reply {
    qemu.request(&Request::Control {
        seq,
        sensors: heapless::Vec::from_slice(sensors).expect("6 values"),
        reference,
    })
    .unwrap_or_else(|e| panic!("{e}"))
}

fn control_start(qemu: &mut QemuSession, link_timeout_ms: u16) {
    let reply = qemu
        .request(&Request::ControlStart {
            seq: 100,
            controller: ControllerKind::Pd,
            filter: ControlFilter::Predictor,
            link_timeout_ms,
        })
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(
        matches!(reply, Reply::ControlStarted { seq: 100, .. }),
        "{reply:?}"
    );
}

/// The safe state's torques after a last tracking step that read `sensors` (the bio set: fT1, fT2 last): both
/// motors at r_m·(fT1 + fT2)/2, in f32.
fn hold_torques(sensors: &[f32]) -> [u32; 2] {
    let torque = PAPER_PLANT.to::<f32>().motor_moment_arm_m * (0.5 * (sensors[4] + sensors[5]));
    [torque.to_bits(); 2]
}

fn torque_bits(reply: &Reply) -> [u32; 2] {
    match reply {
        Reply::Control { torque_nm, .. } => torque_nm.map(f32::to_bits),
        other => panic!("not a control reply: {other:?}"),
    }
}

#[test]
fn a_non_finite_input_puts_the_firmwares_controller_in_its_safe_state_until_control_start() {
    let mut qemu = start_session(Duration::from_secs(120));
    let frames = open_loop_frames(10);
    let (sensors, reference) = &frames[0];
    assert_eq!(
        control(&mut qemu, 1, sensors, *reference),
        Reply::Error {
            seq: Some(1),
            error: FrameError::ControlNotStarted
        }
    );
    control_start(&mut qemu, PATIENT_LINK_TIMEOUT_MS);
    for (k, (sensors, reference)) in frames[..3].iter().enumerate() {
        let reply = control(&mut qemu, 2 + k as u32, sensors, *reference);
        assert_eq!(safe_reason(&reply), None, "frame {k}: {reply:?}");
    }
    let mut bad = frames[3].0.clone();
    bad[1] = f32::NAN;
    let reply = control(&mut qemu, 5, &bad, frames[3].1);
    assert_eq!(safe_reason(&reply), Some(SafeReason::NonFiniteInput), "{reply:?}");
    let safe_torques = hold_torques(&frames[2].0);
    assert_eq!(torque_bits(&reply), safe_torques);
    // Latched: finite frames are answered from the safe state.
    let reply = control(&mut qemu, 6, &frames[4].0, frames[4].1);
    assert_eq!(safe_reason(&reply), Some(SafeReason::NonFiniteInput), "{reply:?}");
    assert_eq!(torque_bits(&reply), safe_torques);
    // Until the next ControlStart.
    control_start(&mut qemu, PATIENT_LINK_TIMEOUT_MS);
    let reply = control(&mut qemu, 7, &frames[5].0, frames[5].1);
    assert_eq!(safe_reason(&reply), None, "{reply:?}");
    qemu.stop();
}

#[test]
fn the_control_tasks_watchdog_commands_the_safe_torques_when_control_frames_stop() {
    let s = setup();
    let mut qemu = start_session(Duration::from_secs(120));
    let frames = open_loop_frames(10);
    control_start(&mut qemu, LINK_TIMEOUT_MS);
    // A busy host may itself trip the 20 ms watchdog between these frames; the safe torques are then those of the
    // last frame answered while tracking, which the first always is (the first control step arms the watchdog).
    let mut last_tracked = None;
    for (k, (sensors, reference)) in frames[..5].iter().enumerate() {
        let reply = control(&mut qemu, 1 + k as u32, sensors, *reference);
        if safe_reason(&reply).is_none() {
            last_tracked = Some(sensors.clone());
        }
    }
    let last_tracked = last_tracked.expect("the first control step tracks");
    std::thread::sleep(Duration::from_millis(10 * u64::from(LINK_TIMEOUT_MS)));
    let stats = qemu
        .request(&Request::TaskStats { seq: 20 })
        .unwrap_or_else(|e| panic!("{e}"));
    let reply = control(&mut qemu, 21, &frames[5].0, frames[5].1);
    if !s.firmware.spec.control_task {
        // The one-loop firmware has no watchdog: it answers each frame as it comes, however late.
        assert_eq!(
            stats,
            Reply::Error {
                seq: Some(20),
                error: FrameError::NoControlTask
            }
        );
        assert_eq!(safe_reason(&reply), None, "{reply:?}");
        return;
    }
    let Reply::TaskStats(stats) = stats else {
        panic!("{stats:?}")
    };
    assert_eq!(stats.safe, Some(SafeReason::LinkTimeout), "{stats:?}");
    assert_eq!(
        stats.torque_nm.map(f32::to_bits),
        hold_torques(&last_tracked),
        "{stats:?}"
    );
    assert!(stats.control_frames >= 5, "{stats:?}");
    assert_eq!(safe_reason(&reply), Some(SafeReason::LinkTimeout), "{reply:?}");
    assert_eq!(torque_bits(&reply), hold_torques(&last_tracked));
    // ControlStart re-arms.
    control_start(&mut qemu, PATIENT_LINK_TIMEOUT_MS);
    let reply = control(&mut qemu, 22, &frames[6].0, frames[6].1);
    assert_eq!(safe_reason(&reply), None, "{reply:?}");
    qemu.stop();
}

/// `insideout closed-loop --port --controller pd`'s client (`insideout_cli::firmware_link::FirmwareController`) on
/// a QEMU link: checked, armed, then one movement under typical sensors on the portable feedback (the observer,
/// the load cells' readings and rates, no delay). Its closed loop must be the host's `compare` of the same request
/// bit for bit, every request answered, every torque its own host copy's.
#[test]
fn the_closed_loop_commands_controller_client_runs_as_the_host() {
    use insideout_cli::firmware_link::{spawn_replies, FirmwareController, FirmwareEstimator};
    use trainer::closed_loop::{compare, compare_with_remote, ClosedLoopRequest};
    let s = setup();
    let qemu = start_session(Duration::from_secs(600));
    let link = qemu.link().unwrap();
    let replies = spawn_replies(link.try_clone().unwrap());
    let timeout = Duration::from_secs(5);
    let mut estimator = FirmwareEstimator::new(&link, replies, &s.blob.model, timeout);
    estimator.check().unwrap();
    let set = SensorySet::BioInspired;
    let movement = Movement::AngleStepStiffStep;
    let request = ClosedLoopRequest {
        seconds: Some(seconds()),
        sensors: SensorPreset::Typical,
        sensor_seed: SENSOR_SEED,
        feedback: host_sim::LoopFeedback::portable(set, SensorPreset::Typical, 0),
        controller: Some(PortableController {
            settings: ControlSettings::recommended(ControllerKind::Pd),
            precision: Precision::F32,
        }),
        ..ClosedLoopRequest::recommended(movement, set)
    };
    let mut controller = FirmwareController::start(
        estimator.into_link(),
        &s.blob.model,
        ControllerKind::Pd,
        request.feedback.filter,
        PATIENT_LINK_TIMEOUT_MS,
        timeout,
    )
    .unwrap_or_else(|e| panic!("arming the firmware: {e}"));
    let plant = PlantParams::default();
    let through = compare_with_remote(&s.blob.model, &plant, &request, &mut controller).unwrap();
    let host = compare(&s.blob.model, &plant, &request).unwrap();
    let what = format!(
        "pd (typical sensors) on {} through the client",
        movement.cli_name()
    );
    assert_eq!(through.estimated.remote_failure, None, "{what}");
    assert_same_trajectory(&what, &host.estimated, &through.estimated);
    let steps = (seconds() / 1e-3).round() as usize + 1;
    assert_eq!(through.estimated.ended_early, None, "{what}: tracked to the end");
    let st = &controller.stats;
    assert_eq!((st.requests, st.answered), (steps, steps), "{st:?}");
    assert_eq!(
        (st.lost, st.late, st.refused, st.differing),
        (0, 0, 0, 0),
        "{st:?}"
    );
    assert_eq!(through.extrapolating, host.extrapolating);
}

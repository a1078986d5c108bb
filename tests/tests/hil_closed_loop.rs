//! Closed loop through the firmware: the plant and controller on the host, the joint-angle estimate from the firmware
//! under QEMU, one estimate request per 1 ms control step over the UART protocol. Its trajectory must be the host
//! closed loop's (`host_sim::closed_loop` with the host's f32 estimator), bit for bit; a lost, late or refused reply
//! is counted and fails the test. The controller reads the load cells (`host_sim::ControllerTensions`). The same
//! link then serves `insideout closed-loop --port`'s client.

use std::time::{Duration, Instant};

use estimator::SensorySet;
use host_sim::{
    simulate_closed_loop, ClosedLoopConfig, ClosedLoopRun, Feedback, JointAngleEstimator, Movement,
    MovementConfig,
};
use insideout_tests::fixtures::{self, BlobFixture};
use insideout_tests::{Firmware, QemuSession};

const SEED: u64 = 2021;
/// Seconds of each movement run in closed loop through the firmware.
const SECONDS: f64 = 2.0;

/// The set's inputs from a sample of the twelve signals, as f32.
fn inputs(set: SensorySet, signals: &[f64; 12]) -> Vec<f32> {
    set.signals().iter().map(|s| signals[s.index()] as f32).collect()
}

struct HostEstimator<'a>(&'a BlobFixture);

impl JointAngleEstimator for HostEstimator<'_> {
    fn estimate_rad(&mut self, signals: &[f64; 12]) -> Option<f64> {
        let model = &self.0.model;
        let e = model.estimate(&inputs(model.sensory_set, signals)).ok()?;
        Some(f64::from(e.joint_angle_rad))
    }
}

/// Asks the firmware for each estimate; any reply but the estimate of the request just sent is counted as lost.
struct FirmwareEstimator<'a> {
    qemu: &'a mut QemuSession,
    set: SensorySet,
    seq: u32,
    answered: usize,
    lost: Vec<String>,
}

impl JointAngleEstimator for FirmwareEstimator<'_> {
    fn estimate_rad(&mut self, signals: &[f64; 12]) -> Option<f64> {
        self.seq = self.seq.wrapping_add(1);
        match self.qemu.estimate(self.seq, &inputs(self.set, signals)) {
            Ok(Ok((angle, _))) => {
                self.answered += 1;
                Some(f64::from(angle))
            }
            Ok(Err(reply)) => {
                self.lost.push(format!("request {}: {reply:?}", self.seq));
                None
            }
            Err(e) => {
                self.lost.push(format!("request {}: {e}", self.seq));
                None
            }
        }
    }
}

fn assert_same_trajectory(movement: Movement, host: &ClosedLoopRun, firmware: &ClosedLoopRun) {
    assert_eq!(host.ended_early, firmware.ended_early, "{movement:?}");
    assert_eq!(host.time_s.len(), firmware.time_s.len(), "{movement:?}");
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(
        bits(&host.joint_angle_rad),
        bits(&firmware.joint_angle_rad),
        "{movement:?}: x1"
    );
    assert_eq!(
        bits(&host.estimated_angle_rad),
        bits(&firmware.estimated_angle_rad),
        "{movement:?}: estimates"
    );
    for m in 0..2 {
        assert_eq!(
            bits(&host.torque_nm[m]),
            bits(&firmware.torque_nm[m]),
            "{movement:?}: τ{}",
            m + 1
        );
    }
}

#[test]
fn the_firmwares_closed_loop_is_the_hosts_bit_for_bit() {
    if !insideout_tests::qemu_available() {
        panic!("{}", insideout_tests::HarnessError::QemuMissing);
    }
    let firmware = Firmware::locate().unwrap_or_else(|e| panic!("{e}"));
    // 15 s of babbling and 1 500 epochs: enough for the loop to hold every movement for the 2 s (a 3 s, 100-epoch
    // network loses them within 0.6-1.4 s).
    let (blob, _) = fixtures::trained_blob(SensorySet::BioInspired, 15, 15.0, 1500, SEED)
        .unwrap_or_else(|e| panic!("training the HIL model: {e}"));
    let path = blob
        .write_to(
            &std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
                .join("hil-closed-loop")
                .join("bio.blob"),
        )
        .expect("write blob");
    let mut qemu = QemuSession::start(&firmware, Some(&path), Duration::from_secs(600))
        .unwrap_or_else(|e| panic!("{e}"));
    let mut steps = 0usize;
    let started = Instant::now();
    for (k, movement) in Movement::ALL.into_iter().enumerate() {
        // Two controller forms, so that both the observer's f32 code and the load-cell Lie terms run on the
        // firmware's bits: the joint observer with the load cells in SPEC §2's expressions, and the recommended
        // predictor with the load cells' readings and rates.
        let (filter, tensions) = if k % 2 == 0 {
            (
                host_sim::JointStateFilter::Observer {
                    bandwidth_hz: host_sim::JointStateFilter::DEFAULT_OBSERVER_BANDWIDTH_HZ,
                },
                host_sim::ControllerTensions::Measured,
            )
        } else {
            (
                host_sim::JointStateFilter::Predictor,
                host_sim::ControllerTensions::MeasuredWithRates,
            )
        };
        let config = ClosedLoopConfig {
            seconds: Some(SECONDS),
            ..ClosedLoopConfig::new(MovementConfig::main(movement, SEED))
        };
        let mut host_estimator = HostEstimator(&blob);
        let host = simulate_closed_loop(
            &config,
            Feedback::Estimated {
                estimator: &mut host_estimator,
                delay_samples: 1,
                filter,
                tensions,
            },
        )
        .unwrap();
        let mut fw = FirmwareEstimator {
            qemu: &mut qemu,
            set: SensorySet::BioInspired,
            seq: 0,
            answered: 0,
            lost: Vec::new(),
        };
        let through_firmware = simulate_closed_loop(
            &config,
            Feedback::Estimated {
                estimator: &mut fw,
                delay_samples: 1,
                filter,
                tensions,
            },
        )
        .unwrap();
        assert!(
            fw.lost.is_empty(),
            "{movement:?}: lost or wrong replies: {:?}",
            fw.lost
        );
        assert_eq!(
            fw.answered,
            through_firmware.time_s.len() + usize::from(through_firmware.ended_early.is_some())
        );
        assert_same_trajectory(movement, &host, &through_firmware);
        assert_eq!(through_firmware.ended_early, None, "{movement:?}");
        assert_eq!(through_firmware.time_s.len(), 2001, "{movement:?}: 2 s at 1 kHz");
        steps += through_firmware.time_s.len();
        eprintln!(
            "{movement:?}: {} steps through the firmware, ended early: {:?}",
            through_firmware.time_s.len(),
            through_firmware.ended_early
        );
    }
    let seconds = started.elapsed().as_secs_f64();
    eprintln!(
        "{steps} closed-loop steps through QEMU in {seconds:.1} s: {:.0} steps/s (the UART's pace)",
        steps as f64 / seconds
    );
    the_closed_loop_commands_firmware_client_runs_as_the_host(&qemu, &blob);
    qemu.stop();
}

/// `insideout closed-loop --port`'s client (`insideout_cli::firmware_link`) on the same QEMU link: it refuses a
/// firmware holding another model, and on the right one its closed loop is the host's bit for bit, every request
/// answered, every estimate the host's. Runs last on the session: its reader thread keeps the link.
fn the_closed_loop_commands_firmware_client_runs_as_the_host(qemu: &QemuSession, blob: &BlobFixture) {
    use insideout_cli::firmware_link::{spawn_replies, FirmwareEstimator, FirmwareLinkError};
    use trainer::closed_loop::{compare, compare_with, ClosedLoopRequest};
    let link = qemu.link().unwrap();
    let replies = spawn_replies(link.try_clone().unwrap());
    let timeout = Duration::from_secs(5);
    // A motor-only model of the same size is another model.
    let other = {
        let inputs = SensorySet::MotorPosVel.signals().len();
        let (w1, lo, hi) = (vec![0.1; 2 * inputs], vec![0.0; inputs], vec![1.0; inputs]);
        let weights = estimator::NetworkWeights {
            inputs,
            hidden: 2,
            input_min: &lo,
            input_max: &hi,
            target_min_rad: 1.5,
            target_max_rad: 4.5,
            w1: &w1,
            b1: &[0.0; 2],
            w2: &[0.5; 2],
            b2: 0.0,
        };
        trainer::HostModel::from_weights(
            SensorySet::MotorPosVel,
            &weights,
            estimator::Provenance::default(),
        )
        .unwrap()
    };
    let mut wrong = FirmwareEstimator::new(&link, replies, &other, timeout);
    let refused = wrong.check();
    assert!(
        matches!(refused, Err(FirmwareLinkError::OtherModel { .. })),
        "{refused:?}"
    );
    let mut firmware = FirmwareEstimator::new(&link, wrong.into_replies(), &blob.model, timeout);
    firmware.check().unwrap();
    let request = ClosedLoopRequest {
        seconds: Some(1.0),
        ..ClosedLoopRequest::recommended(Movement::AngleStepStiffStep, SensorySet::BioInspired)
    };
    let plant = host_sim::PlantParams::default();
    let through = compare_with(&blob.model, &plant, &request, &mut firmware).unwrap();
    let host = compare(&blob.model, &plant, &request).unwrap();
    assert_same_trajectory(Movement::AngleStepStiffStep, &host.estimated, &through.estimated);
    let st = &firmware.stats;
    assert_eq!((st.requests, st.answered), (1001, 1001), "{st:?}");
    assert_eq!(
        (st.lost, st.late, st.refused, st.differing),
        (0, 0, 0, 0),
        "{st:?}"
    );
    assert!(st.failure.is_none());
    assert_eq!(through.extrapolating, host.extrapolating);
}

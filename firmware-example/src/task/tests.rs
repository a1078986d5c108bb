//! The controller in the firmware, on the host: `ControlStart` and `Control` through the link loop's
//! [`Service::handle`] and through a control task's [`ControlTask::run`], against the host's own pipeline (the
//! blob's input low-pass, the f32 estimator, `ControlLoop<f32>`) bit for bit, and the supervisor's four ways into
//! the safe state: the link watchdog, a non-finite input, an extrapolating estimate, a slack tendon.

use estimator::{InputFilterState, InputLowPass, SensorySet};
use insideout_control::{
    ControlInput, ControlLoop, ControlSettings, JointFilter, JointInput, JointState, MotorReadings,
    Reference, PAPER_PLANT,
};

use super::*;
use crate::control::LINK_TIMEOUT_MS;
use crate::protocol::{self, ControlFilter, ControllerKind, FrameError, Request, SafeReason, REFERENCE_LEN};
use crate::service::tests::{blob, boot, flash_with, profiler, reply, Fw};
use crate::service::{Frame, Handled, Model};

/// The test network behind a 1.5 ms input low-pass, so that every check covers the filter's stream too.
fn filtered_blob() -> std::vec::Vec<u8> {
    blob(SensorySet::BioInspired, 0.2, InputLowPass::new(1.5e-3, 1e-3))
}

/// Sensors of step `k` in the bio-inspired set's order (x3, x4, x5, x6, fT1, fT2), within the test network's input
/// ranges (input i spans [−1 − i, 2 + i]), and a reference near them.
fn sample(k: usize) -> ([f32; 6], [f32; REFERENCE_LEN]) {
    let t = k as f32 * 1e-3;
    let wave = |f: f32, phase: f32| (2.0 * core::f32::consts::PI * f * t + phase).sin();
    let sensors = [
        0.5 + 0.3 * wave(1.0, 0.0),
        0.2 * wave(3.0, 1.0),
        0.4 - 0.3 * wave(1.0, 0.5),
        -0.1 * wave(2.0, 0.2),
        3.0 + wave(1.5, 0.0),
        4.0 - wave(1.0, 0.3),
    ];
    let reference = [3.1 + 0.2 * wave(1.0, 0.0), 0.5, -0.2, 0.0, 0.0, 30.0, 1.0, 0.0];
    (sensors, reference)
}

fn control_request(seq: u32, sensors: &[f32], reference: [f32; REFERENCE_LEN]) -> Request {
    Request::Control {
        seq,
        sensors: heapless::Vec::from_slice(sensors).unwrap(),
        reference,
    }
}

fn start(fw: &mut Fw, controller: ControllerKind, filter: ControlFilter, link_timeout_ms: u16) -> Reply {
    reply(
        fw,
        Request::ControlStart {
            seq: 1,
            controller,
            filter,
            link_timeout_ms,
        },
    )
}

/// A control reply's fields: (torque bits, estimate bits, extrapolating, safe).
fn control_fields(reply: &Reply) -> ([u32; 2], u32, bool, Option<SafeReason>) {
    match reply {
        Reply::Control {
            torque_nm,
            joint_angle_rad,
            extrapolating,
            safe,
            ..
        } => (
            torque_nm.map(f32::to_bits),
            joint_angle_rad.to_bits(),
            *extrapolating,
            *safe,
        ),
        other => panic!("not a control reply: {other:?}"),
    }
}

/// What the host computes for the same frames: the blob decoded on the host, its input low-pass, the f32
/// estimate, and its own `ControlLoop<f32>` of the same settings on the same raw readings.
struct HostPipeline {
    model: Model,
    filter: InputFilterState,
    control: ControlLoop<f32>,
}

impl HostPipeline {
    fn new(bytes: &[u8], kind: ControllerKind, filter: JointFilter) -> HostPipeline {
        let model: Model = estimator::decode(bytes).unwrap();
        HostPipeline {
            filter: model.input_filter_state(),
            model,
            control: ControlLoop::new(
                PAPER_PLANT.to::<f32>(),
                ControlSettings::recommended(kind).to::<f32>(),
                filter,
                JointState::default(),
            )
            .unwrap(),
        }
    }

    fn step(
        &mut self,
        sensors: &[f32; 6],
        reference: &[f32; REFERENCE_LEN],
    ) -> ([u32; 2], u32, bool, Option<SafeReason>) {
        let mut inputs = *sensors;
        self.filter.apply(&mut inputs);
        let estimate = self.model.estimate(&inputs).unwrap();
        let r = reference;
        let output = self.control.step(&ControlInput {
            joint: JointInput::Estimate(Some(estimate)),
            motors: MotorReadings {
                angle_rad: [sensors[0], sensors[2]],
                velocity_rad_per_s: [sensors[1], sensors[3]],
            },
            tension_n: Some([sensors[4], sensors[5]]),
            reference: Reference {
                angle_rad: [r[0], r[1], r[2], r[3], r[4]],
                stiffness_nm_per_rad: [r[5], r[6], r[7]],
            },
        });
        (
            output.torque_nm.map(f32::to_bits),
            estimate.joint_angle_rad.to_bits(),
            estimate.extrapolating,
            output.safe,
        )
    }
}

/// The safe state's torques after a last tracking step that read `tension_n`: both motors at r_m·fT_hold, fT_hold
/// their mean (in f32, as the loop computes it).
fn hold_torques(tension_n: [f32; 2]) -> [u32; 2] {
    let torque = PAPER_PLANT.to::<f32>().motor_moment_arm_m * (0.5 * (tension_n[0] + tension_n[1]));
    [torque.to_bits(); 2]
}

#[test]
fn control_replies_are_the_host_pipelines_bit_for_bit_for_every_controller_and_filter() {
    let bytes = filtered_blob();
    let filters = [
        (
            ControlFilter::Predictor,
            JointFilter::Predictor { ahead_samples: 0 },
        ),
        (
            ControlFilter::Observer { bandwidth_hz: 10.0 },
            JointFilter::Observer {
                bandwidth_hz: 10.0,
                delay_samples: 0,
            },
        ),
    ];
    for kind in ControllerKind::ALL {
        for (filter, host_filter) in filters {
            let mut fw = boot(flash_with(&bytes));
            assert_eq!(
                start(&mut fw, kind, filter, LINK_TIMEOUT_MS),
                Reply::ControlStarted {
                    seq: 1,
                    controller: kind,
                    filter,
                    link_timeout_ms: LINK_TIMEOUT_MS
                }
            );
            let mut host = HostPipeline::new(&bytes, kind, host_filter);
            let mut tracked = 0;
            for k in 0..200 {
                let (sensors, reference) = sample(k);
                let answer = reply(&mut fw, control_request(k as u32, &sensors, reference));
                let expected = host.step(&sensors, &reference);
                assert_eq!(control_fields(&answer), expected, "{kind:?} {filter:?} step {k}");
                tracked += usize::from(expected.3.is_none());
            }
            if kind == ControllerKind::Pd {
                assert_eq!(tracked, 200, "{filter:?}: the PD loop tracks the test frames");
            }
        }
    }
}

#[test]
fn a_control_frame_before_control_start_or_of_the_wrong_length_is_refused_without_a_step() {
    let mut fw = boot(flash_with(&filtered_blob()));
    let (sensors, reference) = sample(0);
    assert_eq!(
        reply(&mut fw, control_request(3, &sensors, reference)),
        Reply::Error {
            seq: Some(3),
            error: FrameError::ControlNotStarted
        }
    );
    let _ = start(
        &mut fw,
        ControllerKind::Pd,
        ControlFilter::Predictor,
        LINK_TIMEOUT_MS,
    );
    assert_eq!(
        reply(&mut fw, control_request(4, &sensors[..4], reference)),
        Reply::Error {
            seq: Some(4),
            error: FrameError::WrongInputCount { expected: 6, got: 4 }
        }
    );
    // Neither refusal was a step: the first step is the host's first.
    let mut host = HostPipeline::new(
        &filtered_blob(),
        ControllerKind::Pd,
        JointFilter::Predictor { ahead_samples: 0 },
    );
    let answer = reply(&mut fw, control_request(5, &sensors, reference));
    assert_eq!(control_fields(&answer), host.step(&sensors, &reference));
}

#[test]
fn control_start_is_refused_without_a_model_and_for_settings_the_loop_cannot_run() {
    let mut empty = boot(crate::service::tests::Flash::erased());
    assert_eq!(
        start(
            &mut empty,
            ControllerKind::Pd,
            ControlFilter::Predictor,
            LINK_TIMEOUT_MS
        ),
        Reply::Error {
            seq: Some(1),
            error: FrameError::NoModel
        }
    );
    let mut fw = boot(flash_with(&filtered_blob()));
    for (filter, timeout) in [
        (ControlFilter::Predictor, 0),
        (ControlFilter::Observer { bandwidth_hz: 200.0 }, LINK_TIMEOUT_MS),
        (ControlFilter::Observer { bandwidth_hz: -1.0 }, LINK_TIMEOUT_MS),
        (
            ControlFilter::Observer {
                bandwidth_hz: f32::NAN,
            },
            LINK_TIMEOUT_MS,
        ),
    ] {
        assert_eq!(
            start(&mut fw, ControllerKind::Fbl, filter, timeout),
            Reply::Error {
                seq: Some(1),
                error: FrameError::BadControlSettings
            },
            "{filter:?}, {timeout} ms"
        );
    }
    assert!(fw.live.controller().is_none(), "a refused start arms nothing");
}

#[test]
fn a_non_finite_input_puts_the_controller_in_its_safe_state_until_the_next_control_start() {
    let bytes = filtered_blob();
    let mut fw = boot(flash_with(&bytes));
    let _ = start(
        &mut fw,
        ControllerKind::Pd,
        ControlFilter::Predictor,
        LINK_TIMEOUT_MS,
    );
    let (sensors, reference) = sample(0);
    let first = reply(&mut fw, control_request(0, &sensors, reference));
    assert_eq!(control_fields(&first).3, None);
    let mut bad = sample(1).0;
    bad[2] = f32::NAN;
    let answer = reply(&mut fw, control_request(1, &bad, sample(1).1));
    let (torque, angle, extrapolating, safe) = control_fields(&answer);
    assert_eq!(safe, Some(SafeReason::NonFiniteInput));
    assert!(
        f32::from_bits(angle).is_nan() && !extrapolating,
        "no estimate of a NaN"
    );
    assert_eq!(torque, hold_torques([sensors[4], sensors[5]]));
    // Latched: good frames keep the safe state, its reason and its torques.
    for k in 2..6 {
        let (sensors, reference) = sample(k);
        let (later, _, _, safe) =
            control_fields(&reply(&mut fw, control_request(k as u32, &sensors, reference)));
        assert_eq!(
            (later, safe),
            (torque, Some(SafeReason::NonFiniteInput)),
            "step {k}"
        );
    }
    // A non-finite reference, with finite sensors, is the same fault.
    let _ = start(
        &mut fw,
        ControllerKind::Pd,
        ControlFilter::Predictor,
        LINK_TIMEOUT_MS,
    );
    let mut reference = sample(0).1;
    reference[6] = f32::INFINITY;
    let (_, angle, _, safe) = control_fields(&reply(&mut fw, control_request(9, &sample(0).0, reference)));
    assert_eq!(safe, Some(SafeReason::NonFiniteInput));
    assert!(f32::from_bits(angle).is_finite(), "the sensors were estimated");
    // ControlStart re-arms, with a fresh stream for the input filter: the host's first step again.
    let _ = start(
        &mut fw,
        ControllerKind::Pd,
        ControlFilter::Predictor,
        LINK_TIMEOUT_MS,
    );
    let mut host = HostPipeline::new(
        &bytes,
        ControllerKind::Pd,
        JointFilter::Predictor { ahead_samples: 0 },
    );
    let (sensors, reference) = sample(0);
    let answer = reply(&mut fw, control_request(10, &sensors, reference));
    assert_eq!(control_fields(&answer), host.step(&sensors, &reference));
}

#[test]
fn an_estimate_extrapolating_for_the_limits_steps_puts_the_controller_in_its_safe_state() {
    let bytes = filtered_blob();
    let limit = ControlSettings::recommended(ControllerKind::Pd)
        .safety
        .max_extrapolating_steps;
    let mut fw = boot(flash_with(&bytes));
    let _ = start(
        &mut fw,
        ControllerKind::Pd,
        ControlFilter::Predictor,
        LINK_TIMEOUT_MS,
    );
    let mut host = HostPipeline::new(
        &bytes,
        ControllerKind::Pd,
        JointFilter::Predictor { ahead_samples: 0 },
    );
    let mut last_tracked = [0.0; 2];
    for k in 0..usize::from(limit) + 3 {
        let (mut sensors, reference) = sample(k);
        // Motor 1's velocity three times its babbled range's width beyond it (input 1 spans [−2, 3]).
        sensors[1] = 15.0;
        let answer = control_fields(&reply(&mut fw, control_request(k as u32, &sensors, reference)));
        assert_eq!(answer, host.step(&sensors, &reference), "step {k}");
        assert!(answer.2, "step {k}: the estimate extrapolates");
        if k + 1 < usize::from(limit) {
            assert_eq!(answer.3, None, "step {k}: still tracking");
            last_tracked = [sensors[4], sensors[5]];
        } else {
            assert_eq!(answer.3, Some(SafeReason::Extrapolating), "step {k}");
            assert_eq!(answer.0, hold_torques(last_tracked), "step {k}: the safe torques");
        }
    }
}

#[test]
fn a_tendon_read_slack_for_the_limits_steps_puts_the_controller_in_its_safe_state() {
    let bytes = filtered_blob();
    let limit = ControlSettings::recommended(ControllerKind::Pd)
        .safety
        .max_slack_steps;
    for tendon in [1u8, 2] {
        let mut fw = boot(flash_with(&bytes));
        let _ = start(
            &mut fw,
            ControllerKind::Pd,
            ControlFilter::Predictor,
            LINK_TIMEOUT_MS,
        );
        let mut host = HostPipeline::new(
            &bytes,
            ControllerKind::Pd,
            JointFilter::Predictor { ahead_samples: 0 },
        );
        let (sensors, reference) = sample(0);
        let _ = reply(&mut fw, control_request(0, &sensors, reference));
        let _ = host.step(&sensors, &reference);
        for k in 1..=usize::from(limit) + 1 {
            let (mut sensors, reference) = sample(k);
            // 0 N, within the babbled range of the tensions (inputs 4 and 5 span [−5, 6] and [−6, 7]).
            sensors[3 + usize::from(tendon)] = 0.0;
            let answer = control_fields(&reply(&mut fw, control_request(k as u32, &sensors, reference)));
            assert_eq!(
                answer,
                host.step(&sensors, &reference),
                "tendon {tendon} step {k}"
            );
            let expected = (k >= usize::from(limit)).then_some(SafeReason::SlackTendon { tendon });
            assert_eq!(answer.3, expected, "tendon {tendon} step {k}");
        }
    }
}

#[test]
fn the_control_tasks_watchdog_commands_the_safe_torques_once_control_frames_stop() {
    let bytes = filtered_blob();
    let mut fw = boot(flash_with(&bytes));
    let mut task = ControlTask::new(1_000);
    let _ = start(
        &mut fw,
        ControllerKind::Pd,
        ControlFilter::Predictor,
        LINK_TIMEOUT_MS,
    );
    // Armed by the first control step, not by the start: a host may take its time to send it.
    for _ in 0..100 {
        assert_eq!(task.run(&mut fw.live, None), None);
    }
    assert_eq!((task.safe_reason(), task.torque_nm()), (None, [0.0; 2]));
    let frame = |k: usize| {
        let (sensors, reference) = sample(k);
        Frame {
            seq: k as u32,
            sensors: heapless::Vec::from_slice(&sensors).unwrap(),
            reference: Some(reference),
        }
    };
    let answer = task.run(&mut fw.live, Some(frame(0))).expect("a reply");
    let (torque, _, _, safe) = control_fields(&answer);
    assert_eq!((task.torque_nm().map(f32::to_bits), safe), (torque, None));
    // An estimate frame is no control step: it counts towards the timeout like an empty run.
    let estimate = Frame {
        reference: None,
        ..frame(1)
    };
    assert!(matches!(
        task.run(&mut fw.live, Some(estimate)),
        Some(Reply::Estimate { seq: 1, .. })
    ));
    for run in 2..LINK_TIMEOUT_MS {
        assert_eq!(task.run(&mut fw.live, None), None);
        assert_eq!(task.safe_reason(), None, "{run} ms without a control frame");
    }
    assert_eq!(task.run(&mut fw.live, None), None);
    assert_eq!(
        task.safe_reason(),
        Some(SafeReason::LinkTimeout),
        "{LINK_TIMEOUT_MS} ms"
    );
    let (sensors, _) = sample(0);
    let safe_torques = hold_torques([sensors[4], sensors[5]]);
    assert_eq!(task.torque_nm().map(f32::to_bits), safe_torques);
    // The next control frame is answered from the safe state, and the statistics say so.
    let answer = task.run(&mut fw.live, Some(frame(2))).expect("a reply");
    let (torque, _, _, safe) = control_fields(&answer);
    assert_eq!((torque, safe), (safe_torques, Some(SafeReason::LinkTimeout)));
    let mut stats = protocol::TaskStats::new(1_000, 40, 200);
    task.record(&mut stats, true, 7);
    assert_eq!(
        (
            stats.control_frames,
            stats.torque_nm.map(f32::to_bits),
            stats.safe
        ),
        (2, safe_torques, Some(SafeReason::LinkTimeout))
    );
    // ControlStart re-arms: the next step tracks again.
    let _ = start(
        &mut fw,
        ControllerKind::Pd,
        ControlFilter::Predictor,
        LINK_TIMEOUT_MS,
    );
    let answer = task.run(&mut fw.live, Some(frame(3))).expect("a reply");
    assert_eq!(control_fields(&answer).3, None);
    assert_eq!(task.safe_reason(), None);
}

#[test]
fn a_control_task_firmware_queues_control_frames_with_their_reference() {
    let mut fw = boot(flash_with(&filtered_blob()));
    let (sensors, reference) = sample(4);
    let mut out = [0u8; protocol::MAX_FRAME_LEN];
    let encoded = protocol::encode_frame(&control_request(8, &sensors, reference), &mut out).unwrap();
    let mut bytes = encoded[..encoded.len() - 1].to_vec();
    let mut queued = std::vec::Vec::new();
    let handled = fw.service.handle_link_frame(
        &mut bytes,
        &mut fw.live,
        &mut profiler(),
        |frame| {
            queued.push(frame);
            true
        },
        |_| unreachable!("no TaskStats"),
    );
    assert_eq!(handled, None, "the control task answers it");
    assert_eq!(
        queued,
        [Frame {
            seq: 8,
            sensors: heapless::Vec::from_slice(&sensors).unwrap(),
            reference: Some(reference),
        }]
    );
    // A full queue is told to the host.
    let mut bytes = encoded[..encoded.len() - 1].to_vec();
    let refused = fw.service.handle_link_frame(
        &mut bytes,
        &mut fw.live,
        &mut profiler(),
        |_| false,
        |_| unreachable!(),
    );
    assert_eq!(
        refused,
        Some(Handled::Reply(Reply::Error {
            seq: Some(8),
            error: FrameError::ControlQueueFull
        }))
    );
}

use super::*;

fn sensors(values: &[f32]) -> Vec<f32, MAX_INPUTS> {
    Vec::from_slice(values).unwrap()
}

fn frame_round_trip<T>(message: &T) -> T
where
    T: Serialize + serde::de::DeserializeOwned,
{
    let mut out = [0u8; MAX_FRAME_LEN];
    let frame = encode_frame(message, &mut out).unwrap();
    assert_eq!(frame.last(), Some(&DELIMITER));
    assert!(!frame[..frame.len() - 1].contains(&DELIMITER));
    let mut bytes = frame[..frame.len() - 1].to_vec();
    decode_frame(&mut bytes).unwrap()
}

#[test]
fn every_message_survives_a_frame_round_trip() {
    let all_inputs = sensors(&[f32::MAX; MAX_INPUTS]);
    let requests = [
        Request::Estimate {
            seq: u32::MAX,
            sensors: all_inputs.clone(),
        },
        Request::Estimate {
            seq: 0,
            sensors: sensors(&[0.0, -0.0, 1e-30, 7.85, -7.85, 400.0]),
        },
        Request::Status { seq: 7 },
        Request::Profile {
            seq: 9,
            sensors: all_inputs,
            repetitions: u16::MAX,
        },
        Request::Fault {
            seq: 1,
            kind: FaultKind::HardFault,
        },
        Request::ControlStart {
            seq: 4,
            controller: ControllerKind::SlidingMode,
            filter: ControlFilter::Observer { bandwidth_hz: 10.0 },
            link_timeout_ms: u16::MAX,
        },
        Request::Control {
            seq: u32::MAX,
            sensors: sensors(&[-f32::MAX; MAX_INPUTS]),
            reference: [f32::MIN_POSITIVE, 1.0, -2.0, 3.0, -4.0, 20.0, 0.5, f32::MAX],
        },
    ];
    for request in &requests {
        assert_eq!(&frame_round_trip(request), request);
    }
    let replies = [
        Reply::Estimate {
            seq: u32::MAX,
            joint_angle_rad: core::f32::consts::PI,
            extrapolating: true,
        },
        Reply::Error {
            seq: None,
            error: FrameError::BadCobs,
        },
        Reply::Error {
            seq: Some(3),
            error: FrameError::WrongInputCount { expected: 6, got: 12 },
        },
        Reply::Status {
            seq: None,
            model: ModelStatus::Invalid {
                error: BlobFault::BadCrc {
                    stored: 1,
                    computed: u32::MAX,
                },
            },
            build: crate::FirmwareBuild::for_board(crate::Board::Microbit),
        },
        Reply::Status {
            seq: Some(2),
            model: ModelStatus::Ready {
                sensory_set: 1,
                inputs: 6,
                hidden: 15,
                input_lowpass: Some(LowPassStatus {
                    time_constant_s: 0.002,
                    sample_period_s: f32::MAX,
                }),
                rollback_version: Some(u32::MAX),
            },
            build: crate::FirmwareBuild {
                protocol_version: u16::MAX,
                board: crate::Board::Host,
                tanh: crate::TanhKernel::Rational,
                sensory_set: u8::MAX,
                max_hidden: u8::MAX,
                control_rate_hz: u16::MAX,
                trusted_keys: u8::MAX,
                allows_rollback: false,
            },
        },
        Reply::Profile(ProfileReport {
            seq: u32::MAX,
            joint_angle_rad: -1.0,
            repetitions: u16::MAX,
            estimate_ticks: u32::MAX,
            empty_loop_ticks: u32::MAX,
            calibration_ticks: u32::MAX,
            calibration_instructions: u32::MAX,
            estimate_stack_bytes: u32::MAX,
            peak_stack_bytes: u32::MAX,
        }),
        Reply::TaskStats(TaskStats {
            control_frames: u32::MAX,
            torque_nm: [-1.5, f32::MAX],
            safe: Some(SafeReason::SlackTendon { tendon: 2 }),
            ..TaskStats::new(u32::MAX, u32::MAX, u32::MAX)
        }),
        Reply::ControlStarted {
            seq: 1,
            controller: ControllerKind::Fbl,
            filter: ControlFilter::Predictor,
            link_timeout_ms: crate::control::LINK_TIMEOUT_MS,
        },
        Reply::Control {
            seq: u32::MAX,
            torque_nm: [0.25, -1.0e-3],
            joint_angle_rad: 3.0,
            extrapolating: true,
            safe: Some(SafeReason::TorqueLimit { motor: 1 }),
        },
        Reply::Control {
            seq: 0,
            torque_nm: [0.0; 2],
            joint_angle_rad: -0.0,
            extrapolating: false,
            safe: None,
        },
    ];
    for reply in &replies {
        assert_eq!(&frame_round_trip(reply), reply);
    }
}

#[test]
fn estimate_values_keep_their_bits() {
    let values = [f32::MIN_POSITIVE, -f32::EPSILON, 1.0e-45, 123.456_79];
    let request = Request::Estimate {
        seq: 5,
        sensors: sensors(&values),
    };
    let Request::Estimate { sensors: back, .. } = frame_round_trip(&request) else {
        panic!("wrong variant")
    };
    let bits: std::vec::Vec<u32> = back.iter().map(|v| v.to_bits()).collect();
    let expected: std::vec::Vec<u32> = values.iter().map(|v| v.to_bits()).collect();
    assert_eq!(bits, expected);
}

/// COBS of `payload` followed by its CRC-32: a frame whose payload arrives intact.
fn framed(payload: &[u8]) -> std::vec::Vec<u8> {
    let mut body = payload.to_vec();
    body.extend_from_slice(&estimator::crc32(payload).to_le_bytes());
    let mut out = [0u8; 128];
    let n = cobs::encode(&body, &mut out);
    out[..n].to_vec()
}

#[test]
fn bad_cobs_bad_crc_and_bad_postcard_are_told_apart() {
    assert_eq!(
        decode_frame::<Request>(&mut [0x05, 0x01]),
        Err(FrameError::BadCobs)
    );
    // Valid COBS, but no CRC matches (too short, or damaged).
    assert_eq!(
        decode_frame::<Request>(&mut [0x02, 0x09]),
        Err(FrameError::BadFrameCrc)
    );
    let mut damaged = framed(&[0x01, 0x07]);
    damaged[2] ^= 0x01;
    assert_eq!(
        decode_frame::<Request>(&mut damaged),
        Err(FrameError::BadFrameCrc)
    );
    // An intact payload [0x09]: no Request variant has index 9.
    assert_eq!(
        decode_frame::<Request>(&mut framed(&[0x09])),
        Err(FrameError::BadEncoding)
    );
    // A valid Status request followed by a stray byte (inside the CRC).
    assert_eq!(
        decode_frame::<Request>(&mut framed(&[0x01, 0x07, 0x55])),
        Err(FrameError::BadEncoding)
    );
    assert_eq!(
        decode_frame::<Request>(&mut framed(&[0x01, 0x07])),
        Ok(Request::Status { seq: 7 })
    );
}

#[test]
fn every_single_bit_flip_of_a_frame_is_caught() {
    let request = Request::Estimate {
        seq: 0x0102_0304,
        sensors: sensors(&[3.1, 0.5, -2.0, 0.1, 120.0, 95.5]),
    };
    let mut out = [0u8; MAX_FRAME_LEN];
    let frame = encode_frame(&request, &mut out).unwrap().to_vec();
    let body = &frame[..frame.len() - 1];
    for bit in 0..body.len() * 8 {
        let mut copy = body.to_vec();
        copy[bit / 8] ^= 1 << (bit % 8);
        assert!(
            decode_frame::<Request>(&mut copy).is_err(),
            "bit {bit} slipped through"
        );
    }
}

#[test]
fn more_sensor_values_than_any_set_is_a_bad_encoding() {
    // Estimate, seq 1, 13 values: postcard refuses the 13th element of a Vec<f32, 12>.
    let mut payload = std::vec![0x00, 0x01, 13];
    payload.extend(std::iter::repeat_n(0x3F, 13 * 4));
    assert_eq!(
        decode_frame::<Request>(&mut framed(&payload)),
        Err(FrameError::BadEncoding)
    );
}

#[test]
fn sensor_validation_checks_count_then_finiteness() {
    assert_eq!(validate_sensors(&[1.0; 6], 6), Ok(()));
    assert_eq!(
        validate_sensors(&[1.0; 4], 6),
        Err(FrameError::WrongInputCount { expected: 6, got: 4 })
    );
    assert_eq!(
        validate_sensors(&[1.0, f32::NAN, 1.0, 1.0], 4),
        Err(FrameError::NonFinite { index: 1 })
    );
    assert_eq!(
        validate_sensors(&[1.0, 1.0, f32::NEG_INFINITY], 3),
        Err(FrameError::NonFinite { index: 2 })
    );
    assert_eq!(
        validate_sensors(&[f32::NAN; 5], 6),
        Err(FrameError::WrongInputCount { expected: 6, got: 5 })
    );
}

#[test]
fn accumulator_splits_frames_and_reports_overflow() {
    let mut acc = FrameAccumulator::<4>::new();
    let mut frames = std::vec::Vec::new();
    for &b in &[0u8, 1, 2, 0, 0, 9, 9, 9, 9, 9, 9, 0, 3, 0] {
        match acc.push(b) {
            Pushed::Pending => {}
            Pushed::Frame(f) => frames.push(Some(f.to_vec())),
            Pushed::Overflow => frames.push(None),
        }
    }
    assert_eq!(frames, std::vec![Some(std::vec![1, 2]), None, Some(std::vec![3])]);
}

#[test]
fn the_largest_messages_fit_in_a_frame() {
    let profile = Request::Profile {
        seq: u32::MAX,
        sensors: sensors(&[f32::NAN; MAX_INPUTS]),
        repetitions: 1,
    };
    let mut out = [0u8; MAX_FRAME_LEN];
    assert!(encode_frame(&profile, &mut out).is_ok());
    let mut small = [0u8; 8];
    assert_eq!(encode_frame(&profile, &mut small), Err(EncodeError::TooLong));
    // The largest request: a control step of 12 sensors, 91 bytes with its CRC (of the 128 a frame holds).
    let control = Request::Control {
        seq: u32::MAX,
        sensors: sensors(&[f32::NAN; MAX_INPUTS]),
        reference: [f32::NAN; REFERENCE_LEN],
    };
    let mut payload = [0u8; MAX_PAYLOAD_LEN];
    assert_eq!(
        postcard::to_slice(&control, &mut payload).unwrap().len() + FRAME_CRC_LEN,
        91
    );
    assert!(encode_frame(&control, &mut out).is_ok());
    let largest_reply = Reply::TaskStats(TaskStats {
        control_frames: u32::MAX,
        torque_nm: [f32::NAN; 2],
        safe: Some(SafeReason::TorqueLimit { motor: u8::MAX }),
        ..TaskStats::new(u32::MAX, u32::MAX, u32::MAX)
    });
    assert!(encode_frame(&largest_reply, &mut out).is_ok());
}

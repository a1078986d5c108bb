//! The firmware proper (bare-metal targets only): boot, the weight blob, the request loop.

mod blob;
mod exit;
mod profile;
mod storage;
mod uart;

use core::hint::black_box;

use cortex_m_rt::entry;
use estimator::InputFilterState;
use firmware_example::protocol::{self, FrameAccumulator, Pushed, MAX_FRAME_LEN};
use firmware_example::{FaultKind, FrameError, ModelStatus, ProfileReport, Reply, Request};

use blob::{Model, Store};
use uart::Uart;

/// The live model, or why there is none.
type Loaded<'a> = Result<&'a Model, firmware_example::BlobFault>;

#[entry]
fn main() -> ! {
    // The reset handler runs this once, so the peripherals are always there.
    profile::paint_free_stack();
    let Some(mut core) = cortex_m::Peripherals::take() else {
        exit::exit_failure()
    };
    profile::start_systick(&mut core.SYST);
    // SAFETY: UART0 of mps2-an386; this is its only driver.
    let uart = unsafe { Uart::new(uart::UART0_BASE) };

    let mut store = blob::boot();
    let status = model_status(&store.loaded());
    report_boot(&status);
    send(
        &uart,
        &Reply::Status {
            seq: None,
            model: status,
        },
    );
    // Before any profile repaints part of the stack: the boot path (blob decoding) is the deepest one.
    let boot_stack_bytes = profile::stack_peak_bytes();

    if blob::self_test_requested() {
        self_test(&store.loaded(), boot_stack_bytes);
    }

    let mut filter = input_filter_state(&store.loaded());
    let mut frames = FrameAccumulator::<MAX_FRAME_LEN>::new();
    loop {
        let reply = match frames.push(uart.read_byte()) {
            Pushed::Pending => continue,
            Pushed::Overflow => Reply::Error {
                seq: None,
                error: FrameError::TooLong,
            },
            Pushed::Frame(frame) => match protocol::decode_frame::<Request>(frame) {
                Ok(mut request) => serve(&mut request, &mut store, &mut filter, boot_stack_bytes),
                Err(error) => Reply::Error { seq: None, error },
            },
        };
        send(&uart, &reply);
    }
}

/// A fresh state of the live model's input filter (pass-through without a model or a filter).
fn input_filter_state(loaded: &Loaded) -> InputFilterState {
    loaded.map_or(InputFilterState::new(None), |model| model.input_filter_state())
}

/// The reply to one decoded request.
fn serve(
    request: &mut Request,
    store: &mut Store,
    filter: &mut InputFilterState,
    boot_stack_bytes: u32,
) -> Reply {
    let update_reply =
        |seq: u32,
         result: Result<firmware_example::UpdateProgress, firmware_example::update::UpdateError>| {
            match result {
                Ok(progress) => Reply::Update { seq, progress },
                Err(e) => Reply::Error {
                    seq: Some(seq),
                    error: FrameError::Update(e),
                },
            }
        };
    match request {
        Request::UpdateBegin { seq, length, crc32 } => {
            update_reply(*seq, store.update_begin(*length, *crc32))
        }
        Request::UpdateChunk { seq, offset, data } => update_reply(*seq, store.update_chunk(*offset, data)),
        Request::UpdateCommit { seq } => {
            let reply = update_reply(*seq, store.update_commit());
            *filter = input_filter_state(&store.loaded());
            reply
        }
        Request::ResetInputFilter { seq } => {
            *filter = input_filter_state(&store.loaded());
            Reply::Status {
                seq: Some(*seq),
                model: model_status(&store.loaded()),
            }
        }
        _ => serve_model(request, &store.loaded(), filter, boot_stack_bytes),
    }
}

/// The reply to a request about the live model.
fn serve_model(
    request: &mut Request,
    loaded: &Loaded,
    filter: &mut InputFilterState,
    boot_stack_bytes: u32,
) -> Reply {
    match request {
        Request::Estimate { seq, sensors } => match filtered_estimate(loaded, sensors, filter) {
            Ok(estimate) => Reply::Estimate {
                seq: *seq,
                joint_angle_rad: estimate.joint_angle_rad,
                extrapolating: estimate.extrapolating,
            },
            Err(error) => Reply::Error {
                seq: Some(*seq),
                error,
            },
        },
        Request::Status { seq } => Reply::Status {
            seq: Some(*seq),
            model: model_status(loaded),
        },
        Request::Profile {
            seq,
            sensors,
            repetitions,
        } => match profile(loaded, sensors, *repetitions, boot_stack_bytes) {
            Ok(mut report) => {
                report.seq = *seq;
                Reply::Profile(report)
            }
            Err(error) => Reply::Error {
                seq: Some(*seq),
                error,
            },
        },
        Request::Fault { kind, .. } => match kind {
            FaultKind::Panic => panic!("fault injected by the host"),
            FaultKind::HardFault => cortex_m::asm::udf(),
        },
        // Served by `serve`; never reached.
        Request::UpdateBegin { seq, .. }
        | Request::UpdateChunk { seq, .. }
        | Request::UpdateCommit { seq }
        | Request::ResetInputFilter { seq } => Reply::Error {
            seq: Some(*seq),
            error: FrameError::BadEncoding,
        },
    }
}

/// Validates the inputs, passes them (in place) through the model's input filter, the next sample of its stream,
/// and runs the estimator.
fn filtered_estimate(
    loaded: &Loaded,
    sensors: &mut [f32],
    filter: &mut InputFilterState,
) -> Result<estimator::Estimate, FrameError> {
    let model = loaded.as_ref().map_err(|_| FrameError::NoModel)?;
    protocol::validate_sensors(sensors, model.network.inputs())?;
    filter.apply(sensors);
    model.estimate(sensors).map_err(|_| FrameError::EstimateOverflow)
}

/// Validates the inputs and runs the estimator on them as they are (no input filter: a profile measures the
/// network alone).
fn estimate(loaded: &Loaded, sensors: &[f32]) -> Result<estimator::Estimate, FrameError> {
    let model = loaded.as_ref().map_err(|_| FrameError::NoModel)?;
    protocol::validate_sensors(sensors, model.network.inputs())?;
    // Validated above, so the only error left is an overflow on absurd (finite) inputs.
    model.estimate(sensors).map_err(|_| FrameError::EstimateOverflow)
}

/// Measures `repetitions` estimates: SysTick ticks, the loop overhead, the calibration loop, the stack depth.
fn profile(
    loaded: &Loaded,
    sensors: &[f32],
    repetitions: u16,
    boot_stack_bytes: u32,
) -> Result<ProfileReport, FrameError> {
    if repetitions == 0 {
        return Err(FrameError::BadRepetitions);
    }
    let first = estimate(loaded, sensors)?;
    let Ok(model) = loaded.as_ref() else {
        return Err(FrameError::NoModel);
    };
    let estimate_ticks = profile::ticks(|| {
        for _ in 0..repetitions {
            let _ = black_box(estimate_once(model, black_box(sensors)));
        }
    });
    let empty_loop_ticks = profile::ticks(|| {
        for _ in 0..repetitions {
            let _ = black_box(black_box(sensors).len());
        }
    });
    let calibration_ticks = profile::calibration_ticks();
    let peak_stack_bytes = profile::stack_peak_bytes().max(boot_stack_bytes);
    let estimate_stack_bytes = profile::stack_bytes_used(|| {
        let _ = black_box(estimate_once(model, black_box(sensors)));
    });
    Ok(ProfileReport {
        seq: 0,
        joint_angle_rad: first.joint_angle_rad,
        repetitions,
        estimate_ticks,
        empty_loop_ticks,
        calibration_ticks,
        calibration_instructions: profile::CALIBRATION_INSTRUCTIONS,
        estimate_stack_bytes,
        peak_stack_bytes,
    })
}

/// One estimate behind a call boundary, so its frame is measured as a real call would be.
#[inline(never)]
fn estimate_once(model: &Model, sensors: &[f32]) -> Result<estimator::Estimate, estimator::EstimateError> {
    model.estimate(sensors)
}

fn model_status(loaded: &Loaded) -> ModelStatus {
    match loaded {
        Ok(model) => ModelStatus::Ready {
            sensory_set: model.sensory_set.code(),
            inputs: model.network.inputs() as u8,
            hidden: model.network.hidden() as u8,
        },
        Err(error) => ModelStatus::Invalid { error: *error },
    }
}

/// Prints the boot status on the semihosting console.
fn report_boot(status: &ModelStatus) {
    match status {
        ModelStatus::Ready {
            sensory_set,
            inputs,
            hidden,
        } => {
            exit::print("firmware-example: model ready, sensory set ");
            exit::print_u32(u32::from(*sensory_set));
            exit::print(", ");
            exit::print_u32(u32::from(*inputs));
            exit::print("-");
            exit::print_u32(u32::from(*hidden));
            exit::print("-1 network\n");
        }
        ModelStatus::Invalid { error } => {
            exit::print("firmware-example: weight blob rejected (");
            exit::print(error.name());
            exit::print("); estimator off\n");
        }
    }
}

/// Sends one reply frame. Every reply fits a frame (a unit test of the protocol checks the largest).
fn send(uart: &Uart, reply: &Reply) {
    let mut out = [0u8; MAX_FRAME_LEN];
    if let Ok(frame) = protocol::encode_frame(reply, &mut out) {
        uart.write_all(frame);
    }
}

/// The `self-test` boot mode (QEMU smoke run): checks the codec and, with a valid model, one estimate and a
/// profile, prints the results on the semihosting console and exits 0; any failed check exits 1.
fn self_test(loaded: &Loaded, boot_stack_bytes: u32) -> ! {
    // A hand-encoded request (COBS of postcard `Status { seq: 0x1234 }` and its CRC-32) decodes; malformed frames are
    // refused.
    let mut status_frame = [0x08, 0x01, 0xB4, 0x24, 0x48, 0x3C, 0x29, 0x42];
    // `matches!` rather than `==`: a derived `PartialEq` for `Result<Request, FrameError>` costs most of a KiB of
    // flash.
    if !matches!(
        protocol::decode_frame::<Request>(&mut status_frame),
        Ok(Request::Status { seq: 0x1234 })
    ) {
        fail("frame decode");
    }
    if !matches!(
        protocol::decode_frame::<Request>(&mut [0x07, 0x01]),
        Err(FrameError::BadCobs)
    ) {
        fail("bad COBS not detected");
    }
    let mut reply_frame = [0u8; MAX_FRAME_LEN];
    let reply = Reply::Error {
        seq: Some(7),
        error: FrameError::NoModel,
    };
    if protocol::encode_frame(&reply, &mut reply_frame).is_err() {
        fail("frame encode");
    }
    exit::print("self-test: codec ok; SysTick calibration ");
    exit::print_u32(profile::calibration_ticks());
    exit::print(" ticks per ");
    exit::print_u32(profile::CALIBRATION_INSTRUCTIONS);
    exit::print(" instructions; peak stack ");
    exit::print_u32(boot_stack_bytes);
    exit::print(" bytes\n");
    if let Ok(model) = loaded {
        let zeros = [0.0f32; protocol::MAX_INPUTS];
        let inputs = &zeros[..model.network.inputs()];
        match profile(loaded, inputs, 10, boot_stack_bytes) {
            Ok(report) => {
                exit::print("self-test: estimate ok; ");
                exit::print_u32(report.estimate_ticks);
                exit::print(" ticks for 10 estimates, estimate stack ");
                exit::print_u32(report.estimate_stack_bytes);
                exit::print(" bytes\n");
            }
            Err(_) => fail("estimate"),
        }
    } else {
        exit::print("self-test: no valid model in flash, estimate not checked\n");
    }
    exit::print("self-test: passed\n");
    exit::exit_success()
}

fn fail(what: &str) -> ! {
    exit::print("self-test: FAILED: ");
    exit::print(what);
    exit::print("\n");
    exit::exit_failure()
}

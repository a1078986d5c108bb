//! What every Cortex-M board shares (bare-metal targets only): the boot sequence and request loop ([`run`]), the
//! two model buffers in `.bss`, the SysTick [`profiler`], the semihosting [`console`] with the panic and HardFault
//! handlers, and a RAM-backed NOR flash for QEMU boards ([`ram_flash`]). A board's `main` sets up its UART and flash
//! and calls [`run`].

#[cfg(feature = "mps2")]
pub mod cmsdk_uart;
pub mod console;
pub mod control;
pub mod drivers;
pub mod profiler;
pub mod ram_flash;

use core::mem::MaybeUninit;

use cortex_m::peripheral::SYST;
use embedded_io::{Read, Write};

use crate::control::Controller;
use crate::identity::{Board, FirmwareBuild};
use crate::protocol::{self, FaultKind, FrameError, ModelStatus, Reply, Request, MAX_FRAME_LEN};
use crate::service::{Live, Model, Profiler, Service, SlotFlash};
use profiler::SysTickProfiler;

/// The two model buffers, in .bss (a `Model::empty()` initialiser would put 2 KiB of initial values in flash per
/// model): the live one serves, the spare one takes an update's decode, then they swap.
static mut MODELS: [MaybeUninit<Model>; 2] = [MaybeUninit::uninit(), MaybeUninit::uninit()];

/// The two controller buffers, in .bss for the same reason: the armed one, and the spare a `ControlStart` builds
/// before they swap (`Service::boot` disarms both).
static mut CONTROLLERS: [MaybeUninit<Option<Controller>>; 2] = [MaybeUninit::uninit(), MaybeUninit::uninit()];

/// A booted firmware: the link side, the live model, and the profiler ([`boot`]).
pub struct Booted<F: SlotFlash> {
    /// The link side (flash, update, spare model).
    pub service: Service<'static, F>,
    /// The live model and its filter.
    pub live: Live<'static>,
    /// SysTick and the stack.
    pub profiler: SysTickProfiler,
}

/// Boots: paints the stack, starts SysTick, decodes the newest valid slot of `flash` into the static model buffers
/// and reports it on the semihosting console; the firmware reports itself as `build`. `None` if called a second
/// time (the buffers are handed out once).
pub fn boot<F: SlotFlash>(build: FirmwareBuild, flash: F, syst: SYST) -> Option<Booted<F>> {
    static TAKEN: core::sync::atomic::AtomicBool = core::sync::atomic::AtomicBool::new(false);
    let taken = cortex_m::interrupt::free(|_| {
        let taken = TAKEN.load(core::sync::atomic::Ordering::Relaxed);
        TAKEN.store(true, core::sync::atomic::Ordering::Relaxed);
        taken
    });
    if taken {
        return None;
    }
    profiler::paint_free_stack();
    let profiler = SysTickProfiler::start(syst);
    // SAFETY: TAKEN makes these the only references to MODELS and CONTROLLERS ever made.
    let [a, b] = unsafe { &mut *core::ptr::addr_of_mut!(MODELS) };
    // SAFETY: as for MODELS.
    let [c, d] = unsafe { &mut *core::ptr::addr_of_mut!(CONTROLLERS) };
    let models = [empty_model(a), empty_model(b)];
    let controllers = [c.write(None), d.write(None)];
    let mut profiler = profiler;
    let mut booted = None;
    // The boot's cost in SysTick ticks (instructions under QEMU's -icount, with a profile's calibration): the slot
    // scan, a signed image's verification, the decode.
    let boot_ticks = profiler.ticks(|| booted = Some(Service::boot(flash, models, controllers, build)));
    let (mut service, live) = booted?;
    report_boot(&live.model_status());
    console::print("firmware-example: boot took ");
    console::print_u32(boot_ticks.unwrap_or(u32::MAX));
    console::print(" SysTick ticks\n");
    // Before any profile repaints part of the stack: the boot path (blob decoding) is the deepest one.
    service.set_boot_stack_bytes(profiler::stack_peak_bytes());
    Some(Booted {
        service,
        live,
        profiler,
    })
}

/// Boots ([`boot`]) and serves the link forever in one loop: sends the boot status, runs the self-test if QEMU asked
/// for it, then answers every frame. Call once, from `main`, before anything deep has run.
pub fn run<L: Read + Write, F: SlotFlash>(board: Board, mut link: L, flash: F, syst: SYST) -> ! {
    let Some(Booted {
        mut service,
        mut live,
        mut profiler,
    }) = boot(FirmwareBuild::for_board(board), flash, syst)
    else {
        console::exit_failure()
    };
    if crate::service::send(&mut link, &service.status(&mut live, None)).is_err() {
        console::exit_failure();
    }
    if self_test_requested() {
        self_test(&mut service, &mut live, &mut profiler);
    }
    match service.serve(&mut link, &mut live, &mut profiler) {
        Ok(kind) => commit_fault(kind),
        // The board's link does not fail; if it did, start over.
        Err(_) => console::exit_failure(),
    }
}

/// Fails as [`crate::Request::Fault`] asked (the HIL tests check that a firmware never hangs on either).
pub fn commit_fault(kind: FaultKind) -> ! {
    match kind {
        FaultKind::Panic => panic!("fault injected by the host"),
        FaultKind::HardFault => cortex_m::asm::udf(),
    }
}

/// Writes an empty model into `slot`, in place (`Model::write_empty`: no 2 KiB stack temporary; the `profile` HIL
/// test checks the stack).
fn empty_model(slot: &'static mut MaybeUninit<Model>) -> &'static mut Model {
    Model::write_empty(slot)
}

/// Prints the boot status on the semihosting console.
fn report_boot(status: &ModelStatus) {
    match status {
        ModelStatus::Ready {
            sensory_set,
            inputs,
            hidden,
            ..
        } => {
            #[cfg(feature = "defmt")]
            defmt::info!(
                "model ready: sensory set {=u8}, {=u8}-{=u8}-1 network",
                *sensory_set,
                *inputs,
                *hidden
            );
            console::print("firmware-example: model ready, sensory set ");
            console::print_u32(u32::from(*sensory_set));
            console::print(", ");
            console::print_u32(u32::from(*inputs));
            console::print("-");
            console::print_u32(u32::from(*hidden));
            console::print("-1 network\n");
        }
        ModelStatus::Invalid { error } => {
            #[cfg(feature = "defmt")]
            defmt::warn!("weight blob rejected ({=str}); estimator off", error.name());
            console::print("firmware-example: weight blob rejected (");
            console::print(error.name());
            console::print("); estimator off\n");
        }
    }
}

/// Whether QEMU was started with the semihosting argument `self-test`
/// (`-semihosting-config enable=on,target=native,arg=firmware-example,arg=self-test`).
fn self_test_requested() -> bool {
    #[cfg(feature = "semihosting")]
    {
        let mut line = [0u8; 64];
        let mut block: [usize; 2] = [line.as_mut_ptr() as usize, line.len()];
        // SAFETY: SYS_GET_CMDLINE writes at most `block[1]` bytes into `line` and the length into `block[1]`; the
        // block is passed by address (the asm may read and write memory).
        let failed = unsafe {
            cortex_m_semihosting::syscall1(cortex_m_semihosting::nr::GET_CMDLINE, block.as_mut_ptr() as usize)
        };
        if failed != 0 {
            return false;
        }
        // SAFETY: `block` is a live local; read it after the host wrote it.
        let len = unsafe { core::ptr::read_volatile(&block[1]) }.min(line.len());
        line[..len].split(|&b| b == b' ').any(|word| word == b"self-test")
    }
    #[cfg(not(feature = "semihosting"))]
    false
}

/// The `self-test` boot mode (QEMU smoke run): checks the codec and, with a valid model, a profile of 10 estimates,
/// prints the results on the semihosting console and exits 0; any failed check exits 1.
fn self_test<'m, F: SlotFlash>(
    service: &mut Service<'m, F>,
    live: &mut Live<'m>,
    profiler: &mut SysTickProfiler,
) -> ! {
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
    console::print("self-test: codec ok; SysTick calibration ");
    console::print_u32(profiler.calibration_ticks());
    console::print(" ticks per ");
    console::print_u32(SysTickProfiler::CALIBRATION_INSTRUCTIONS);
    console::print(" instructions; peak stack ");
    console::print_u32(profiler.stack_peak_bytes());
    console::print(" bytes\n");
    if let Ok(inputs) = live.model().map(|model| model.network.inputs()) {
        let mut request = Request::Profile {
            seq: 0,
            sensors: heapless::Vec::new(),
            repetitions: 10,
        };
        if let Request::Profile { sensors, .. } = &mut request {
            for _ in 0..inputs {
                let _ = sensors.push(0.0);
            }
        }
        match service.handle(&mut request, live, profiler) {
            crate::service::Handled::Reply(Reply::Profile(report)) => {
                console::print("self-test: estimate ok; ");
                console::print_u32(report.estimate_ticks);
                console::print(" ticks for 10 estimates, estimate stack ");
                console::print_u32(report.estimate_stack_bytes);
                console::print(" bytes\n");
            }
            _ => fail("estimate"),
        }
    } else {
        console::print("self-test: no valid model in flash, estimate not checked\n");
    }
    console::print("self-test: passed\n");
    console::exit_success()
}

fn fail(what: &str) -> ! {
    console::print("self-test: FAILED: ");
    console::print(what);
    console::print("\n");
    console::exit_failure()
}

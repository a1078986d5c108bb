//! The insideout control firmware on QEMU's `mps2-an386` (Cortex-M4F), an RTIC 2 application: a hardware timer at
//! 1 kHz runs the control task — the oldest queued sensor frame through the input filter and the estimator — at the
//! highest priority; the link (UART0) is served at lower priorities and never delays it, except for a `Profile`
//! request, a measurement that holds the model while it runs. The tasks' work is the core's
//! (`firmware_example::rt::control`); this file binds it to the board's interrupts.
//!
//! Under hardware in the loop the sensor frames come over the link (`Request::Estimate`, queued for the control
//! task, answered by it at its next tick); on a robot the task reads its encoders and load cells itself (README,
//! porting). `Request::TaskStats` reports the task's worst case.
#![cfg_attr(target_os = "none", no_std, no_main)]

#[cfg(target_os = "none")]
#[rtic::app(device = board_mps2_an386::pac, peripherals = false)]
mod app {
    use board_mps2_an386::Timer;
    use firmware_example::protocol::{Reply, TaskStats};
    use firmware_example::rt::cmsdk_uart::{Uart, UartRx, UartTx};
    use firmware_example::rt::control::{control_run, LinkTask, FRAME_QUEUE, REPLY_QUEUE, RX_QUEUE};
    use firmware_example::rt::profiler::SysTickProfiler;
    use firmware_example::rt::ram_flash::MappedRamNor;
    use firmware_example::rt::{self, console};
    use firmware_example::service::{self, Frame, Live, LiveAccess, Profiler};
    use firmware_example::task::ControlTask;
    use firmware_example::{Board, FirmwareBuild};
    use heapless::spsc::{Consumer, Producer, Queue};

    /// The control task's rate (Hz).
    const CONTROL_RATE_HZ: u32 = 1_000;

    #[shared]
    struct Shared {
        live: Live<'static>,
        stats: TaskStats,
    }

    #[local]
    struct Local {
        task: ControlTask,
        link: LinkTask<'static, 'static, MappedRamNor, UartTx>,
        rx: UartRx,
        timer: Timer,
        bytes_in: Producer<'static, u8, RX_QUEUE>,
        frames_out: Consumer<'static, Frame, FRAME_QUEUE>,
        replies_in: Producer<'static, Reply, REPLY_QUEUE>,
    }

    #[init(local = [
        bytes: Queue<u8, RX_QUEUE> = Queue::new(),
        frames: Queue<Frame, FRAME_QUEUE> = Queue::new(),
        replies: Queue<Reply, REPLY_QUEUE> = Queue::new(),
    ])]
    fn init(cx: init::Context) -> (Shared, Local) {
        // SAFETY: memory.x reserves BLOB and BLOB_B for the slots; nothing else touches them.
        let flash = unsafe { MappedRamNor::new() };
        let build = FirmwareBuild::for_board(Board::Mps2An386).with_control_task(CONTROL_RATE_HZ as u16);
        let Some(rt::Booted {
            service,
            mut live,
            mut profiler,
        }) = rt::boot(build, flash, cx.core.SYST)
        else {
            console::exit_failure()
        };
        // SAFETY: UART0 of mps2-an386 (RX interrupt 0, bound to `receive`); this is its only driver.
        let (rx, mut tx) = unsafe { Uart::enable(0x4000_4000, 0) }.split();
        let _ = service::send(&mut tx, &service.status(&mut live, None));
        let stats = TaskStats::new(
            1_000_000 / CONTROL_RATE_HZ,
            profiler.calibration_ticks(),
            SysTickProfiler::CALIBRATION_INSTRUCTIONS,
        );
        // SAFETY: timer 0 is this firmware's alone.
        let timer = unsafe { Timer::start(CONTROL_RATE_HZ) };
        let (bytes_in, bytes_out) = cx.local.bytes.split();
        let (frames_in, frames_out) = cx.local.frames.split();
        let (replies_in, replies_out) = cx.local.replies.split();
        let link = LinkTask::new(service, profiler, tx, bytes_out, frames_in, replies_out);
        (
            Shared { live, stats },
            Local {
                task: ControlTask::new(1_000_000 / CONTROL_RATE_HZ),
                link,
                rx,
                timer,
                bytes_in,
                frames_out,
                replies_in,
            },
        )
    }

    /// The control task, at every timer tick. A robot's board writes `task.torque_nm()` to its motor PWM here.
    #[task(binds = TIMER0, priority = 2, shared = [live, stats], local = [task, timer, frames_out, replies_in])]
    fn control(mut cx: control::Context) {
        cx.local.timer.clear_interrupt();
        let task = cx.local.task;
        let (took_frame, ticks) = control_run(
            task,
            &mut Locked(&mut cx.shared.live),
            cx.local.frames_out,
            cx.local.replies_in,
        );
        cx.shared
            .stats
            .lock(|stats| task.record(stats, took_frame, ticks));
    }

    /// UART0's receive interrupt: the bytes into the link task's queue.
    #[task(binds = UART0RX, priority = 1, local = [rx, bytes_in])]
    fn receive(cx: receive::Context) {
        while let Some(byte) = cx.local.rx.try_read_byte() {
            // A full queue drops the byte; the frame it belonged to fails its CRC and the host sends it again.
            let _ = cx.local.bytes_in.enqueue(byte);
        }
    }

    /// The link, at the lowest priority; sleeps when there is nothing to do (a byte or a tick wakes it).
    #[idle(shared = [live, stats], local = [link])]
    fn idle(mut cx: idle::Context) -> ! {
        loop {
            let stats = &mut cx.shared.stats;
            match cx
                .local
                .link
                .pass(&mut Locked(&mut cx.shared.live), || stats.lock(|s| *s))
            {
                Ok(true) => {}
                // An interrupt between the queue checks and here leaves its event pending: WFI returns at once.
                Ok(false) => cortex_m::asm::wfi(),
                Err(kind) => rt::commit_fault(kind),
            }
        }
    }

    /// The live state behind RTIC's lock, for the link side.
    struct Locked<'a, M>(&'a mut M);

    impl<M: rtic::Mutex<T = Live<'static>>> LiveAccess<'static> for Locked<'_, M> {
        fn lock<R>(&mut self, f: impl FnOnce(&mut Live<'static>) -> R) -> R {
            self.0.lock(f)
        }
    }
}

#[cfg(not(target_os = "none"))]
fn main() {
    eprintln!("board-mps2-an386-control is firmware for thumbv7em-none-eabihf (QEMU mps2-an386)");
    std::process::exit(2);
}

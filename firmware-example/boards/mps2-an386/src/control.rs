//! The insideout control firmware on QEMU's `mps2-an386` (Cortex-M4F), an RTIC 2 application: a hardware timer at
//! 1 kHz runs the control task — the newest sensor frame through the input filter and the estimator — at the
//! highest priority; the link (UART0) is served at lower priorities and never delays it, except for a `Profile`
//! request, a measurement that holds the model while it runs.
//!
//! Under hardware in the loop the sensor frames come over the link (`Request::Estimate`, queued for the control
//! task, answered by it at its next tick); on a robot the task reads its encoders and load cells itself (README,
//! porting). `Request::TaskStats` reports the task's worst case.
#![cfg_attr(target_os = "none", no_std, no_main)]

#[cfg(target_os = "none")]
#[rtic::app(device = board_mps2_an386::pac, peripherals = false)]
mod app {
    use board_mps2_an386::Timer;
    use firmware_example::protocol::{FrameError, LinkAccumulator, Pushed, Reply, TaskStats};
    use firmware_example::rt::cmsdk_uart::{Uart, UartRx, UartTx};
    use firmware_example::rt::profiler::SysTickProfiler;
    use firmware_example::rt::ram_flash::MappedRamNor;
    use firmware_example::rt::{self, console};
    use firmware_example::service::{self, Frame, Handled, Live, LiveAccess, Profiler, Service};
    use firmware_example::{Board, FirmwareBuild};
    use heapless::spsc::{Consumer, Producer, Queue};

    /// The control task's rate (Hz).
    const CONTROL_RATE_HZ: u32 = 1_000;
    /// Sensor frames waiting for the control task (one a tick; the link's rate is about the same).
    const FRAME_QUEUE: usize = 8;
    /// Replies waiting for the link.
    const REPLY_QUEUE: usize = 8;
    /// Received bytes waiting for the link task (four frames).
    const RX_QUEUE: usize = 256;

    #[shared]
    struct Shared {
        live: Live<'static>,
        stats: TaskStats,
    }

    #[local]
    struct Local {
        service: Service<'static, MappedRamNor>,
        profiler: SysTickProfiler,
        tx: UartTx,
        rx: UartRx,
        timer: Timer,
        bytes_in: Producer<'static, u8, RX_QUEUE>,
        bytes_out: Consumer<'static, u8, RX_QUEUE>,
        frames_in: Producer<'static, Frame, FRAME_QUEUE>,
        frames_out: Consumer<'static, Frame, FRAME_QUEUE>,
        replies_in: Producer<'static, Reply, REPLY_QUEUE>,
        replies_out: Consumer<'static, Reply, REPLY_QUEUE>,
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
        let Some(booted) = rt::boot(build, flash, cx.core.SYST) else {
            console::exit_failure()
        };
        let rt::Booted {
            service,
            mut live,
            mut profiler,
        } = booted;
        // SAFETY: UART0 of mps2-an386 (RX interrupt 0, bound to `receive`); this is its only driver.
        let (rx, mut tx) = unsafe { Uart::enable(0x4000_4000, 0) }.split();
        let _ = service::send(&mut tx, &service.status(&mut live, None));
        let calibration_ticks = profiler.calibration_ticks();
        // SAFETY: timer 0 is this firmware's alone.
        let timer = unsafe { Timer::start(CONTROL_RATE_HZ) };
        let (bytes_in, bytes_out) = cx.local.bytes.split();
        let (frames_in, frames_out) = cx.local.frames.split();
        let (replies_in, replies_out) = cx.local.replies.split();
        let stats = TaskStats::new(
            1_000_000 / CONTROL_RATE_HZ,
            calibration_ticks,
            SysTickProfiler::CALIBRATION_INSTRUCTIONS,
        );
        (
            Shared { live, stats },
            Local {
                service,
                profiler,
                tx,
                rx,
                timer,
                bytes_in,
                bytes_out,
                frames_in,
                frames_out,
                replies_in,
                replies_out,
            },
        )
    }

    /// The control task: at every timer tick, the oldest waiting sensor frame through the filter and the
    /// estimator; its reply queued for the link.
    #[task(binds = TIMER0, priority = 2, shared = [live, stats], local = [timer, frames_out, replies_in])]
    fn control(mut cx: control::Context) {
        let start = SysTickProfiler::now();
        cx.local.timer.clear_interrupt();
        let took_frame = match cx.local.frames_out.dequeue() {
            Some(mut frame) => {
                let reply = cx
                    .shared
                    .live
                    .lock(|live| live.estimate_reply(frame.seq, &mut frame.sensors));
                // The link drains the replies faster than frames arrive; a full queue would lose this reply,
                // which the host counts as lost and asks again.
                let _ = cx.local.replies_in.enqueue(reply);
                true
            }
            None => false,
        };
        let ticks = SysTickProfiler::since(start);
        cx.shared.stats.lock(|stats| stats.record(took_frame, ticks));
    }

    /// UART0's receive interrupt: the bytes into the link task's queue.
    #[task(binds = UART0RX, priority = 1, local = [rx, bytes_in])]
    fn receive(cx: receive::Context) {
        while let Some(byte) = cx.local.rx.try_read_byte() {
            // A full queue drops the byte; the frame it belonged to fails its CRC and the host sends it again.
            let _ = cx.local.bytes_in.enqueue(byte);
        }
    }

    /// The live state behind RTIC's lock, for the link side.
    struct Locked<'a, M>(&'a mut M);

    impl<M: rtic::Mutex<T = Live<'static>>> LiveAccess<'static> for Locked<'_, M> {
        fn lock<R>(&mut self, f: impl FnOnce(&mut Live<'static>) -> R) -> R {
            self.0.lock(f)
        }
    }

    /// The link, at the lowest priority: frames from the received bytes; sensor frames to the control task, every
    /// other request to the service; replies out. Sleeps when there is nothing to do (a byte or a tick wakes it).
    #[idle(shared = [live, stats], local = [service, profiler, tx, bytes_out, frames_in, replies_out])]
    fn idle(mut cx: idle::Context) -> ! {
        let mut frames = LinkAccumulator::new();
        loop {
            let mut busy = false;
            while let Some(reply) = cx.local.replies_out.dequeue() {
                let _ = service::send(cx.local.tx, &reply);
                busy = true;
            }
            if let Some(byte) = cx.local.bytes_out.dequeue() {
                busy = true;
                let handled = match frames.push(byte) {
                    Pushed::Pending => None,
                    Pushed::Overflow => Some(Handled::Reply(Reply::Error {
                        seq: None,
                        error: FrameError::TooLong,
                    })),
                    Pushed::Frame(frame) => {
                        let frames_in = &mut *cx.local.frames_in;
                        let stats = &mut cx.shared.stats;
                        cx.local.service.handle_link_frame(
                            frame,
                            &mut Locked(&mut cx.shared.live),
                            cx.local.profiler,
                            |sample| frames_in.enqueue(sample).is_ok(),
                            |seq| stats.lock(|s| TaskStats { seq, ..*s }),
                        )
                    }
                };
                match handled {
                    None => {}
                    Some(Handled::Reply(reply)) => {
                        let _ = service::send(cx.local.tx, &reply);
                    }
                    Some(Handled::Fault(kind)) => rt::commit_fault(kind),
                }
            }
            if !busy {
                // A byte (UART0RX) or a tick (TIMER0) wakes the core; an interrupt between the checks above and
                // here leaves its event pending, and WFI returns at once.
                cortex_m::asm::wfi();
            }
        }
    }
}

#[cfg(not(target_os = "none"))]
fn main() {
    eprintln!("board-mps2-an386-control is firmware for thumbv7em-none-eabihf (QEMU mps2-an386)");
    std::process::exit(2);
}

//! The two tasks of a control-task firmware, for any board's RTIC application: [`control_run`] (the fixed-rate
//! task: the oldest queued sensor frame through the filter and the estimator, or the controller, and the link
//! watchdog; `crate::task`) and [`LinkTask`] (the lowest priority: frames from the received bytes, sensor frames
//! queued for the control task, every other request to the [`Service`], replies out). A board's application holds
//! the queues and binds the interrupts; these functions do the work, so every board runs the same.

use embedded_io::Write;
use heapless::spsc::{Consumer, Producer};

use super::profiler::SysTickProfiler;
use crate::protocol::{FrameError, LinkAccumulator, Pushed, Reply, TaskStats};
use crate::service::{self, Frame, Handled, LiveAccess, Service, SlotFlash};
use crate::task::ControlTask;

/// Sensor frames waiting for the control task (7: one a tick, and the link brings about as many).
pub const FRAME_QUEUE: usize = 8;
/// Replies waiting for the link (7).
pub const REPLY_QUEUE: usize = 8;
/// Received bytes waiting for the link task (255: seven estimate frames, or two of the largest frames).
pub const RX_QUEUE: usize = 256;

/// One run of the control task ([`ControlTask::run`]): the oldest waiting sensor frame, if any, through the filter
/// and the estimator or the controller, its reply queued for the link; without a control frame, a period more for
/// the link watchdog. Returns whether it took a frame and how many SysTick ticks it ran; `task` then holds the
/// torques to command.
pub fn control_run<'m>(
    task: &mut ControlTask,
    live: &mut impl LiveAccess<'m>,
    frames: &mut Consumer<'_, Frame, FRAME_QUEUE>,
    replies: &mut Producer<'_, Reply, REPLY_QUEUE>,
) -> (bool, u32) {
    let start = SysTickProfiler::now();
    let frame = frames.dequeue();
    let took_frame = frame.is_some();
    if let Some(reply) = task.run(live, frame) {
        // The link drains the replies faster than frames arrive; a full queue would lose this reply, which the
        // host counts as lost and asks again.
        let _ = replies.enqueue(reply);
    }
    (took_frame, SysTickProfiler::since(start))
}

/// The link side of a control-task firmware.
pub struct LinkTask<'q, 'm, F: SlotFlash, W: Write> {
    /// The flash, the update and the spare model.
    pub service: Service<'m, F>,
    /// SysTick and the stack, for `Profile`.
    pub profiler: SysTickProfiler,
    /// The UART's transmitter.
    pub tx: W,
    /// Bytes from the receive interrupt.
    pub bytes: Consumer<'q, u8, RX_QUEUE>,
    /// Sensor frames to the control task.
    pub frames: Producer<'q, Frame, FRAME_QUEUE>,
    /// Replies from the control task.
    pub replies: Consumer<'q, Reply, REPLY_QUEUE>,
    accumulator: LinkAccumulator,
    dropped_frames: u32,
}

impl<'q, 'm, F: SlotFlash, W: Write> LinkTask<'q, 'm, F, W> {
    /// The link task over these parts.
    pub fn new(
        service: Service<'m, F>,
        profiler: SysTickProfiler,
        tx: W,
        bytes: Consumer<'q, u8, RX_QUEUE>,
        frames: Producer<'q, Frame, FRAME_QUEUE>,
        replies: Consumer<'q, Reply, REPLY_QUEUE>,
    ) -> Self {
        LinkTask {
            service,
            profiler,
            tx,
            bytes,
            frames,
            replies,
            accumulator: LinkAccumulator::new(),
            dropped_frames: 0,
        }
    }

    /// Sends the control task's replies, then handles one received byte. Returns whether there was anything to do
    /// (if not, the caller sleeps until an interrupt), or the fault a request asked for.
    pub fn pass(
        &mut self,
        live: &mut impl LiveAccess<'m>,
        stats: impl FnOnce() -> TaskStats,
    ) -> Result<bool, crate::FaultKind> {
        let mut busy = false;
        while let Some(reply) = self.replies.dequeue() {
            let _ = service::send(&mut self.tx, &reply);
            busy = true;
        }
        let Some(byte) = self.bytes.dequeue() else {
            return Ok(busy);
        };
        let handled = match self.accumulator.push(byte) {
            Pushed::Pending => None,
            Pushed::Overflow => Some(Handled::Reply(Reply::Error {
                seq: None,
                error: FrameError::TooLong,
            })),
            Pushed::Frame(frame) => {
                let frames = &mut self.frames;
                let dropped = core::cell::Cell::new(self.dropped_frames);
                let handled = self.service.handle_link_frame(
                    frame,
                    live,
                    &mut self.profiler,
                    |sample| {
                        let queued = frames.enqueue(sample).is_ok();
                        if !queued {
                            dropped.set(dropped.get().wrapping_add(1));
                        }
                        queued
                    },
                    |seq| TaskStats {
                        seq,
                        dropped_frames: dropped.get(),
                        ..stats()
                    },
                );
                self.dropped_frames = dropped.get();
                handled
            }
        };
        match handled {
            None => {}
            Some(Handled::Reply(reply)) => {
                let _ = service::send(&mut self.tx, &reply);
            }
            Some(Handled::Fault(kind)) => return Err(kind),
        }
        Ok(true)
    }
}

//! Measuring the estimate path on the target ([`crate::service::Profiler`]): SysTick ticks, a calibration loop of
//! known length, stack painting.
//!
//! On QEMU with `-icount shift=N` every instruction advances virtual time by 2^N ns and SysTick (core clock) counts
//! virtual time, so ticks are proportional to executed instructions; the calibration loop gives the ratio. On a real
//! Cortex-M4 the same numbers are core cycles.

use core::arch::asm;
use core::ptr::{read_volatile, write_volatile};

use cortex_m::peripheral::syst::SystClkSource;
use cortex_m::peripheral::SYST;

use crate::service::Profiler;

/// SysTick's counter is 24 bits wide.
const SYSTICK_MASK: u32 = 0x00FF_FFFF;

/// Iterations of the calibration loop; each is two instructions (`subs`, `bne`).
const CALIBRATION_ITERATIONS: u32 = 100_000;

/// Instructions executed by [`calibration_ticks`]'s loop.
pub const CALIBRATION_INSTRUCTIONS: u32 = 2 * CALIBRATION_ITERATIONS;

/// The word painted below the stack pointer before a measured call.
const PAINT: u32 = 0xC0FF_EE55;

/// The most stack bytes [`stack_bytes_used`] can see.
const PAINT_DEPTH_BYTES: u32 = 2048;

/// SysTick, free-running on the core clock, and the stack: the firmware's [`Profiler`].
pub struct SysTickProfiler {
    syst: SYST,
}

impl SysTickProfiler {
    /// Starts SysTick counting down from 2^24 − 1 on the core clock, over and over.
    pub fn start(mut syst: SYST) -> SysTickProfiler {
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(SYSTICK_MASK);
        syst.clear_current();
        syst.enable_counter();
        SysTickProfiler { syst }
    }
}

impl SysTickProfiler {
    /// SysTick's counter now (it counts down), to time a stretch with [`SysTickProfiler::since`] where the profiler
    /// itself is not at hand (an interrupt handler).
    pub fn now() -> u32 {
        SYST::get_current()
    }

    /// Ticks since [`SysTickProfiler::now`] returned `start` (right if less than 2^24 ticks have passed).
    pub fn since(start: u32) -> u32 {
        start.wrapping_sub(SYST::get_current()) & SYSTICK_MASK
    }
}

impl Profiler for SysTickProfiler {
    const CALIBRATION_INSTRUCTIONS: u32 = CALIBRATION_INSTRUCTIONS;

    /// SysTick ticks spent in `work`; `None` if it took 2^24 − 1 ticks or more, which the 24-bit counter cannot
    /// hold. The counter is restarted from its reload value first, so that it passes zero (COUNTFLAG) exactly when
    /// the measurement would be wrong, never because it started near zero.
    fn ticks<F: FnOnce()>(&mut self, work: F) -> Option<u32> {
        // Writing the current value clears it and COUNTFLAG; the next tick reloads it.
        self.syst.clear_current();
        let _ = self.syst.has_wrapped();
        let mut start = SYST::get_current();
        while start == 0 {
            start = SYST::get_current();
        }
        work();
        let end = SYST::get_current();
        if self.syst.has_wrapped() {
            return None;
        }
        Some(start.wrapping_sub(end) & SYSTICK_MASK)
    }

    fn calibration_ticks(&mut self) -> u32 {
        self.ticks(|| {
            let mut n = CALIBRATION_ITERATIONS;
            // SAFETY: a register-only countdown loop.
            unsafe {
                asm!("2:", "subs {n}, {n}, #1", "bne 2b", n = inout(reg) n, options(nomem, nostack));
            }
            core::hint::black_box(n);
        })
        .unwrap_or(0)
    }

    fn stack_peak_bytes(&self) -> u32 {
        stack_peak_bytes()
    }

    fn stack_bytes_used<F: FnOnce()>(&mut self, work: F) -> u32 {
        stack_bytes_used(work)
    }
}

extern "C" {
    /// The lowest address the stack may reach (the end of .bss; cortex-m-rt's link.x).
    static _stack_end: u32;
    /// The initial stack pointer (the top of RAM).
    static _stack_start: u32;
}

/// Paints all free stack below the caller (call first thing at boot; see [`stack_peak_bytes`]).
pub fn paint_free_stack() {
    paint((core::ptr::addr_of!(_stack_end) as u32 + 3) & !3);
}

/// The deepest the stack has reached since [`paint_free_stack`], in bytes below its top (the first word that no
/// longer holds the paint, scanning up from the end of .bss).
pub fn stack_peak_bytes() -> u32 {
    let top = core::ptr::addr_of!(_stack_start) as u32;
    let mut addr = (core::ptr::addr_of!(_stack_end) as u32 + 3) & !3;
    // SAFETY: [end of .bss, top of RAM) is RAM; reading it is harmless.
    while addr < top && unsafe { read_volatile(addr as *const u32) } == PAINT {
        addr += 4;
    }
    top - addr
}

/// The bytes of stack `work` uses below the caller's stack pointer (stack painting; at most 2 KiB are seen).
#[inline(never)]
pub fn stack_bytes_used<F: FnOnce()>(work: F) -> u32 {
    let sp = cortex_m::register::msp::read();
    let floor = core::ptr::addr_of!(_stack_end) as u32;
    let bottom = sp.saturating_sub(PAINT_DEPTH_BYTES).max(floor + 64) & !3;
    paint(bottom);
    work();
    let mut addr = bottom;
    // SAFETY: [bottom, sp) is stack RAM below the live frames, painted just above.
    while addr < sp && unsafe { read_volatile(addr as *const u32) } == PAINT {
        addr += 4;
    }
    sp - addr
}

/// Paints the free stack from `bottom` up to just below this function's own frame.
#[inline(never)]
fn paint(bottom: u32) {
    let top = cortex_m::register::msp::read() - 16;
    let mut addr = bottom;
    while addr < top {
        // SAFETY: [bottom, top) lies between the end of .bss and the live stack: unused memory.
        unsafe { write_volatile(addr as *mut u32, PAINT) };
        addr += 4;
    }
}

//! What the boards' UART and flash drivers share: the polled receive loop behind their `embedded_io::Read`, and
//! the range check and memory-mapped read behind their `NorFlash`.

/// A UART receiver polled from the link loop, its receive interrupt only waking the core from WFI.
pub trait PolledRx {
    /// Whether a received byte is waiting.
    fn byte_ready(&self) -> bool;
    /// Takes the waiting byte (call only when [`PolledRx::byte_ready`]).
    fn take_byte(&self) -> u8;
    /// Clears the receive interrupt's pending state (so that WFI waits for the next byte).
    fn clear_pending(&self);
}

/// `embedded_io::Read::read` for a polled receiver: sleeps (WFI) until the first byte, then takes what else has
/// arrived, up to `buf.len()`. A byte arriving between the check and WFI leaves the interrupt pending, and WFI
/// returns at once.
pub fn read_polled(rx: &impl PolledRx, buf: &mut [u8]) -> usize {
    let Some((first, rest)) = buf.split_first_mut() else {
        return 0;
    };
    while !rx.byte_ready() {
        rx.clear_pending();
        if !rx.byte_ready() {
            cortex_m::asm::wfi();
        }
    }
    *first = rx.take_byte();
    let mut n = 1;
    for slot in rest {
        if !rx.byte_ready() {
            break;
        }
        *slot = rx.take_byte();
        n += 1;
    }
    n
}

/// The start of `len` bytes at `offset` if they lie within `capacity` and both are multiples of `align`.
pub fn checked_range(offset: u32, len: usize, align: usize, capacity: usize) -> Option<usize> {
    let start = offset as usize;
    let in_range = start.checked_add(len).is_some_and(|end| end <= capacity);
    (in_range && start % align == 0 && len % align == 0).then_some(start)
}

/// Reads `bytes.len()` bytes of memory-mapped flash from `base + start`.
///
/// # Safety
/// `base + start .. base + start + bytes.len()` must be readable memory that nothing writes meanwhile.
pub unsafe fn read_mapped(base: *const u8, start: usize, bytes: &mut [u8]) {
    for (k, b) in bytes.iter_mut().enumerate() {
        // SAFETY: within the range the caller vouches for.
        *b = unsafe { core::ptr::read_volatile(base.add(start + k)) };
    }
}

//! How a run ends: panic and HardFault handlers that end a QEMU run with a failure code (semihosting exit), and the
//! small semihosting console the firmware prints its diagnostics on; with feature `defmt`, the same reports go to a
//! debug probe over RTT (`defmt-rtt`).

#[cfg(feature = "defmt")]
use defmt_rtt as _;

use core::panic::PanicInfo;

use cortex_m_rt::{exception, ExceptionFrame};

/// Writes `text` to the debugger's console (QEMU: its stderr/stdout); does nothing without the `semihosting`
/// feature.
pub fn print(text: &str) {
    print_bytes(text.as_bytes());
}

/// Writes ASCII `bytes` to the console (no UTF-8 check: the digit printers below need none, and
/// `core::str::from_utf8` costs half a kilobyte of flash).
fn print_bytes(bytes: &[u8]) {
    #[cfg(feature = "semihosting")]
    if let Ok(mut out) = cortex_m_semihosting::hio::hstdout() {
        let _ = out.write_all(bytes);
    }
    #[cfg(not(feature = "semihosting"))]
    let _ = bytes;
}

/// Prints `value` in decimal.
pub fn print_u32(value: u32) {
    let mut digits = [0u8; 10];
    let mut i = digits.len();
    let mut rest = value;
    // An opaque bound: unrolled for ten digits, this loop took half a kilobyte of flash.
    let most = core::hint::black_box(digits.len());
    for _ in 0..most {
        i -= 1;
        if let Some(digit) = digits.get_mut(i) {
            *digit = b'0' + (rest % 10) as u8;
        }
        rest /= 10;
        if rest == 0 {
            break;
        }
    }
    print_bytes(digits.get(i..).unwrap_or(b"?"));
}

/// Prints `value` as 8 hex digits with a `0x` prefix.
pub fn print_hex(value: u32) {
    let mut digits = *b"0x00000000";
    for (k, digit) in digits[2..].iter_mut().enumerate() {
        let nibble = (value >> (28 - 4 * k)) & 0xF;
        *digit = b"0123456789abcdef"[nibble as usize];
    }
    print_bytes(&digits);
}

/// Ends the run successfully (QEMU exits with 0). On a board without semihosting it resets.
pub fn exit_success() -> ! {
    #[cfg(feature = "semihosting")]
    cortex_m_semihosting::debug::exit(cortex_m_semihosting::debug::EXIT_SUCCESS);
    cortex_m::peripheral::SCB::sys_reset()
}

/// Ends the run with a failure (QEMU exits with 1). On a board without semihosting it resets.
pub fn exit_failure() -> ! {
    #[cfg(feature = "semihosting")]
    cortex_m_semihosting::debug::exit(cortex_m_semihosting::debug::EXIT_FAILURE);
    cortex_m::peripheral::SCB::sys_reset()
}

#[panic_handler]
fn panic(info: &PanicInfo) -> ! {
    cortex_m::interrupt::disable();
    #[cfg(feature = "defmt")]
    match info.location() {
        Some(location) => defmt::error!("panic at {=str}:{=u32}", location.file(), location.line()),
        None => defmt::error!("panic"),
    }
    print("firmware-example: panic");
    if let Some(location) = info.location() {
        print(" at ");
        print(location.file());
        print(":");
        print_u32(location.line());
    }
    print("\n");
    exit_failure()
}

#[exception]
unsafe fn HardFault(frame: &ExceptionFrame) -> ! {
    #[cfg(feature = "defmt")]
    defmt::error!("HardFault at pc {=u32:#010x}", frame.pc());
    print("firmware-example: HardFault at pc ");
    print_hex(frame.pc());
    print("\n");
    exit_failure()
}

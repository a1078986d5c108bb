//! The portable core of the insideout firmware, `#![no_std]` and heap-free, with no board in it: the serial
//! protocol ([`protocol`], COBS frames with a CRC-32), the weight blob in its flash slots ([`flash`], [`slots`]), the
//! A/B update ([`update`]), the controller ([`control`], `insideout_control`'s loop in f32), the request handling
//! and link loop ([`service`], over `embedded-io` and `embedded-storage`), a control task's run ([`task`]), what a
//! build is ([`identity`]) and the host's half of an update ([`client`]).
//!
//! On Cortex-M targets [`rt`] adds what every board shares: the SysTick profiler, stack painting, the semihosting
//! console, the panic and HardFault handlers, and [`rt::run`], which a board's `main` calls with its UART and flash.
//! The boards are thin crates in `boards/` (memory map, UART and flash glue only).
#![cfg_attr(not(test), no_std)]
#![deny(missing_docs)]
#![cfg_attr(not(target_os = "none"), deny(unsafe_code))]

pub mod client;
pub mod control;
pub mod fault;
pub mod flash;
pub mod identity;
pub mod protocol;
#[cfg(target_os = "none")]
pub mod rt;
pub mod service;
pub mod signing;
pub mod slots;
pub mod task;
pub mod update;

/// The COBS crate the frames are encoded with (`protocol`), for hosts that build frames by hand.
pub use cobs;
pub use fault::BlobFault;
pub use identity::{Board, FirmwareBuild, TanhKernel};
pub use protocol::{
    ControlFilter, ControllerKind, FaultKind, FrameError, ModelStatus, ProfileReport, Reply, Request,
    SafeReason, UpdateProgress,
};
pub use signing::UpdatePolicy;

/// Where the weight blob lives in flash (the `BLOB` region of `memory.x`), for the QEMU `-device loader` or a
/// flasher's `--base-address`.
pub const WEIGHT_BLOB_ADDRESS: u32 = 0x0001_0000;

/// The size of one weight-blob slot, in bytes (slot A at [`WEIGHT_BLOB_ADDRESS`], slot B right after it;
/// [`slots`]).
pub const WEIGHT_BLOB_REGION_LEN: u32 = 0x1000;

/// Where slot B starts (`BLOB_B` in memory.x).
pub const WEIGHT_BLOB_B_ADDRESS: u32 = WEIGHT_BLOB_ADDRESS + WEIGHT_BLOB_REGION_LEN;

/// Hidden-unit capacity of the firmware's model storage (the estimator's default; the paper sweeps H up to 19,
/// SPEC §7.1). The model (2 KiB at 12 inputs) lives in .bss and is decoded into in place.
pub const MAX_HIDDEN: usize = 32;

#[cfg(test)]
mod tests {
    use super::*;

    /// The ORIGIN and LENGTH (in bytes) of `region` in memory.x.
    fn region(name: &str) -> (u32, u32) {
        let line = include_str!("../boards/mps2-an386/memory.x")
            .lines()
            .find(|l| l.trim_start().starts_with(name) && l.contains("ORIGIN"))
            .expect("region in memory.x");
        let field = |key: &str| {
            let value = line
                .split(key)
                .nth(1)
                .expect("field")
                .trim_start_matches([' ', '=']);
            value.split([',', ' ']).next().expect("value").to_string()
        };
        let origin = u32::from_str_radix(field("ORIGIN").trim_start_matches("0x"), 16).expect("hex origin");
        let length = field("LENGTH");
        let length = match length.strip_suffix('K') {
            Some(kib) => kib.parse::<u32>().expect("KiB") * 1024,
            None => length.parse().expect("bytes"),
        };
        (origin, length)
    }

    #[test]
    fn blob_constants_match_memory_x() {
        assert_eq!(region("BLOB"), (WEIGHT_BLOB_ADDRESS, WEIGHT_BLOB_REGION_LEN));
        let (flash_origin, flash_len) = region("FLASH");
        assert!(
            flash_origin + flash_len <= WEIGHT_BLOB_ADDRESS,
            "the firmware must not reach into the blob region"
        );
        assert_eq!(region("RAM"), (0x2000_0000, 8 * 1024));
    }

    #[test]
    fn the_largest_supported_blob_fits_the_region() {
        let largest = estimator::max_encoded_len(protocol::MAX_INPUTS, MAX_HIDDEN);
        assert!(largest <= WEIGHT_BLOB_REGION_LEN as usize, "{largest} bytes");
    }
}

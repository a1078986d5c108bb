//! The host-visible half of the firmware example: the serial protocol ([`protocol`]) and its COBS framing
//! ([`cobs`]), `#![no_std]` and heap-free, shared by the firmware binary and the host harness in `tests/`.
//!
//! The firmware itself is the binary target (`src/main.rs`); on the host it is only a stub.
#![cfg_attr(not(test), no_std)]
#![deny(missing_docs)]
#![deny(unsafe_code)]

pub mod cobs;
pub mod flash;
pub mod protocol;

pub use protocol::{BlobFault, FaultKind, FrameError, ModelStatus, ProfileReport, Reply, Request};

/// Where the weight blob lives in flash (the `BLOB` region of `memory.x`), for the QEMU `-device loader` or a
/// flasher's `--base-address`.
pub const WEIGHT_BLOB_ADDRESS: u32 = 0x0000_8000;

/// The size of the weight-blob flash region, in bytes.
pub const WEIGHT_BLOB_REGION_LEN: u32 = 0x1000;

/// Hidden-unit capacity of the firmware's model storage: the paper sweeps H up to 19 (SPEC §7.1). Each copy of a
/// 12-input model costs 56 bytes per hidden unit, and boot decoding holds about three copies on the stack, so 20
/// (not the estimator's default 32) keeps the boot stack well inside the 8 KiB RAM budget.
pub const MAX_HIDDEN: usize = 20;

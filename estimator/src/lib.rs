#![doc = include_str!("../README.md")]
#![cfg_attr(not(test), no_std)]
#![deny(missing_docs)]
#![deny(unsafe_code)]

pub mod blob;
pub mod crc;
pub mod error;
#[cfg(feature = "ffi")]
pub mod ffi;
pub mod filter;
mod format;
// `m4_kernel`: bare-metal hard-float Arm (set by `build.rs`).
#[cfg(m4_kernel)]
mod m4;
pub mod math;
pub mod model;
pub mod network;
pub mod provenance;
pub mod sensory;
pub mod signature;
mod validate;

#[cfg(feature = "encode")]
pub use blob::encode;
pub use blob::{decode, decode_expecting, decode_into, inspect, max_encoded_len, BlobHeader};
pub use crc::crc32;
pub use error::{BlobError, EstimateError};
pub use filter::{InputFilterState, InputLowPass, JointModel, JointObserver, JointStatePredictor};
/// The `heapless` crate this one uses (for [`PlantPresetLabel`] and [`BlobHeader`]), so users need not depend on it.
pub use heapless;
pub use model::Model;
pub use network::{Estimate, Network, NetworkWeights, DEFAULT_EXTRAPOLATION_MARGIN};
pub use provenance::{PlantPresetLabel, Provenance, StopReason, UnknownStopReason, PLANT_PRESET_CAPACITY};
pub use sensory::{SensorySet, Signal, UnknownSensorySet, JOINT_ANGLE_COLUMN};

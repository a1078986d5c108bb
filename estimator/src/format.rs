//! The two numbers of the blob format that other modules' messages quote; a leaf module, so that `error` can name
//! them without depending on `blob` or `provenance`.

/// The newest format version this build writes and reads (the fifth byte): 2, a network with an input filter.
/// History: `BLOB.md`.
pub const FORMAT_VERSION: u8 = 2;

/// The version of a network without an input filter, written byte for byte as before version 2 existed, so that
/// readers of version 1 keep reading every such network.
pub const FORMAT_VERSION_UNFILTERED: u8 = 1;

/// Most bytes of UTF-8 in [`crate::Provenance::plant_preset`].
pub const PLANT_PRESET_CAPACITY: usize = 16;

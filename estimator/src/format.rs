//! The two numbers of the blob format that other modules' messages quote; a leaf module, so that `error` can name
//! them without depending on `blob` or `provenance`.

/// The format version this build writes and reads (the fifth byte). History: `BLOB.md`.
pub const FORMAT_VERSION: u8 = 1;

/// Most bytes of UTF-8 in [`crate::Provenance::plant_preset`].
pub const PLANT_PRESET_CAPACITY: usize = 16;

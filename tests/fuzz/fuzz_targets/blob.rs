//! cargo-fuzz target `blob`: [`insideout_tests::fuzz_checks::blob`] on every input (see ../README.md).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| insideout_tests::fuzz_checks::blob(data));

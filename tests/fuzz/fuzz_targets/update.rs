//! cargo-fuzz target `update`: [`insideout_tests::fuzz_checks::update`] on every input (see ../README.md).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| insideout_tests::fuzz_checks::update(data));

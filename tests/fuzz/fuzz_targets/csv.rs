//! cargo-fuzz target `csv`: [`insideout_tests::fuzz_checks::csv`] on every input (see ../README.md).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| insideout_tests::fuzz_checks::csv(data));

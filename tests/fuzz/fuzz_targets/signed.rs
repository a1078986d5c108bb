//! cargo-fuzz target `signed`: [`insideout_tests::fuzz_checks::signed`] on every input (see ../README.md).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| insideout_tests::fuzz_checks::signed(data));

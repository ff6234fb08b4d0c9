#![no_main]
//! See `rumbo_fuzz::gridmap` for what this target drives and checks.

libfuzzer_sys::fuzz_target!(|data: &[u8]| rumbo_fuzz::gridmap::run(data));

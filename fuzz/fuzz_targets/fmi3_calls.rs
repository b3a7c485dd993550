//! libFuzzer entry point; the harness and its invariants are in `src/fmi3_calls.rs`.

#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| hdd_servo_fmu_fuzz::fmi3_calls::run(data));

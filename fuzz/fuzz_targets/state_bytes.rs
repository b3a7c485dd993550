//! libFuzzer entry point; the harness and its invariants are in `src/state_bytes.rs`.

#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| hdd_servo_fmu_fuzz::state_bytes::run(data));

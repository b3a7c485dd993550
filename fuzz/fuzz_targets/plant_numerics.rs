//! libFuzzer entry point; the harness and its invariants are in `src/plant_numerics.rs`.

#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| hdd_servo_fmu_fuzz::plant_numerics::run(data));

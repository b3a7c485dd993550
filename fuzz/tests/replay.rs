//! Replays the committed corpus (`corpus/<target>/`) and the regression inputs
//! (`regressions/<target>/`) through the harnesses, without libFuzzer or a sanitizer: every
//! invariant the fuzzer checks is checked again on each input.

use std::fs;
use std::path::Path;

fn replay(target: &str, run: fn(&[u8])) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut count = 0;
    for dir in ["corpus", "regressions"] {
        let Ok(entries) = fs::read_dir(root.join(dir).join(target)) else {
            continue;
        };
        for entry in entries {
            let path = entry.unwrap().path();
            let data = fs::read(&path).unwrap();
            eprintln!("{}", path.display());
            run(&data);
            count += 1;
        }
    }
    assert!(count > 0, "no corpus for {target}");
}

#[test]
fn fmi_calls_corpus() {
    replay("fmi_calls", hdd_servo_fmu_fuzz::fmi_calls::run);
}

#[test]
fn fmi3_calls_corpus() {
    replay("fmi3_calls", hdd_servo_fmu_fuzz::fmi3_calls::run);
}

#[test]
fn me_calls_corpus() {
    replay("me_calls", hdd_servo_fmu_fuzz::me_calls::run);
}

#[test]
fn state_bytes_corpus() {
    replay("state_bytes", hdd_servo_fmu_fuzz::state_bytes::run);
}

#[test]
fn plant_numerics_corpus() {
    replay("plant_numerics", hdd_servo_fmu_fuzz::plant_numerics::run);
}

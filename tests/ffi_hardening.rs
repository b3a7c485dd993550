//! Independence and reproducibility of instances through the C functions: `fmi2Reset`
//! after 1000 steps, 16 threads each running their own closed loops, and a serialised state
//! continued in another process — each bit-identical to a fresh, single-threaded,
//! single-process run. States from another build, another model or a truncated file are
//! refused with a reason.

#![cfg(not(all(target_arch = "aarch64", target_vendor = "apple")))]

mod common;

use common::{closed_loop_bits, Fmu};
use hdd_servo_fmu::fmi::model::{guid, Model};
use hdd_servo_fmu::fmi::snapshot::{encode, BuildTag};
use hdd_servo_fmu::fmi::types::*;
use hdd_servo_fmu::models::adaptive::AdaptiveFmu;
use hdd_servo_fmu::models::pid::PidFmu;
use hdd_servo_fmu::models::plant::PlantFmu;
use std::path::{Path, PathBuf};
use std::process::Command;

const STEP: f64 = 1e-4;

/// Every Real variable of `M`, as bits, after one step.
fn all_reals<M: Model>(fmu: &Fmu) -> Vec<u64> {
    let vr: Vec<u32> = M::variables()
        .iter()
        .filter(|v| v.type_name() == "Real")
        .map(|v| v.value_reference)
        .collect();
    fmu.reals(&vr).into_iter().map(f64::to_bits).collect()
}

/// Steps `from..to` with the model's first Real input driven by a sine, recording
/// every Real variable.
fn drive<M: Model>(fmu: &Fmu, from: usize, to: usize) -> Vec<Vec<u64>> {
    let input = M::variables()
        .iter()
        .find(|v| v.causality == hdd_servo_fmu::fmi::model::Causality::Input)
        .expect("an input")
        .value_reference;
    (from..to)
        .map(|k| {
            assert_eq!(fmu.set_real(input, 0.3 * (k as f64 * 0.01).sin()), fmi2OK);
            assert_eq!(
                fmu.step(k as f64 * STEP, STEP),
                fmi2OK,
                "{:?}",
                fmu.log.last()
            );
            all_reals::<M>(fmu)
        })
        .collect()
}

fn reset_reruns_like_a_fresh_instance<M: Model>() {
    let fmu = Fmu::product::<M>("reset").initialized(0.0, None);
    let first = drive::<M>(&fmu, 0, 1000);
    assert_eq!(fmu.reset(), fmi2OK);
    let fmu = fmu.initialized(0.0, None);
    let rerun = drive::<M>(&fmu, 0, 1000);
    let fresh = Fmu::product::<M>("fresh").initialized(0.0, None);
    let expected = drive::<M>(&fresh, 0, 1000);
    assert_eq!(
        first,
        expected,
        "{}: two fresh instances differ",
        M::MODEL_IDENTIFIER
    );
    assert_eq!(
        rerun,
        expected,
        "{}: reset is not a fresh start",
        M::MODEL_IDENTIFIER
    );
}

#[test]
fn reset_after_1000_steps_reruns_bit_identically_for_every_model() {
    reset_reruns_like_a_fresh_instance::<PlantFmu>();
    reset_reruns_like_a_fresh_instance::<AdaptiveFmu>();
    reset_reruns_like_a_fresh_instance::<PidFmu>();
}

#[test]
fn sixteen_threads_reproduce_the_single_threaded_closed_loops_bit_for_bit() {
    const STEPS: usize = 2000;
    let adaptive = closed_loop_bits::<AdaptiveFmu>(STEPS, STEP);
    let pid = closed_loop_bits::<PidFmu>(STEPS, STEP);
    assert_ne!(adaptive, pid, "the two controllers give different loops");
    let runs: Vec<_> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..16)
            .map(|_| {
                scope.spawn(|| {
                    (
                        closed_loop_bits::<AdaptiveFmu>(STEPS, STEP),
                        closed_loop_bits::<PidFmu>(STEPS, STEP),
                    )
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (i, (a, p)) in runs.iter().enumerate() {
        assert!(a == &adaptive, "thread {i}: adaptive loop differs");
        assert!(p == &pid, "thread {i}: PID loop differs");
    }
}

// ---------------------------------------------------------------------------------------
// Across processes

/// Set in the child process: the serialised state to continue from, and where to write
/// the continuation.
const STATE_FILE: &str = "HDD_CROSS_PROCESS_STATE";
const TRACE_FILE: &str = "HDD_CROSS_PROCESS_TRACE";

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("cross-process");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(format!("{name}-{}", std::process::id()))
}

fn to_bytes(trace: &[Vec<u64>]) -> Vec<u8> {
    trace
        .iter()
        .flatten()
        .flat_map(|b| b.to_le_bytes())
        .collect()
}

/// Restores `bytes` into a fresh adaptive-controller instance and runs steps 500..1000.
fn continue_from(bytes: &[u8]) -> Vec<Vec<u64>> {
    let fmu = Fmu::product::<AdaptiveFmu>("continuation");
    let (status, mut state) = fmu.deserialize(bytes);
    assert_eq!(status, fmi2OK, "{:?}", fmu.log.last());
    assert_eq!(fmu.set_state(state), fmi2OK);
    assert_eq!(fmu.free_state(&mut state), fmi2OK);
    drive::<AdaptiveFmu>(&fmu, 500, 1000)
}

/// In the child: continues the state in `STATE_FILE` and writes the trace to `TRACE_FILE`.
/// Run directly (no variables set) it checks the same continuation within one process.
#[test]
fn cross_process_child() {
    match (std::env::var_os(STATE_FILE), std::env::var_os(TRACE_FILE)) {
        (Some(state), Some(trace)) => {
            let bytes = std::fs::read(state).unwrap();
            std::fs::write(trace, to_bytes(&continue_from(&bytes))).unwrap();
        }
        _ => {
            let (bytes, expected) = state_after_500_steps();
            assert_eq!(continue_from(&bytes), expected);
        }
    }
}

/// A serialised state after 500 steps, and the original's steps 500..1000.
fn state_after_500_steps() -> (Vec<u8>, Vec<Vec<u64>>) {
    let fmu = Fmu::product::<AdaptiveFmu>("origin").initialized(0.0, None);
    drive::<AdaptiveFmu>(&fmu, 0, 500);
    let mut state = fmu.get_state();
    let bytes = fmu.serialize(state);
    assert_eq!(fmu.free_state(&mut state), fmi2OK);
    (bytes, drive::<AdaptiveFmu>(&fmu, 500, 1000))
}

#[test]
fn a_state_serialised_in_one_process_continues_bit_identically_in_another() {
    let (bytes, expected) = state_after_500_steps();
    let state_file = scratch("state");
    let trace_file = scratch("trace");
    std::fs::write(&state_file, &bytes).unwrap();
    let status = Command::new(std::env::current_exe().unwrap())
        .args(["--exact", "cross_process_child", "--test-threads=1"])
        .env(STATE_FILE, &state_file)
        .env(TRACE_FILE, &trace_file)
        .status()
        .unwrap();
    assert!(status.success(), "child process failed: {status}");
    let continued = std::fs::read(&trace_file).unwrap();
    assert_eq!(continued.len(), 500 * expected[0].len() * 8);
    assert!(
        continued == to_bytes(&expected),
        "the child's continuation differs"
    );
    for path in [state_file, trace_file] {
        std::fs::remove_file(path).unwrap();
    }
}

/// Bytes read back from a file by a fresh instance of `M`: refused with `needle` in the log.
fn refused_from_file<M: Model>(bytes: &[u8], name: &str, needle: &str) {
    let path = scratch(name);
    std::fs::write(&path, bytes).unwrap();
    let read = std::fs::read(&path).unwrap();
    std::fs::remove_file(&path).unwrap();
    let fmu = Fmu::product::<M>(name);
    let (status, state) = fmu.deserialize(&read);
    assert_eq!(status, fmi2Error, "{name}");
    assert!(state.is_null(), "{name}");
    assert!(
        fmu.logged_error("fmi2DeSerializeFMUstate", needle),
        "{name}: {:?}",
        fmu.log.last()
    );
    // The instance is untouched and works.
    let fmu = fmu.initialized(0.0, None);
    assert_eq!(fmu.step(0.0, STEP), fmi2OK);
}

#[test]
fn states_from_another_build_another_model_or_a_truncated_file_are_refused() {
    let (bytes, _) = state_after_500_steps();
    // Another build: the library's own encoder with the tag of a differently shaped payload.
    let other_shape = (7u32, [1.5f64; 3]);
    let other_build = encode(
        &guid::<AdaptiveFmu>(),
        BuildTag::of(&other_shape).unwrap(),
        &other_shape,
    )
    .unwrap();
    refused_from_file::<AdaptiveFmu>(&other_build, "other-build", "different build");
    refused_from_file::<PlantFmu>(&bytes, "other-model", "belongs to the model");
    refused_from_file::<PidFmu>(&bytes, "other-model-pid", "belongs to the model");
    for cut in [0, 1, 20, bytes.len() / 2, bytes.len() - 1] {
        refused_from_file::<AdaptiveFmu>(&bytes[..cut], "truncated", "truncated");
    }
}

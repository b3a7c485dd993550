//! 16 threads, each running its own closed loops on the shared library (both controllers
//! through the FMI 2.0 functions; through the FMI 3.0 functions the plain ones and, side by
//! side with them, the clocked ones in Event Mode), give the single-threaded traces bit for
//! bit: a plain program, without libtest.
//!
//! Without the test harness the only threads are ours, so a ThreadSanitizer build of this
//! program (`cargo xtask sanitize`, and the `tsan` stage of `cargo xtask test`) reports races
//! in our code only: libtest's result channel lives in the uninstrumented standard library
//! (no rust-src here for `-Zbuild-std`) and shows up as a false race under the harness.
//! Thread creation and joining are pthread calls, which TSan intercepts, so the
//! happens-before edges between the threads are seen.

mod common;
mod ffi3_common;

use common::closed_loop_bits;
use ffi3_common::{event_mode_loop, plain_loop};
use hdd_servo_fmu::models::adaptive::AdaptiveFmu;
use hdd_servo_fmu::models::pid::PidFmu;
use std::process::ExitCode;

const STEP: f64 = 1e-4;
const STEPS: usize = 2000;
const THREADS: usize = 16;

/// One thread's loops: FMI 2.0 adaptive and PID; FMI 3.0 plain adaptive and PID (`u`, `x`),
/// clocked adaptive and PID (`u`).
type Runs = (
    Vec<[u64; 2]>,
    Vec<[u64; 2]>,
    Vec<(u64, u64)>,
    Vec<(u64, u64)>,
    Vec<u64>,
    Vec<u64>,
);

fn loops() -> Runs {
    (
        closed_loop_bits::<AdaptiveFmu>(STEPS, STEP),
        closed_loop_bits::<PidFmu>(STEPS, STEP),
        plain_loop::<AdaptiveFmu>(STEPS, STEP),
        plain_loop::<PidFmu>(STEPS, STEP),
        event_mode_loop::<AdaptiveFmu>(STEPS, STEP),
        event_mode_loop::<PidFmu>(STEPS, STEP),
    )
}

fn main() -> ExitCode {
    let single = loops();
    if single.0 == single.1 || single.2 == single.3 || single.4 == single.5 {
        eprintln!("threads_tsan: the two controllers gave the same loop, so a mix-up could hide");
        return ExitCode::FAILURE;
    }
    // The clocked controller at its ticks is the plain controller-first loop's `u`.
    let plain_u = |trace: &[(u64, u64)]| trace.iter().map(|&(u, _)| u).collect::<Vec<_>>();
    if plain_u(&single.2) != single.4 || plain_u(&single.3) != single.5 {
        eprintln!("threads_tsan: the clocked controllers differ from the plain 3.0 loops");
        return ExitCode::FAILURE;
    }
    let runs: Vec<Runs> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..THREADS).map(|_| scope.spawn(loops)).collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("a loop thread panicked"))
            .collect()
    });
    let differing: Vec<usize> = (0..THREADS).filter(|&i| runs[i] != single).collect();
    if differing.is_empty() {
        println!(
            "threads_tsan: {THREADS} threads × (2 FMI 2.0 + 2 plain FMI 3.0 + 2 clocked FMI 3.0 loops) × {STEPS} steps: bit-identical to one thread"
        );
        ExitCode::SUCCESS
    } else {
        eprintln!("threads_tsan: threads {differing:?} differ from the single-threaded loops");
        ExitCode::FAILURE
    }
}

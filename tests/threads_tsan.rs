//! 16 threads, each running its own closed loops on the shared library (both controllers),
//! give the single-threaded traces bit for bit: a plain program, without libtest.
//!
//! Without the test harness the only threads are ours, so a ThreadSanitizer build of this
//! program (`cargo xtask sanitize`, and the `tsan` stage of `cargo xtask test`) reports races
//! in our code only: libtest's result channel lives in the uninstrumented standard library
//! (no rust-src here for `-Zbuild-std`) and shows up as a false race under the harness.
//! Thread creation and joining are pthread calls, which TSan intercepts, so the
//! happens-before edges between the threads are seen.

mod common;

use common::closed_loop_bits;
use hdd_servo_fmu::models::adaptive::AdaptiveFmu;
use hdd_servo_fmu::models::pid::PidFmu;
use std::process::ExitCode;

const STEP: f64 = 1e-4;
const STEPS: usize = 2000;
const THREADS: usize = 16;

fn main() -> ExitCode {
    let adaptive = closed_loop_bits::<AdaptiveFmu>(STEPS, STEP);
    let pid = closed_loop_bits::<PidFmu>(STEPS, STEP);
    if adaptive == pid {
        eprintln!("threads_tsan: the two controllers gave the same loop, so a mix-up could hide");
        return ExitCode::FAILURE;
    }
    let runs: Vec<_> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..THREADS)
            .map(|_| {
                scope.spawn(|| {
                    (
                        closed_loop_bits::<AdaptiveFmu>(STEPS, STEP),
                        closed_loop_bits::<PidFmu>(STEPS, STEP),
                    )
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("a loop thread panicked"))
            .collect()
    });
    let differing: Vec<usize> = (0..THREADS)
        .filter(|&i| runs[i].0 != adaptive || runs[i].1 != pid)
        .collect();
    if differing.is_empty() {
        println!("threads_tsan: {THREADS} threads × 2 controllers × {STEPS} steps: bit-identical to one thread");
        ExitCode::SUCCESS
    } else {
        eprintln!("threads_tsan: threads {differing:?} differ from the single-threaded loops");
        ExitCode::FAILURE
    }
}

//! What the two bench binaries share.

use std::time::{Duration, Instant};

/// Median and fastest of `repetitions` timed calls of `f`: on a shared machine the fastest is
/// the least disturbed.
pub fn median_and_fastest(repetitions: usize, mut f: impl FnMut()) -> (Duration, Duration) {
    let mut times: Vec<Duration> = (0..repetitions)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed()
        })
        .collect();
    times.sort();
    (times[times.len() / 2], times[0])
}

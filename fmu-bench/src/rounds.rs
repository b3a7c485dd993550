//! Timing that outlasts the machine's phases.
//!
//! The VM these benches run on alternates between a fast and a slow phase, about 1.6× apart for
//! the same binary, each lasting seconds to minutes: longer than a criterion measurement, whose
//! median then lands in one phase or the other. Here the same work is timed in short rounds
//! spread over a longer window, each round also timing a [`yardstick`]: a fixed workload whose
//! code never changes with the FMUs'. Its time tells which phase a round ran in, and the ratio
//! of a case to it is a cost that the phases cancel out of.

use std::hint::black_box;
use std::time::{Duration, Instant};

/// A fixed floating-point workload: classical RK4 on the van der Pol oscillator (μ = 1), a
/// few milliseconds of dependent multiplies and adds. It stands in for "how fast is the core
/// right now" and must stay as it is, so that its figures compare across commits.
pub fn yardstick() -> Duration {
    const STEPS: usize = 100_000;
    const H: f64 = 1e-3;
    let f = |x: f64, v: f64| (v, (1.0 - x * x) * v - x);
    let (mut x, mut v) = black_box((2.0_f64, 0.0_f64));
    let start = Instant::now();
    for _ in 0..STEPS {
        let (k1x, k1v) = f(x, v);
        let (k2x, k2v) = f(x + 0.5 * H * k1x, v + 0.5 * H * k1v);
        let (k3x, k3v) = f(x + 0.5 * H * k2x, v + 0.5 * H * k2v);
        let (k4x, k4v) = f(x + H * k3x, v + H * k3v);
        x += H / 6.0 * (k1x + 2.0 * (k2x + k3x) + k4x);
        v += H / 6.0 * (k1v + 2.0 * (k2v + k3v) + k4v);
    }
    let elapsed = start.elapsed();
    black_box((x, v));
    elapsed
}

/// One round: the case's time and the yardstick's, taken back to back.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Round {
    pub case_ns: f64,
    pub yardstick_ns: f64,
}

/// Runs `rounds` rounds, one every `every`; in each, every case of `cases` (which returns its
/// own timed span, so that its set-up stays untimed) right after a yardstick. Returns the
/// rounds of each case, in the order of `cases`.
pub fn spread(
    rounds: usize,
    every: Duration,
    cases: &mut [&mut dyn FnMut() -> Duration],
) -> Vec<Vec<Round>> {
    let mut out = vec![Vec::with_capacity(rounds); cases.len()];
    let start = Instant::now();
    for i in 0..rounds {
        // Sleeping to the slot rather than for a fixed time keeps the window's length fixed.
        let slot = every * i as u32;
        if let Some(wait) = slot.checked_sub(start.elapsed()) {
            std::thread::sleep(wait);
        }
        for (case, out) in cases.iter_mut().zip(&mut out) {
            let yardstick_ns = yardstick().as_secs_f64() * 1e9;
            let case_ns = case().as_secs_f64() * 1e9;
            out.push(Round {
                case_ns,
                yardstick_ns,
            });
        }
    }
    out
}

/// `rounds` with each case's time times `factor` (per step, say), the yardstick's as it was.
pub fn scaled(rounds: &[Round], factor: f64) -> Vec<Round> {
    rounds
        .iter()
        .map(|r| Round {
            case_ns: r.case_ns * factor,
            ..*r
        })
        .collect()
}

/// The spread of a set of rounds against one target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    pub fastest_ns: f64,
    pub median_ns: f64,
    pub slowest_ns: f64,
    /// Of the rounds, the share whose case took at most the target.
    pub within_target: f64,
    /// The yardstick's slowest round over its fastest: how far apart the phases were.
    pub phase_spread: f64,
    /// The case's median cost in yardsticks.
    pub median_ratio: f64,
    /// The ratio's 10th and 90th percentiles over its median: how well the phases cancel.
    pub ratio_band: (f64, f64),
    /// The median ratio times the fastest yardstick: the case at the machine's fast phase.
    pub at_fast_phase_ns: f64,
}

/// Summarises `rounds` (at least one) against `target_ns`.
pub fn summarise(rounds: &[Round], target_ns: f64) -> Summary {
    assert!(!rounds.is_empty(), "no rounds to summarise");
    let case: Vec<f64> = sorted(rounds.iter().map(|r| r.case_ns));
    let yardstick: Vec<f64> = sorted(rounds.iter().map(|r| r.yardstick_ns));
    let ratio: Vec<f64> = sorted(rounds.iter().map(|r| r.case_ns / r.yardstick_ns));
    let median_ratio = quantile(&ratio, 0.5);
    let within = case.iter().filter(|&&ns| ns <= target_ns).count();
    Summary {
        fastest_ns: case[0],
        median_ns: quantile(&case, 0.5),
        slowest_ns: case[case.len() - 1],
        within_target: within as f64 / case.len() as f64,
        phase_spread: yardstick[yardstick.len() - 1] / yardstick[0],
        median_ratio,
        ratio_band: (
            quantile(&ratio, 0.1) / median_ratio,
            quantile(&ratio, 0.9) / median_ratio,
        ),
        at_fast_phase_ns: median_ratio * yardstick[0],
    }
}

fn sorted(values: impl Iterator<Item = f64>) -> Vec<f64> {
    let mut v: Vec<f64> = values.collect();
    v.sort_by(f64::total_cmp);
    v
}

/// The `q`-quantile of sorted `values`, interpolated linearly between neighbours.
fn quantile(values: &[f64], q: f64) -> f64 {
    let at = q * (values.len() - 1) as f64;
    let (below, above) = (at.floor() as usize, at.ceil() as usize);
    values[below] + (values[above] - values[below]) * (at - below as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn round(case_ns: f64, yardstick_ns: f64) -> Round {
        Round {
            case_ns,
            yardstick_ns,
        }
    }

    #[test]
    fn a_machine_wide_slow_phase_cancels_out_of_the_ratio() {
        // Three rounds in a fast phase, two in a phase 1.6× slower for both.
        let rounds = [
            round(20.0, 10.0),
            round(32.0, 16.0),
            round(21.0, 10.5),
            round(32.0, 16.0),
            round(20.0, 10.0),
        ];
        let s = summarise(&rounds, 25.0);
        assert_eq!(
            (s.fastest_ns, s.median_ns, s.slowest_ns),
            (20.0, 21.0, 32.0)
        );
        assert_eq!(s.within_target, 0.6);
        assert_eq!(s.phase_spread, 1.6);
        assert_eq!(s.median_ratio, 2.0);
        assert_eq!(s.ratio_band, (1.0, 1.0));
        assert_eq!(s.at_fast_phase_ns, 20.0);
    }

    #[test]
    fn a_slowdown_of_the_case_alone_shows_in_the_ratio_band() {
        let rounds = [round(10.0, 10.0), round(10.0, 10.0), round(30.0, 10.0)];
        let s = summarise(&rounds, 100.0);
        assert_eq!(s.within_target, 1.0);
        assert_eq!(s.phase_spread, 1.0);
        assert_eq!(s.median_ratio, 1.0);
        // The 90th percentile lies 80 % of the way from the second ratio (1) to the third (3).
        assert!((s.ratio_band.1 - 2.6).abs() < 1e-12, "{:?}", s.ratio_band);
        assert_eq!(s.ratio_band.0, 1.0);
    }

    #[test]
    fn scaling_changes_the_case_and_keeps_the_yardstick() {
        let s = scaled(&[round(20.0, 10.0), round(40.0, 12.0)], 0.5);
        assert_eq!(s, [round(10.0, 10.0), round(20.0, 12.0)]);
    }

    #[test]
    fn quantiles_interpolate_between_neighbours() {
        let v = [1.0, 2.0, 4.0, 8.0];
        assert_eq!(quantile(&v, 0.0), 1.0);
        assert_eq!(quantile(&v, 1.0), 8.0);
        assert_eq!(quantile(&v, 0.5), 3.0);
        assert_eq!(quantile(&[5.0], 0.9), 5.0);
    }

    #[test]
    fn rounds_keep_their_slots_and_time_the_case() {
        let start = Instant::now();
        let (mut a, mut b) = (|| Duration::from_micros(7), || Duration::from_micros(9));
        let rounds = spread(3, Duration::from_millis(20), &mut [&mut a, &mut b]);
        // Slots at 0, 20 and 40 ms: the window lasts at least 40 ms.
        assert!(start.elapsed() >= Duration::from_millis(40));
        assert_eq!(rounds.len(), 2);
        for (case, micros) in rounds.iter().zip([7.0, 9.0]) {
            assert_eq!(case.len(), 3);
            for r in case {
                assert_eq!(r.case_ns, micros * 1e3);
                assert!(r.yardstick_ns > 0.0);
            }
        }
    }
}

//! The fuzz harnesses of hdd-servo-fmu, one module per libFuzzer target.
//!
//! Each `run(data)` decodes the fuzzer's bytes (with `arbitrary`) into calls and panics on a
//! broken invariant, which libFuzzer records as a crash. The same functions replay the
//! committed corpus in `tests/replay.rs`, without libFuzzer or a sanitizer.

#![cfg(not(all(target_arch = "aarch64", target_vendor = "apple")))]

#[path = "../../tests/common/mod.rs"]
mod common;

pub mod fmi3_calls;
pub mod fmi_calls;
pub mod me_calls;
pub mod plant_numerics;
pub mod state_bytes;

use arbitrary::{Arbitrary, Unstructured};
use common::{Fmu, Log};
use hdd_servo_fmu::fmi::exports::fmi2SetupExperiment;
use hdd_servo_fmu::fmi::types::{fmi2Fatal, fmi2Status};

/// A real number as an importer might pass one: ordinary, or one of the values that break
/// arithmetic.
#[derive(Arbitrary, Debug, Clone, Copy)]
pub enum Real {
    /// `n / 256`: small numbers on a grid, so sequences can hit valid values.
    Small(i16),
    /// Any bit pattern.
    Bits(u64),
    Nan,
    PosInf,
    NegInf,
    /// The smallest positive denormal, times the given factor.
    Denormal(u8),
    /// ±1e300-ish.
    Huge(bool),
    Zero,
    NegZero,
}

impl Real {
    pub fn value(self) -> f64 {
        match self {
            Self::Small(n) => f64::from(n) / 256.0,
            Self::Bits(b) => f64::from_bits(b),
            Self::Nan => f64::NAN,
            Self::PosInf => f64::INFINITY,
            Self::NegInf => f64::NEG_INFINITY,
            Self::Denormal(k) => f64::from_bits(1) * f64::from(k),
            Self::Huge(negative) => {
                if negative {
                    -1e300
                } else {
                    1e300
                }
            }
            Self::Zero => 0.0,
            Self::NegZero => -0.0,
        }
    }
}

/// Panics if any call so far panicked inside the FMU: a caught panic returns `fmi2Fatal`
/// and logs "internal error (panic: …)"; both are findings, not an accepted outcome.
pub fn assert_no_panic(log: &Log, what: &str) {
    for entry in log.entries() {
        assert!(
            entry.status != fmi2Fatal && !entry.message.contains("panic"),
            "{what}: a panic was caught at the boundary: {entry:?}"
        );
    }
}

/// Panics on `fmi2Fatal` or a status outside the enumeration.
pub fn assert_status(status: fmi2Status, what: &str) {
    assert!(
        (0..fmi2Fatal).contains(&status),
        "{what} returned status {status}"
    );
}

/// The fuzzer's bytes as a `T`, if they make one (too few bytes make none: not a finding).
pub fn decode<'a, T: Arbitrary<'a>>(data: &'a [u8]) -> Option<T> {
    T::arbitrary_take_rest(Unstructured::new(data)).ok()
}

/// The arguments of an `fmi2SetupExperiment` call.
#[derive(Debug, Clone, Copy)]
pub struct Experiment {
    pub tolerance: Option<f64>,
    pub start: f64,
    pub stop: Option<f64>,
}

impl Experiment {
    pub fn new(tolerance: Option<Real>, start: Real, stop: Option<Real>) -> Self {
        Self {
            tolerance: tolerance.map(Real::value),
            start: start.value(),
            stop: stop.map(Real::value),
        }
    }

    /// Whether the standard's rules allow these values: a positive finite tolerance, a
    /// finite start, a finite stop not before the start.
    pub fn valid(&self) -> bool {
        self.tolerance.is_none_or(|t| t.is_finite() && t > 0.0)
            && self.start.is_finite()
            && self.stop.is_none_or(|s| s.is_finite() && s >= self.start)
    }

    /// `fmi2SetupExperiment` on `fmu` with these values.
    pub fn call(&self, fmu: &Fmu) -> fmi2Status {
        // SAFETY: an `Fmu` owns a live instance.
        unsafe {
            fmi2SetupExperiment(
                fmu.c,
                self.tolerance.is_some().into(),
                self.tolerance.unwrap_or(0.0),
                self.start,
                self.stop.is_some().into(),
                self.stop.unwrap_or(0.0),
            )
        }
    }
}

/// XORs `mask` into byte `at % len` of `bytes`; whether that changed them.
pub fn flip_byte(bytes: &mut [u8], flip: Option<(u16, u8)>) -> bool {
    match flip {
        Some((at, mask)) if mask != 0 && !bytes.is_empty() => {
            let at = usize::from(at) % bytes.len();
            bytes[at] ^= mask;
            true
        }
        _ => false,
    }
}

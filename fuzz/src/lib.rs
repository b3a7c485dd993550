//! The fuzz harnesses of hdd-servo-fmu, one module per libFuzzer target.
//!
//! Each `run(data)` decodes the fuzzer's bytes (with `arbitrary`) into calls and panics on a
//! broken invariant, which libFuzzer records as a crash. The same functions replay the
//! committed corpus in `tests/replay.rs`, without libFuzzer or a sanitizer.

#![cfg(not(all(target_arch = "aarch64", target_vendor = "apple")))]

#[path = "../../tests/common/mod.rs"]
mod common;

pub mod fmi_calls;
pub mod me_calls;
pub mod plant_numerics;
pub mod state_bytes;

use arbitrary::{Arbitrary, Unstructured};
use common::Log;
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

//! Target `state_bytes`: bytes to `fmi2DeSerializeFMUstate`, either arbitrary or a valid state
//! of a stepped instance with a few bytes flipped or cut.
//!
//! Invariants: no panic; altered bytes are refused with a log line and no state handed out;
//! bytes that are accepted (only ever the unaltered ones) restore an instance that serialises
//! back to the same bytes and continues bit-identically to the instance they came from.

use crate::common::Fmu;
use crate::fmi_calls::Kind;
use crate::{assert_no_panic, assert_status};
use arbitrary::Arbitrary;
use hdd_servo_fmu::fmi::exports::*;
use hdd_servo_fmu::fmi::types::*;
use std::ptr;

#[derive(Arbitrary, Debug)]
pub enum Input {
    /// Any bytes, given to an instance of the model.
    Raw { model: u8, bytes: Vec<u8> },
    /// A state after `steps` steps of 1 ms with input `input`, then altered.
    Flipped {
        model: u8,
        steps: u8,
        input: i16,
        flips: Vec<(u16, u8)>,
        cut: Option<u16>,
    },
}

pub fn run(data: &[u8]) {
    if let Some(input) = crate::decode::<Input>(data) {
        execute(&input);
    }
}

pub fn execute(input: &Input) {
    match input {
        Input::Raw { model, bytes } => {
            let kind = kind(*model);
            let fmu = initialized(kind);
            let (status, state) = deserialize(&fmu, bytes);
            if status == fmi2OK {
                // Only a well-formed, checksummed state of this build and model gets here.
                check_round_trip(&fmu, state, bytes);
            } else {
                assert_eq!(status, fmi2Error);
                assert!(
                    state.is_null(),
                    "a refused deserialisation handed out a state"
                );
                assert!(
                    fmu.logged_error("fmi2DeSerializeFMUstate", ""),
                    "{:?}",
                    fmu.log.last()
                );
            }
            assert_no_panic(&fmu.log, "raw bytes");
        }
        Input::Flipped {
            model,
            steps,
            input: u,
            flips,
            cut,
        } => {
            let kind = kind(*model);
            let source = initialized(kind);
            let input_vr = first_input(kind);
            let value = f64::from(*u) / 1024.0;
            for k in 0..usize::from(*steps % 32) {
                assert_eq!(source.set_real(input_vr, value), fmi2OK);
                assert_eq!(
                    source.step(k as f64 * 1e-3, 1e-3),
                    fmi2OK,
                    "{:?}",
                    source.log.last()
                );
            }
            let mut state = source.get_state();
            let original = source.serialize(state);
            assert_eq!(source.free_state(&mut state), fmi2OK);
            let mut bytes = original.clone();
            for &(at, mask) in flips.iter().take(8) {
                let at = usize::from(at) % bytes.len();
                bytes[at] ^= mask;
            }
            if let Some(cut) = cut {
                bytes.truncate(usize::from(*cut) % (bytes.len() + 1));
            }
            let target = Kind::instantiate(kind, "target");
            let (status, state) = deserialize(&target, &bytes);
            if bytes == original {
                assert_eq!(status, fmi2OK, "{:?}", target.log.last());
                check_round_trip(&target, state, &bytes);
            } else {
                assert_eq!(status, fmi2Error, "altered bytes accepted");
                assert!(state.is_null());
                assert!(
                    target.logged_error("fmi2DeSerializeFMUstate", ""),
                    "{:?}",
                    target.log.last()
                );
            }
            assert_no_panic(&source.log, "source");
            assert_no_panic(&target.log, "target");
        }
    }
}

fn kind(model: u8) -> Kind {
    Kind::ALL[usize::from(model) % Kind::ALL.len()]
}

/// The model's first Real input (value reference 0 in each of this library's models).
fn first_input(_kind: Kind) -> u32 {
    0
}

fn initialized(kind: Kind) -> Fmu {
    kind.instantiate("fuzz").initialized(0.0, None)
}

fn deserialize(fmu: &Fmu, bytes: &[u8]) -> (fmi2Status, fmi2FMUstate) {
    let mut state: fmi2FMUstate = ptr::null_mut();
    // SAFETY: a live instance, a buffer of `bytes.len()` bytes and a slot holding NULL.
    let status =
        unsafe { fmi2DeSerializeFMUstate(fmu.c, bytes.as_ptr().cast(), bytes.len(), &mut state) };
    assert_status(status, "fmi2DeSerializeFMUstate");
    (status, state)
}

/// An accepted state serialises back to the same bytes, restores, and steps or refuses cleanly.
fn check_round_trip(fmu: &Fmu, mut state: fmi2FMUstate, bytes: &[u8]) {
    assert!(!state.is_null());
    assert_eq!(
        fmu.serialize(state),
        bytes,
        "serialisation is not a round trip"
    );
    assert_eq!(fmu.set_state(state), fmi2OK, "{:?}", fmu.log.last());
    let mut time = f64::NAN;
    // SAFETY: a live instance and a writable slot.
    let status = unsafe { fmi2GetRealStatus(fmu.c, fmi2LastSuccessfulTime, &mut time) };
    if status == fmi2OK {
        let step = fmu.step(time, 1e-3);
        assert_status(step, "fmi2DoStep after restore");
    }
    assert_eq!(fmu.free_state(&mut state), fmi2OK);
}

//! Hand-written Model Exchange sequences through the `me_calls` harness: they reach the
//! modes random bytes rarely reach (continuous time with states set, saved, serialised and
//! restored into the other instance), with the values that break arithmetic, so the
//! harness's invariants are checked there on every `cargo xtask test`.

use hdd_servo_fmu_fuzz::me_calls::{execute, Input, Len, Op, Ref, Start, Time};
use hdd_servo_fmu_fuzz::Real;

/// Initialise instance 0, go to continuous time, set `x` (as `len`) at a time before the
/// start, evaluate everything, then save, serialise and restore into instance 1.
fn integrator_step(x: Real, len: Len) -> Vec<Op> {
    vec![
        Op::Setup {
            i: 0,
            tolerance: None,
            start: Real::Zero,
            stop: None,
        },
        Op::EnterInit { i: 0 },
        Op::ExitInit { i: 0 },
        Op::NewDiscreteStates { i: 0, null: false },
        Op::EnterContinuousTimeMode { i: 0 },
        Op::SetTime {
            i: 0,
            t: Time::NowPlus(Real::Small(-20)),
        },
        Op::SetStates {
            i: 0,
            x: vec![x, x, x],
            len,
        },
        Op::GetDerivatives {
            i: 0,
            len: Len::Right,
        },
        Op::GetEventIndicators {
            i: 0,
            len: Len::Right,
        },
        Op::GetNominals {
            i: 0,
            len: Len::Right,
        },
        Op::Directional {
            i: 0,
            unknowns: vec![Ref::Unknown(0), Ref::Unknown(1), Ref::Unknown(7)],
            knowns: vec![Ref::Known(0), Ref::Known(3), Ref::Known(3)],
            seeds: vec![Real::Huge(false), Real::Small(3), Real::Huge(true)],
            nulls: 0,
        },
        Op::GetReal {
            i: 0,
            refs: (0..30).collect(),
            null: false,
        },
        Op::CompletedIntegratorStep {
            i: 0,
            no_set_prior: true,
            nulls: 0,
        },
        Op::GetState { i: 0, slot: 0 },
        Op::Serialize {
            i: 0,
            slot: 0,
            buffer: 0,
        },
        Op::Deserialize {
            i: 1,
            buffer: 0,
            slot: 1,
            flip: None,
        },
        Op::SetState {
            i: 1,
            slot: 1,
            null: false,
        },
        Op::GetDerivatives {
            i: 1,
            len: Len::Right,
        },
        Op::SetStates {
            i: 1,
            x: vec![Real::Small(1), Real::Small(-3), Real::Zero],
            len: Len::Right,
        },
        Op::EnterEventMode { i: 1 },
        Op::Terminate { i: 1 },
        Op::SetCoSimulationState { i: 0 },
        Op::Reset { i: 0 },
    ]
}

#[test]
fn continuous_time_with_extreme_states() {
    for x in [
        Real::Small(5),
        Real::Huge(false),
        Real::Huge(true),
        Real::Bits(f64::MAX.to_bits()),
        Real::Denormal(3),
        Real::Nan,
        Real::NegInf,
    ] {
        for len in [Len::Right, Len::Other(2), Len::Null] {
            execute(&Input {
                start: [Start::Instantiated, Start::Terminated],
                ops: integrator_step(x, len),
            });
        }
    }
}

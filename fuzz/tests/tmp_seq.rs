use hdd_servo_fmu_fuzz::me_calls::*;
use hdd_servo_fmu_fuzz::Real;
#[test]
fn deep() {
    for x in [
        Real::Huge(false),
        Real::Huge(true),
        Real::Bits(0x7fefffffffffffff),
        Real::Denormal(3),
        Real::Nan,
    ] {
        for len in [Len::Right, Len::Other(2), Len::Null] {
            let ops = vec![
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
                Op::Directional {
                    i: 0,
                    unknowns: vec![Ref::Unknown(0), Ref::Unknown(1), Ref::Unknown(7)],
                    knowns: vec![Ref::Known(0), Ref::Known(3)],
                    seeds: vec![Real::Huge(false), Real::Small(3)],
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
                Op::EnterEventMode { i: 1 },
                Op::Terminate { i: 1 },
                Op::SetCoSimulationState { i: 0 },
            ];
            let r = std::panic::catch_unwind(|| execute(&Input { ops }));
            eprintln!("{x:?} {len:?}: {}", if r.is_ok() { "ok" } else { "FAIL" });
        }
    }
}

//! Hand-written FMI 3.0 sequences through the `fmi3_calls` harness: each entry driven into
//! the modes random bytes rarely reach (Step Mode past a tick, Continuous-Time Mode with
//! states set), with the values that break arithmetic and calls the state forbids, so that
//! the harness's invariants are checked there on every `cargo xtask test`.

use hdd_servo_fmu_fuzz::fmi3_calls::{execute, Arrays, Entry, Input, Op, Shadow, Slot};
use hdd_servo_fmu_fuzz::fmi_calls::Ref;
use hdd_servo_fmu_fuzz::Real;

fn init() -> Vec<Op> {
    vec![
        Op::EnterInit {
            tolerance: None,
            start: Real::Zero,
            stop: None,
        },
        Op::ExitInit,
    ]
}

/// A step of 1e-4 from the instance's time (the sampling period; `Small(n)` is n/256).
fn step() -> Op {
    Op::DoStep {
        h: Real::Bits(1e-4f64.to_bits()),
        now: true,
    }
}

fn bad_values() -> Op {
    Op::SetFloat64 {
        refs: vec![Ref::Known(0), Ref::Known(1), Ref::Raw(987_654)],
        values: vec![Real::Nan, Real::PosInf, Real::Denormal(3)],
        arrays: Arrays::Valid,
    }
}

fn run(entry: Entry, event_mode_used: bool, ops: Vec<Op>) -> Vec<Shadow> {
    execute(&Input {
        entry,
        event_mode_used,
        early_return_allowed: false,
        ops,
    })
}

#[test]
fn plain_co_simulation_steps_refuses_and_terminates_on_error() {
    for entry in [Entry::Plant, Entry::Adaptive, Entry::Pid, Entry::Loop] {
        let mut ops = vec![
            step(),
            Op::SetClock {
                active: true,
                raw: None,
            },
        ];
        ops.extend(init());
        ops.extend([
            step(),
            Op::GetOutputs,
            step(),
            Op::EnterEventMode,
            Op::Reset,
        ]);
        ops.extend(init());
        ops.extend([step(), bad_values(), step(), Op::Reset, Op::Adjoint]);
        let visited = run(entry, false, ops);
        assert!(visited.contains(&Shadow::Step), "{entry:?}: {visited:?}");
        assert!(
            visited.contains(&Shadow::Terminated),
            "{entry:?}: {visited:?}"
        );
        assert_eq!(visited.last(), Some(&Shadow::Terminated), "{entry:?}");
    }
}

#[test]
fn clocked_co_simulation_ticks_and_refuses_a_step_past_the_tick() {
    for entry in [Entry::AdaptiveClocked, Entry::PidClocked] {
        // Without Event Mode the instantiation is refused (the harness checks it).
        assert!(run(entry, false, vec![Op::ExitInit]).is_empty());
        let mut ops = init();
        ops.extend([
            Op::GetClock,
            Op::SetClock {
                active: true,
                raw: None,
            },
            Op::GetOutputs,
            Op::Update,
            Op::EnterStepMode,
            step(),
            Op::SetClock {
                active: true,
                raw: None,
            },
            Op::EnterEventMode,
            Op::SetClock {
                active: true,
                raw: None,
            },
            Op::Update,
            Op::EnterStepMode,
            // From the tick, a step of 2e-4 passes the next one: refused.
            Op::DoStep {
                h: Real::Bits(2e-4f64.to_bits()),
                now: true,
            },
            step(),
        ]);
        let visited = run(entry, true, ops);
        for state in [Shadow::Event, Shadow::Step, Shadow::Terminated] {
            assert!(visited.contains(&state), "{entry:?}: {visited:?}");
        }
    }
}

/// FMI 3.0.2 §4.2: a clocked FMU refuses a get after a set in Step Mode with no step
/// between (the shadow requires the refusal, and Terminated after it); with a step between, or
/// in Event Mode, it answers.
#[test]
fn a_clocked_fmu_refuses_a_get_after_a_set_in_step_mode() {
    let set = || Op::SetFloat64 {
        refs: vec![Ref::Known(0)],
        values: vec![Real::Small(3)],
        arrays: Arrays::Valid,
    };
    let tick = || {
        [
            Op::SetClock {
                active: true,
                raw: None,
            },
            Op::Update,
            Op::EnterStepMode,
        ]
    };
    for entry in [Entry::AdaptiveClocked, Entry::PidClocked] {
        let mut ops = init();
        ops.push(set());
        ops.push(get_known());
        ops.extend(tick());
        ops.extend([set(), step(), get_known(), set(), get_known(), step()]);
        let visited = run(entry, true, ops);
        // Step Mode from `EnterStepMode` to the second set; the get after it terminates.
        let steps = visited.iter().filter(|s| **s == Shadow::Step).count();
        assert_eq!(steps, 5, "{entry:?}: {visited:?}");
        assert_eq!(visited.last(), Some(&Shadow::Terminated), "{entry:?}");
    }
}

#[test]
fn model_exchange_integrates_with_bad_states_and_configuration_is_refused() {
    let mut ops = vec![Op::EnterConfiguration, Op::Reset, Op::GetDerivatives];
    ops.extend(init());
    ops.extend([
        Op::Update,
        Op::EnterContinuousTime,
        Op::SetTime { t: Real::Small(1) },
        Op::SetStates {
            x: vec![Real::Small(3), Real::Zero, Real::Denormal(1)],
            short: false,
        },
        Op::GetDerivatives,
        Op::CompletedIntegratorStep,
        Op::GetOutputs,
        Op::EnterEventMode,
        Op::EnterContinuousTime,
        Op::SetStates {
            x: vec![Real::Nan, Real::Huge(true), Real::NegInf],
            short: false,
        },
        Op::GetDerivatives,
        Op::DoStep {
            h: Real::Small(1),
            now: true,
        },
    ]);
    let visited = run(Entry::PlantModelExchange, false, ops);
    for state in [Shadow::Event, Shadow::ContinuousTime, Shadow::Terminated] {
        assert!(visited.contains(&state), "{visited:?}");
    }
}

#[test]
fn structural_parameter_is_set_in_configuration_mode_only() {
    let mut ops = vec![
        Op::SetUInt64 {
            r: Ref::Known(0),
            value: 7,
        },
        Op::Reset,
        Op::EnterConfiguration,
        Op::SetUInt64 {
            r: Ref::Known(0),
            value: 7,
        },
        Op::GetUInt64 { r: Ref::Raw(23) },
        Op::ExitConfiguration,
    ];
    ops.extend(init());
    ops.extend([
        step(),
        Op::GetFloat64 {
            refs: vec![Ref::Raw(36)],
            arrays: Arrays::Short,
        },
        Op::GetOutputs,
    ]);
    let visited = run(Entry::Adaptive, false, ops);
    for state in [Shadow::Configuration, Shadow::Initialization, Shadow::Step] {
        assert!(visited.contains(&state), "{visited:?}");
    }
}

/// A get of known Float64 variables (all of them, and the first few twice).
fn get_known() -> Op {
    Op::GetKnown {
        picks: (0..40).chain(0..3).collect(),
    }
}

fn fmu_state_round_trip(slot: Slot) -> Vec<Op> {
    vec![
        Op::GetFmuState { slot },
        Op::GetFmuState { slot },
        Op::SerializeFmuState { slot, short: false },
        Op::DeserializeFmuState {
            slot: Slot::C,
            keep: None,
            flip: None,
        },
        Op::SetFmuState { slot: Slot::C },
        get_known(),
    ]
}

#[test]
fn fmu_states_are_taken_and_restored_in_every_mode_and_gets_answer() {
    for (entry, event_mode_used) in [
        (Entry::Plant, false),
        (Entry::Adaptive, false),
        (Entry::Pid, false),
        (Entry::Loop, false),
        (Entry::AdaptiveClocked, true),
        (Entry::PidClocked, true),
    ] {
        let mut ops = vec![get_known(), Op::GetFmuState { slot: Slot::A }];
        ops.push(Op::EnterInit {
            tolerance: None,
            start: Real::Zero,
            stop: None,
        });
        ops.extend(fmu_state_round_trip(Slot::B));
        ops.push(Op::ExitInit);
        if event_mode_used {
            ops.extend([
                Op::SetClock {
                    active: true,
                    raw: None,
                },
                get_known(),
                Op::GetFmuState { slot: Slot::B },
                Op::Update,
                Op::EnterStepMode,
            ]);
        } else {
            ops.push(Op::GetFmuState { slot: Slot::B });
        }
        ops.extend([step(), get_known()]);
        // A set then a get without a step between: answered by a plain FMU (the project's
        // decision); a clocked one refuses it (FMI 3.0.2 §4.2:
        // `a_clocked_fmu_refuses_a_get_after_a_set_in_step_mode`).
        if !event_mode_used {
            ops.extend([
                Op::SetFloat64 {
                    refs: vec![Ref::Known(0)],
                    values: vec![Real::Small(3)],
                    arrays: Arrays::Valid,
                },
                get_known(),
            ]);
        }
        ops.extend(fmu_state_round_trip(Slot::A));
        ops.extend([
            // Back to the state taken after initialisation, and stepping on from there.
            Op::SetFmuState { slot: Slot::B },
            get_known(),
            // Refused: a buffer one byte short, a truncated copy (each leaves Terminated).
            Op::SerializeFmuState {
                slot: Slot::B,
                short: true,
            },
            get_known(),
            Op::SetFmuState { slot: Slot::A },
            Op::DeserializeFmuState {
                slot: Slot::A,
                keep: Some(7),
                flip: None,
            },
            Op::DeserializeFmuState {
                slot: Slot::A,
                keep: None,
                flip: Some((100, 0x5a)),
            },
            Op::FreeFmuState { slot: Slot::C },
            Op::FreeFmuState { slot: Slot::C },
            // Setting an empty slot (NULL) is refused; a held state restores from Terminated.
            Op::SetFmuState { slot: Slot::C },
            Op::SetFmuState { slot: Slot::B },
            step(),
            Op::Terminate,
            get_known(),
            Op::GetFmuState { slot: Slot::C },
            Op::SetFmuState { slot: Slot::C },
            get_known(),
        ]);
        let visited = run(entry, event_mode_used, ops);
        for state in [Shadow::Initialization, Shadow::Step, Shadow::Terminated] {
            assert!(visited.contains(&state), "{entry:?}: {visited:?}");
        }
        // The first restore of the state taken in Instantiated returns there.
        assert!(
            visited
                .windows(2)
                .any(|w| w == [Shadow::Terminated, Shadow::Step]),
            "{entry:?}: a state set in Terminated did not return to Step Mode: {visited:?}"
        );
    }
}

#[test]
fn model_exchange_states_restore_continuous_time_mode() {
    let mut ops = init();
    ops.extend([
        Op::Update,
        Op::EnterContinuousTime,
        Op::SetTime { t: Real::Small(1) },
        get_known(),
        Op::GetFmuState { slot: Slot::A },
        Op::SerializeFmuState {
            slot: Slot::A,
            short: false,
        },
        Op::EnterEventMode,
        Op::DeserializeFmuState {
            slot: Slot::B,
            keep: None,
            flip: None,
        },
        Op::SetFmuState { slot: Slot::B },
        Op::GetDerivatives,
        Op::CompletedIntegratorStep,
        Op::Terminate,
        get_known(),
        Op::SetFmuState { slot: Slot::A },
        Op::GetDerivatives,
    ]);
    let visited = run(Entry::PlantModelExchange, false, ops);
    use Shadow::{ContinuousTime as Ct, Event, Initialization, Terminated};
    assert_eq!(
        visited,
        [
            Initialization,
            Event,
            Event,
            Ct,
            Ct,
            Ct,
            Ct,
            Ct,
            Event,
            Event,
            // The state taken in Continuous-Time Mode brings the instance back there.
            Ct,
            Ct,
            Ct,
            Terminated,
            Terminated,
            Ct,
            Ct,
        ]
    );
}

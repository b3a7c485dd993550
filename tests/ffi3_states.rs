//! The FMI 3.0 state machine through the exports: in each state an instance can be in, every
//! call the standard's tables (FMI 3.0.2 §2.3, §3.2, §4.2) do not allow there is refused with
//! `fmi3Error` and a line naming the call and the state, and the instance is then Terminated.

mod ffi3_common;

use ffi3_common::{Flags, Fmu3};
use hdd_servo_fmu::fmi::model::clocked_instantiation_token;
use hdd_servo_fmu::fmi3::exports::*;
use hdd_servo_fmu::fmi3::types::*;
use hdd_servo_fmu::models::adaptive::AdaptiveFmu;
use hdd_servo_fmu::models::pid::PidFmu;
use hdd_servo_fmu::models::plant::PlantFmu;
use std::ptr;

/// A call with arguments that are fine in a state that allows it.
type Call = (&'static str, fn(&Fmu3) -> fmi3Status);

const CALLS: &[Call] = &[
    ("fmi3DoStep", |c| c.step(0.0, 1e-4).0),
    ("fmi3EnterInitializationMode", |c| c.enter_init(0.0)),
    ("fmi3ExitInitializationMode", |c| c.exit_init()),
    // SAFETY (each of these): a live instance, and valid or empty arrays.
    ("fmi3EnterStepMode", |c| unsafe {
        fmi3EnterStepMode(c.instance)
    }),
    ("fmi3EnterEventMode", |c| unsafe {
        fmi3EnterEventMode(c.instance)
    }),
    ("fmi3UpdateDiscreteStates", |c| c.update().0),
    ("fmi3Terminate", |c| c.terminate()),
    ("fmi3SetClock", |c| unsafe {
        fmi3SetClock(c.instance, ptr::null(), 0, ptr::null())
    }),
    ("fmi3EnterConfigurationMode", |c| unsafe {
        fmi3EnterConfigurationMode(c.instance)
    }),
    ("fmi3ExitConfigurationMode", |c| unsafe {
        fmi3ExitConfigurationMode(c.instance)
    }),
    ("fmi3SetUInt64", |c| c.set_u64(&[], &[])),
    ("fmi3SetFloat64", |c| c.set_f64(&[], &[])),
    ("fmi3EnterContinuousTimeMode", |c| unsafe {
        fmi3EnterContinuousTimeMode(c.instance)
    }),
    ("fmi3SetTime", |c| unsafe { fmi3SetTime(c.instance, 0.0) }),
    ("fmi3CompletedIntegratorStep", |c| {
        let (mut event, mut terminate) = (0, 0);
        unsafe { fmi3CompletedIntegratorStep(c.instance, 1, &mut event, &mut terminate) }
    }),
];

/// One state, how to reach it, and the calls the standard refuses there.
struct Row {
    state: &'static str,
    reach: fn() -> Fmu3,
    refused: &'static [&'static str],
}

fn clocked_pid() -> Fmu3 {
    let flags = Flags {
        event_mode_used: true,
        ..Flags::PLAIN
    };
    Fmu3::co_simulation(&clocked_instantiation_token::<PidFmu>(), flags).expect("clocked")
}

const ROWS: &[Row] = &[
    Row {
        state: "Instantiated",
        reach: Fmu3::plain::<PidFmu>,
        refused: &[
            "fmi3DoStep",
            "fmi3ExitInitializationMode",
            "fmi3EnterStepMode",
            "fmi3EnterEventMode",
            "fmi3UpdateDiscreteStates",
            "fmi3Terminate",
            "fmi3SetClock",
            "fmi3ExitConfigurationMode",
            "fmi3SetUInt64",
            "fmi3EnterContinuousTimeMode",
            "fmi3SetTime",
            "fmi3CompletedIntegratorStep",
        ],
    },
    Row {
        state: "ConfigurationMode",
        reach: || {
            let c = Fmu3::plain::<AdaptiveFmu>();
            // SAFETY: a live instance.
            assert_eq!(unsafe { fmi3EnterConfigurationMode(c.instance) }, fmi3OK);
            c
        },
        refused: &[
            "fmi3DoStep",
            "fmi3EnterInitializationMode",
            "fmi3ExitInitializationMode",
            "fmi3EnterStepMode",
            "fmi3EnterEventMode",
            "fmi3UpdateDiscreteStates",
            "fmi3Terminate",
            "fmi3SetClock",
            "fmi3EnterConfigurationMode",
            "fmi3SetFloat64",
            "fmi3EnterContinuousTimeMode",
            "fmi3SetTime",
            "fmi3CompletedIntegratorStep",
        ],
    },
    Row {
        state: "InitializationMode",
        reach: || {
            let c = Fmu3::plain::<PidFmu>();
            assert_eq!(c.enter_init(0.0), fmi3OK);
            c
        },
        refused: &[
            "fmi3DoStep",
            "fmi3EnterInitializationMode",
            "fmi3EnterStepMode",
            "fmi3EnterEventMode",
            "fmi3UpdateDiscreteStates",
            "fmi3Terminate",
            "fmi3EnterConfigurationMode",
            "fmi3ExitConfigurationMode",
            "fmi3SetUInt64",
            "fmi3EnterContinuousTimeMode",
            "fmi3SetTime",
            "fmi3CompletedIntegratorStep",
            "fmi3SetClock",
        ],
    },
    Row {
        state: "StepComplete",
        reach: || Fmu3::plain::<PidFmu>().initialized(0.0),
        refused: &[
            "fmi3EnterInitializationMode",
            "fmi3ExitInitializationMode",
            "fmi3EnterStepMode",
            "fmi3UpdateDiscreteStates",
            "fmi3SetClock",
            "fmi3EnterConfigurationMode",
            "fmi3ExitConfigurationMode",
            "fmi3SetUInt64",
            "fmi3EnterContinuousTimeMode",
            "fmi3SetTime",
            "fmi3CompletedIntegratorStep",
        ],
    },
    Row {
        state: "EventMode",
        reach: || clocked_pid().initialized(0.0),
        refused: &[
            "fmi3DoStep",
            "fmi3EnterInitializationMode",
            "fmi3ExitInitializationMode",
            "fmi3EnterEventMode",
            "fmi3EnterConfigurationMode",
            "fmi3SetUInt64",
            "fmi3EnterContinuousTimeMode",
            "fmi3SetTime",
            "fmi3CompletedIntegratorStep",
            "fmi3ExitConfigurationMode",
        ],
    },
    Row {
        state: "Terminated",
        reach: || {
            let c = Fmu3::plain::<PidFmu>().initialized(0.0);
            assert_eq!(c.terminate(), fmi3OK);
            c
        },
        refused: &[
            "fmi3DoStep",
            "fmi3EnterInitializationMode",
            "fmi3ExitInitializationMode",
            "fmi3EnterStepMode",
            "fmi3EnterEventMode",
            "fmi3UpdateDiscreteStates",
            "fmi3Terminate",
            "fmi3SetClock",
            "fmi3EnterConfigurationMode",
            "fmi3SetFloat64",
            "fmi3EnterContinuousTimeMode",
            "fmi3SetTime",
            "fmi3CompletedIntegratorStep",
            "fmi3SetUInt64",
            "fmi3ExitConfigurationMode",
        ],
    },
    Row {
        state: "ContinuousTimeMode",
        reach: || {
            let c = Fmu3::model_exchange::<PlantFmu>()
                .expect("ME")
                .initialized(0.0);
            // SAFETY: a live instance.
            assert_eq!(unsafe { fmi3EnterContinuousTimeMode(c.instance) }, fmi3OK);
            c
        },
        refused: &[
            "fmi3DoStep",
            "fmi3EnterInitializationMode",
            "fmi3ExitInitializationMode",
            "fmi3EnterStepMode",
            "fmi3UpdateDiscreteStates",
            "fmi3SetClock",
            "fmi3EnterConfigurationMode",
            "fmi3SetUInt64",
            "fmi3EnterContinuousTimeMode",
            "fmi3ExitConfigurationMode",
        ],
    },
];

#[test]
fn every_call_a_state_does_not_allow_is_refused_and_terminates() {
    let mut refusals = 0;
    for row in ROWS {
        for &name in row.refused {
            let (_, call) = CALLS
                .iter()
                .find(|(n, _)| *n == name)
                .unwrap_or_else(|| panic!("{name} in CALLS"));
            let c = (row.reach)();
            assert_eq!(call(&c), fmi3Error, "{name} in {}", row.state);
            let needle = format!("illegal call sequence (state {})", row.state);
            assert!(
                c.log.has_error(name, &needle),
                "{name} in {}: {:?}",
                row.state,
                c.log.entries()
            );
            // Terminated now (FMI 3.0.2 §2.3.1): a step is refused there too.
            assert_eq!(c.step(0.0, 1e-4).0, fmi3Error);
            assert!(c.log.has_error("fmi3DoStep", "(state Terminated)"));
            refusals += 1;
        }
    }
    assert!(refusals > 60, "{refusals}");
}

/// The calls a state allows (of those above) are not refused for the state: each returns
/// `fmi3OK` or is refused by its body with another reason.
#[test]
fn the_calls_a_state_allows_pass_the_state_check() {
    for row in ROWS {
        for (name, call) in CALLS.iter().filter(|(n, _)| !row.refused.contains(n)) {
            let c = (row.reach)();
            let status = call(&c);
            assert!(
                c.log.matching("illegal call sequence").is_empty(),
                "{name} in {}: {status} {:?}",
                row.state,
                c.log.entries()
            );
        }
    }
}

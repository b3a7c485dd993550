//! The clocked FMI 3.0 controllers through the exported `fmi3…` functions, driven in Event
//! Mode as FMI 3.0.2 §4.2 and §2.3.5 describe: at each tick the importer enters Event Mode,
//! activates the clock, sets `x`, `v`, reads `u`, calls `fmi3UpdateDiscreteStates` and
//! returns to Step Mode.

mod common;
mod ffi3_common;

use common::vr_named as vr;
use ffi3_common::{plain_loop, Flags, Fmu3};
use hdd_servo_fmu::fmi::model::{clocked_instantiation_token, Clocked};
use hdd_servo_fmu::fmi3::exports::*;
use hdd_servo_fmu::fmi3::types::*;
use hdd_servo_fmu::models::adaptive::AdaptiveFmu;
use hdd_servo_fmu::models::pid::PidFmu;
use hdd_servo_fmu::models::plant::PlantFmu;

const EVENT_MODE: Flags = Flags {
    logging_on: false,
    event_mode_used: true,
    early_return_allowed: false,
};

fn clocked<C: Clocked>(flags: Flags) -> Fmu3 {
    Fmu3::co_simulation(&clocked_instantiation_token::<C>(), flags)
        .unwrap_or_else(|log| panic!("instantiated: {:?}", log.entries()))
}

fn set_clock(c: &Fmu3, clock: u32, active: bool) -> fmi3Status {
    // SAFETY: a live instance and one-element arrays.
    unsafe { fmi3SetClock(c.instance, [clock].as_ptr(), 1, [u8::from(active)].as_ptr()) }
}

fn enter_event_mode(c: &Fmu3) -> fmi3Status {
    // SAFETY: a live instance.
    unsafe { fmi3EnterEventMode(c.instance) }
}

fn enter_step_mode(c: &Fmu3) -> fmi3Status {
    // SAFETY: a live instance.
    unsafe { fmi3EnterStepMode(c.instance) }
}

/// The Event Mode master: the plant (plain 3.0) and the clocked controller `C`, the
/// controller's `u` at each tick as bits.
fn event_mode_loop<C: Clocked>(steps: usize, h: f64) -> Vec<u64> {
    let plant = Fmu3::plain::<PlantFmu>().initialized(0.0);
    let controller = clocked::<C>(EVENT_MODE).initialized(0.0);
    let clock = C::CLOCK.value_reference;
    let (px, pv, pu) = (
        vr::<PlantFmu>("x"),
        vr::<PlantFmu>("v"),
        vr::<PlantFmu>("u"),
    );
    let (cx, cv, cu) = (vr::<C>("x"), vr::<C>("v"), vr::<C>("u"));
    // The rows declared discrete (not clocked): they change in Event Mode only.
    let discrete: Vec<u32> = C::DISCRETE_VARIABLES
        .iter()
        .copied()
        .filter(|d| C::variables().iter().any(|v| v.value_reference == *d))
        .collect();
    let bits = |values: Vec<f64>| values.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    let read_discrete = || match discrete.len() {
        0 => Vec::new(),
        n => bits(controller.get_f64(&discrete, n).1),
    };
    let first_discrete = read_discrete();
    let mut trace = Vec::with_capacity(steps);
    for k in 0..steps {
        let t = k as f64 * h;
        // In Event Mode at the tick (after initialisation, or entered below).
        let (_, y) = plant.get_f64(&[px, pv], 2);
        assert_eq!(set_clock(&controller, clock, true), fmi3OK, "tick {k}");
        assert_eq!(controller.set_f64(&[cx, cv], &y), fmi3OK);
        let (status, u) = controller.get_f64(&[cu], 1);
        assert_eq!(status, fmi3OK);
        let (status, next) = controller.update();
        assert_eq!(status, fmi3OK);
        let next = next.expect("the next tick is a time event");
        assert!((next - (t + h)).abs() < 1e-12, "next tick {next} after {t}");
        assert_eq!(enter_step_mode(&controller), fmi3OK);
        // Whatever order the FMUs are stepped in: the plant first here.
        assert_eq!(plant.set_f64(&[pu], &u), fmi3OK);
        assert_eq!(plant.step(t, h).0, fmi3OK);
        let before_step = read_discrete();
        assert_eq!(controller.step(t, h), (fmi3OK, false, t + h));
        // The clocked output holds in Step Mode, and so do the discrete ones.
        assert_eq!(controller.get_f64(&[cu], 1).1[0].to_bits(), u[0].to_bits());
        assert_eq!(
            read_discrete(),
            before_step,
            "tick {k}: changed in Step Mode"
        );
        assert_eq!(enter_event_mode(&controller), fmi3OK);
        trace.push(u[0].to_bits());
    }
    // ... and the adaptation does move them at the ticks.
    assert!(discrete.is_empty() || read_discrete() != first_discrete);
    trace
}

/// Driven in Event Mode, the clocked controllers give the plain controller-first loop's `u`
/// at every tick, bit for bit, with the plant stepped first.
#[test]
fn the_clocked_controllers_in_event_mode_equal_the_controller_first_loop() {
    let h = AdaptiveFmu::CLOCK.interval;
    let adaptive = event_mode_loop::<AdaptiveFmu>(1000, h);
    assert!(adaptive.iter().any(|&u| f64::from_bits(u) != 0.0));
    assert_eq!(
        adaptive,
        controls(plain_loop::<AdaptiveFmu>(1000, h)),
        "adaptive"
    );
    let h = PidFmu::CLOCK.interval;
    let pid = event_mode_loop::<PidFmu>(1000, h);
    assert_eq!(pid, controls(plain_loop::<PidFmu>(1000, h)), "PID");
}

/// The `u` of a loop's trace.
fn controls(trace: Vec<(u64, u64)>) -> Vec<u64> {
    trace.into_iter().map(|(u, _)| u).collect()
}

#[test]
fn a_clocked_fmu_requires_event_mode() {
    let log = Fmu3::co_simulation(&clocked_instantiation_token::<PidFmu>(), Flags::PLAIN)
        .err()
        .expect("refused");
    assert!(
        log.has_error("fmi3InstantiateCoSimulation", "eventModeUsed = fmi3True"),
        "{:?}",
        log.entries()
    );
}

/// The interval and shift of the clock; a tick must not be skipped, nor the clock set off
/// its tick, nor deactivated.
#[test]
fn the_clock_ticks_exactly_at_its_ticks() {
    let c = clocked::<PidFmu>(EVENT_MODE).initialized(0.0);
    let clock = PidFmu::CLOCK.value_reference;
    let h = PidFmu::CLOCK.interval;
    let (mut interval, mut qualifier, mut shift) = ([0.0], [9], [9.0]);
    // SAFETY: a live instance and one-element arrays.
    unsafe {
        assert_eq!(
            fmi3GetIntervalDecimal(
                c.instance,
                [clock].as_ptr(),
                1,
                interval.as_mut_ptr(),
                qualifier.as_mut_ptr()
            ),
            fmi3OK
        );
        assert_eq!(
            fmi3GetShiftDecimal(c.instance, [clock].as_ptr(), 1, shift.as_mut_ptr()),
            fmi3OK
        );
    }
    assert_eq!(
        (interval, qualifier, shift),
        ([h], [fmi3IntervalUnchanged], [0.0])
    );
    // Step Mode without handling the tick at t = 0: refused.
    assert_eq!(c.update(), (fmi3OK, Some(0.0)));
    assert_eq!(enter_step_mode(&c), fmi3OK);
    assert_eq!(c.step(0.0, h).0, fmi3Error);
    assert!(
        c.log.has_error("fmi3DoStep", "has not been handled"),
        "{:?}",
        c.log.entries()
    );

    let c = clocked::<PidFmu>(EVENT_MODE).initialized(0.0);
    assert_eq!(set_clock(&c, clock, true), fmi3OK);
    let mut active = [0u8];
    // SAFETY: a live instance and one-element arrays.
    assert_eq!(
        unsafe { fmi3GetClock(c.instance, [clock].as_ptr(), 1, active.as_mut_ptr()) },
        fmi3OK
    );
    assert_eq!(active, [1]);
    assert_eq!(set_clock(&c, clock, false), fmi3Error);
    assert!(c.log.has_error("fmi3SetClock", "cannot be deactivated"));

    let c = clocked::<PidFmu>(EVENT_MODE).initialized(0.0);
    assert_eq!(set_clock(&c, clock, true), fmi3OK);
    assert_eq!(c.update(), (fmi3OK, Some(h)));
    assert_eq!(enter_step_mode(&c), fmi3OK);
    // Past the next tick without early return: refused.
    assert_eq!(c.step(0.0, 2.5 * h).0, fmi3Error);
    assert!(c.log.has_error("fmi3DoStep", "would pass the clock's tick"));

    let c = clocked::<PidFmu>(EVENT_MODE).initialized(0.0);
    assert_eq!(set_clock(&c, clock, true), fmi3OK);
    assert_eq!(c.update().0, fmi3OK);
    assert_eq!(enter_step_mode(&c), fmi3OK);
    assert_eq!(c.step(0.0, 0.5 * h), (fmi3OK, false, 0.5 * h));
    assert_eq!(enter_event_mode(&c), fmi3OK);
    // Off the tick.
    assert_eq!(set_clock(&c, clock, true), fmi3Error);
    assert!(c.log.has_error("fmi3SetClock", "its next tick is at"));

    // With early return allowed, a step past the tick stops there.
    let flags = Flags {
        early_return_allowed: true,
        ..EVENT_MODE
    };
    let c = clocked::<PidFmu>(flags).initialized(0.0);
    assert_eq!(set_clock(&c, clock, true), fmi3OK);
    assert_eq!(c.update().0, fmi3OK);
    assert_eq!(enter_step_mode(&c), fmi3OK);
    assert_eq!(c.step(0.0, 3.0 * h), (fmi3OK, true, h));
    assert_eq!(c.step(h, h).0, fmi3Error);
    assert!(c.log.has_error("fmi3DoStep", "has not been handled"));
}

/// A plain controller instantiated without Event Mode refuses `fmi3EnterEventMode`; a
/// clocked one restored from a state taken in Event Mode can still tick there.
#[test]
fn event_mode_and_states_of_the_clocked_fmu() {
    let c = Fmu3::plain::<PidFmu>().initialized(0.0);
    assert_eq!(enter_event_mode(&c), fmi3Error);
    assert!(c.log.has_error("fmi3EnterEventMode", "hasEventMode"));

    let c = clocked::<AdaptiveFmu>(EVENT_MODE).initialized(0.0);
    let clock = AdaptiveFmu::CLOCK.value_reference;
    let mut state: fmi3FMUState = std::ptr::null_mut();
    // SAFETY: a live instance and a writable slot.
    assert_eq!(unsafe { fmi3GetFMUState(c.instance, &mut state) }, fmi3OK);
    assert_eq!(set_clock(&c, clock, true), fmi3OK);
    assert_eq!(c.update().0, fmi3OK);
    // SAFETY: a live instance and the state it returned.
    unsafe {
        assert_eq!(fmi3SetFMUState(c.instance, state), fmi3OK);
        assert_eq!(fmi3FreeFMUState(c.instance, &mut state), fmi3OK);
    }
    assert_eq!(set_clock(&c, clock, true), fmi3OK, "{:?}", c.log.entries());
    assert_eq!(c.update().0, fmi3OK);
}

//! The clocked FMI 3.0 controllers through the exported `fmi3…` functions, driven in Event
//! Mode as FMI 3.0.2 §4.2 and §2.3.5 describe: at each tick the importer enters Event Mode,
//! activates the clock, sets `x`, `v`, reads `u`, calls `fmi3UpdateDiscreteStates` and
//! returns to Step Mode.

mod ffi3_common;

use ffi3_common::{
    clocked, enter_event_mode, enter_step_mode, event_mode_loop, plain_loop, set_clock, Flags,
    Fmu3, EVENT_MODE,
};
use hdd_servo_fmu::fmi::model::{clocked_instantiation_token, Clocked};
use hdd_servo_fmu::fmi3::exports::*;
use hdd_servo_fmu::fmi3::types::*;
use hdd_servo_fmu::models::adaptive::AdaptiveFmu;
use hdd_servo_fmu::models::pid::PidFmu;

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

/// FMI 3.0.2 §4.2: no get after a set in Step Mode without an `fmi3DoStep` between. The
/// clocked FMUs refuse it (the instance is then Terminated); Event Mode, a step between, or a
/// plain FMU (2.0's Set-then-Get) answer.
#[test]
fn a_clocked_fmu_refuses_a_get_after_a_set_in_step_mode() {
    fn x_v_u<C: Clocked>() -> [u32; 3] {
        let [_, _, _, x, v, u] = ffi3_common::loop_wiring::<C>();
        [x, v, u]
    }
    fn check<C: Clocked>() {
        let [x, v, u] = x_v_u::<C>();
        let h = C::CLOCK.interval;
        let into_step_mode = |c: &Fmu3| {
            assert_eq!(set_clock(c, C::CLOCK.value_reference, true), fmi3OK);
            assert_eq!(c.update().0, fmi3OK);
            assert_eq!(enter_step_mode(c), fmi3OK);
        };
        // Set, step, get: answered; set, get: refused.
        let c = clocked::<C>(EVENT_MODE).initialized(0.0);
        into_step_mode(&c);
        assert_eq!(c.set_f64(&[x, v], &[0.01, 0.0]), fmi3OK);
        assert_eq!(c.step(0.0, h).0, fmi3OK);
        assert_eq!(c.get_f64(&[u], 1).0, fmi3OK);
        assert_eq!(c.set_f64(&[x, v], &[0.02, 0.0]), fmi3OK);
        assert_eq!(c.get_f64(&[u], 1).0, fmi3Error);
        assert!(
            c.log.has_error("fmi3GetFloat64", "§4.2"),
            "{:?}",
            c.log.entries()
        );
        assert_eq!(c.step(h, h).0, fmi3Error, "Terminated after the refusal");
        // In Event Mode a set and a get go together, as every tick does.
        let c = clocked::<C>(EVENT_MODE).initialized(0.0);
        assert_eq!(set_clock(&c, C::CLOCK.value_reference, true), fmi3OK);
        assert_eq!(c.set_f64(&[x, v], &[0.01, 0.0]), fmi3OK);
        assert_eq!(c.get_f64(&[u], 1).0, fmi3OK);
        // A plain FMU answers, as in 2.0.
        let p = Fmu3::plain::<C>().initialized(0.0);
        assert_eq!(p.set_f64(&[x, v], &[0.01, 0.0]), fmi3OK);
        assert_eq!(p.get_f64(&[u], 1).0, fmi3OK);
    }
    check::<AdaptiveFmu>();
    check::<PidFmu>();
}

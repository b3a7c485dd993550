//! The panic guard, and independent instances side by side on two threads.

#![cfg(not(all(target_arch = "aarch64", target_vendor = "apple")))]

mod common;

use common::{vr, Fmu};
use hdd_servo_fmu::fmi::exports::*;
use hdd_servo_fmu::fmi::types::*;
use std::ptr;

#[test]
fn a_panic_is_fmi2_error_and_poisons_only_its_instance_until_a_reset() {
    let fmu = Fmu::ramp().initialized(0.0, None);
    let bystander = Fmu::ramp().initialized(0.0, None);
    assert_eq!(fmu.set_integer(vr::PANIC_AT, 2), fmi2OK);
    assert_eq!(fmu.step(0.0, 0.1), fmi2OK);
    assert_eq!(fmu.step(0.1, 0.1), fmi2OK);
    assert_eq!(fmu.step(0.2, 0.1), fmi2Error);
    let entry = fmu.log.last().unwrap();
    assert_eq!(entry.status, fmi2Error);
    assert_eq!(entry.category, "logStatusError");
    assert!(entry
        .message
        .starts_with("fmi2DoStep: internal error (panic: test model panics at step 2)"));

    let mut x = 0.0;
    // SAFETY (all calls): a live instance and valid pointers.
    unsafe {
        // Nothing may read the half-updated data, save it or step on.
        assert_eq!(fmi2GetReal(fmu.c, &vr::X, 1, &mut x), fmi2Error);
        assert_eq!(fmi2DoStep(fmu.c, 0.2, 0.1, fmi2False), fmi2Error);
        assert_eq!(fmi2Terminate(fmu.c), fmi2Error);
        let mut state: fmi2FMUstate = ptr::null_mut();
        assert_eq!(fmi2GetFMUstate(fmu.c, &mut state), fmi2Error);
        assert!(state.is_null());
    }
    assert!(fmu.logged_error("fmi2GetFMUstate", "illegal call sequence (state Poisoned)"));
    assert_eq!(x, 0.0);

    // The other instance never noticed: the status says what is true (not fmi2Fatal).
    assert_eq!(bystander.set_real(vr::U, 1.0), fmi2OK);
    assert_eq!(bystander.step(0.0, 0.5), fmi2OK);
    assert_eq!(bystander.real(vr::X), 0.5);

    // fmi2Reset replaces the data wholesale and ends the poisoning.
    assert_eq!(fmu.reset(), fmi2OK);
    let fmu = fmu.initialized(0.0, None);
    assert_eq!(fmu.set_real(vr::U, 1.0), fmi2OK);
    assert_eq!(fmu.step(0.0, 0.5), fmi2OK);
    assert_eq!(fmu.real(vr::X), 0.5);
}

#[test]
fn a_saved_state_restores_a_poisoned_instance() {
    let fmu = Fmu::ramp().initialized(0.0, None);
    assert_eq!(fmu.set_real(vr::U, 1.0), fmi2OK);
    assert_eq!(fmu.step(0.0, 0.25), fmi2OK);
    let mut saved = fmu.get_state();
    assert_eq!(fmu.set_integer(vr::PANIC_AT, 1), fmi2OK);
    assert_eq!(fmu.step(0.25, 0.25), fmi2Error);
    // SAFETY: a live instance and a valid pointer.
    assert_eq!(
        unsafe { fmi2GetReal(fmu.c, &vr::X, 1, &mut 0.0) },
        fmi2Error
    );
    assert_eq!(fmu.set_state(saved), fmi2OK);
    assert_eq!(fmu.real(vr::X), 0.25);
    assert_eq!(fmu.set_integer(vr::PANIC_AT, -1), fmi2OK);
    assert_eq!(fmu.step(0.25, 0.25), fmi2OK);
    assert_eq!(fmu.real(vr::X), 0.5);
    assert_eq!(fmu.free_state(&mut saved), fmi2OK);
}

/// 2000 steps of one instance with inputs that depend on `seed`; `x` after each, as bits.
fn trajectory(seed: f64) -> Vec<u64> {
    let fmu = Fmu::ramp();
    assert_eq!(
        fmu.set_reals(&[vr::GAIN, vr::BIAS], &[seed, -seed / 3.0]),
        fmi2OK
    );
    let fmu = fmu.initialized(0.0, None);
    let mut t = 0.0;
    (0..2000)
        .map(|k| {
            assert_eq!(fmu.set_real(vr::U, (k as f64 * seed).cos()), fmi2OK);
            assert_eq!(fmu.step(t, 1e-3), fmi2OK);
            t += 1e-3;
            fmu.real(vr::X).to_bits()
        })
        .collect()
}

#[test]
fn instances_on_two_threads_give_the_same_results_as_one_after_the_other() {
    let sequential = [trajectory(1.25), trajectory(0.5)];
    let parallel = std::thread::scope(|s| {
        let a = s.spawn(|| trajectory(1.25));
        let b = s.spawn(|| trajectory(0.5));
        [a.join().unwrap(), b.join().unwrap()]
    });
    assert_eq!(sequential, parallel);
    assert_ne!(sequential[0], sequential[1]);
}

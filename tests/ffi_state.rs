//! FMU states through the C functions: get/set, free, serialise and deserialise, and
//! refusal of truncated, foreign and corrupted bytes without any change to the instance.

#![cfg(not(all(target_arch = "aarch64", target_vendor = "apple")))]

mod common;

use common::{vr, Counter, Fmu};
use hdd_servo_fmu::fmi::exports::*;
use hdd_servo_fmu::fmi::model::Model;
use hdd_servo_fmu::fmi::types::*;
use hdd_servo_fmu::models::adaptive::AdaptiveFmu;
use sha2::{Digest, Sha256};
use std::ops::Range;
use std::ptr;

/// Where a serialised state holds its build tag: after the 8-byte magic and 2-byte version
/// (the layout table of `src/fmi/snapshot.rs`).
const BUILD_TAG: Range<usize> = 10..26;
const CHECKSUM_LEN: usize = 32;

/// `bytes` with their trailing SHA-256 recomputed, as whoever crafts a state would do.
fn resealed(mut bytes: Vec<u8>) -> Vec<u8> {
    let at = bytes.len() - CHECKSUM_LEN;
    let checksum = Sha256::digest(&bytes[..at]);
    bytes[at..].copy_from_slice(&checksum);
    bytes
}

/// Inputs that change every step, so that a continuation depends on where it starts.
fn input(k: usize) -> f64 {
    ((k as f64) * 0.7).sin()
}

/// Steps `k = from..to` of 1e-3 s, returning `x` (as bits) after each.
fn run(fmu: &Fmu, from: usize, to: usize) -> Vec<u64> {
    (from..to)
        .map(|k| {
            assert_eq!(fmu.set_real(vr::U, input(k)), fmi2OK);
            assert_eq!(
                fmu.step(k as f64 * 1e-3, 1e-3),
                fmi2OK,
                "{:?}",
                fmu.log.last()
            );
            fmu.real(vr::X).to_bits()
        })
        .collect()
}

fn ramp() -> Fmu {
    let fmu = Fmu::ramp();
    assert_eq!(fmu.set_reals(&[vr::GAIN, vr::BIAS], &[1.5, 0.1]), fmi2OK);
    fmu.initialized(0.0, Some(1.0))
}

#[test]
fn set_fmu_state_continues_bit_identically_from_where_the_state_was_taken() {
    let fmu = ramp();
    run(&fmu, 0, 100);
    let mut state = fmu.get_state();
    let first = run(&fmu, 100, 300);
    assert_eq!(fmu.set_state(state), fmi2OK);
    assert_eq!(fmu.integer(vr::STEPS), 100);
    let again = run(&fmu, 100, 300);
    assert_eq!(first, again);
    // The state is reusable, and restoring it also rewinds the instance's clock.
    assert_eq!(fmu.set_state(state), fmi2OK);
    assert_eq!(fmu.step(0.3, 1e-3), fmi2Error);
    assert!(fmu.logged_error("fmi2DoStep", "is not the instance's time 0.1"));
    assert_eq!(fmu.free_state(&mut state), fmi2OK);
    assert!(state.is_null());
    assert_eq!(
        fmu.free_state(&mut state),
        fmi2OK,
        "freeing NULL is a no-op"
    );
}

#[test]
fn a_state_moves_between_instances_directly_and_through_bytes() {
    let source = ramp();
    run(&source, 0, 50);
    let mut state = source.get_state();
    let bytes = source.serialize(state);
    let expected = run(&source, 50, 200);

    let direct = Fmu::ramp();
    assert_eq!(direct.set_state(state), fmi2OK, "{:?}", direct.log.last());
    assert_eq!(run(&direct, 50, 200), expected);

    let target = Fmu::ramp();
    let (status, mut copy) = target.deserialize(&bytes);
    assert_eq!(status, fmi2OK, "{:?}", target.log.last());
    assert_eq!(
        target.serialize(copy),
        bytes,
        "serialisation is deterministic"
    );
    assert_eq!(target.set_state(copy), fmi2OK);
    assert_eq!(run(&target, 50, 200), expected);

    assert_eq!(source.free_state(&mut state), fmi2OK);
    assert_eq!(target.free_state(&mut copy), fmi2OK);
}

#[test]
fn a_state_carries_the_life_cycle_state_with_it() {
    let fmu = Fmu::ramp();
    let mut instantiated = fmu.get_state();
    let fmu = fmu.initialized(0.0, None);
    run(&fmu, 0, 3);
    let mut stepping = fmu.get_state();
    assert_eq!(fmu.terminate(), fmi2OK);
    assert_eq!(fmu.step(3e-3, 1e-3), fmi2Error);
    assert_eq!(fmu.set_state(stepping), fmi2OK);
    assert_eq!(fmu.step(3e-3, 1e-3), fmi2OK, "StepComplete again");
    assert_eq!(fmu.set_state(instantiated), fmi2OK);
    assert_eq!(fmu.integer(vr::STEPS), 0);
    assert_eq!(fmu.step(0.0, 1e-3), fmi2Error);
    assert!(fmu.logged_error("fmi2DoStep", "(state Instantiated)"));
    assert_eq!(
        fmu.setup(0.0, None),
        fmi2OK,
        "Instantiated allows setup again"
    );
    assert_eq!(fmu.free_state(&mut instantiated), fmi2OK);
    assert_eq!(fmu.free_state(&mut stepping), fmi2OK);
}

#[test]
fn a_state_taken_before_an_error_restores_a_working_instance() {
    let fmu = ramp();
    let expected = {
        let control = ramp();
        run(&control, 0, 20)
    };
    run(&fmu, 0, 10);
    let mut state = fmu.get_state();
    assert_eq!(fmu.set_boolean(vr::FAIL, true), fmi2OK);
    assert_eq!(fmu.step(0.01, 1e-3), fmi2Error);
    assert_eq!(fmu.set_state(state), fmi2OK, "{:?}", fmu.log.last());
    assert_eq!(run(&fmu, 10, 20), expected[10..]);
    assert_eq!(fmu.free_state(&mut state), fmi2OK);
}

#[test]
fn get_fmu_state_overwrites_a_state_it_is_given_in_place() {
    let fmu = ramp();
    let mut state = fmu.get_state();
    let before = state;
    run(&fmu, 0, 10);
    let after_ten = fmu.real(vr::X);
    // SAFETY: a live instance and a slot holding a live state.
    assert_eq!(unsafe { fmi2GetFMUstate(fmu.c, &mut state) }, fmi2OK);
    assert_eq!(state, before, "the same allocation is reused");
    run(&fmu, 10, 20);
    assert_eq!(fmu.set_state(state), fmi2OK);
    assert_eq!(fmu.real(vr::X), after_ten);
    // Deserialising into an existing state also overwrites it in place.
    let bytes = {
        let other = ramp();
        run(&other, 0, 5);
        let mut s = other.get_state();
        let bytes = other.serialize(s);
        other.free_state(&mut s);
        bytes
    };
    // SAFETY: a buffer of `bytes.len()` bytes and a slot holding a live state.
    let status =
        unsafe { fmi2DeSerializeFMUstate(fmu.c, bytes.as_ptr().cast(), bytes.len(), &mut state) };
    assert_eq!(status, fmi2OK);
    assert_eq!(state, before);
    assert_eq!(fmu.set_state(state), fmi2OK);
    assert_eq!(fmu.integer(vr::STEPS), 5);
    assert_eq!(fmu.free_state(&mut state), fmi2OK);
}

/// Checks that a refused deserialisation left the instance as it was: same value, and the
/// continuation equals that of an untouched control instance.
fn assert_unchanged(fmu: &Fmu, control: &Fmu) {
    assert_eq!(fmu.real(vr::X).to_bits(), control.real(vr::X).to_bits());
    assert_eq!(run(fmu, 30, 40), run(control, 30, 40));
}

fn stepped_pair() -> (Fmu, Fmu, Vec<u8>) {
    let fmu = ramp();
    let control = ramp();
    let donor = ramp();
    run(&fmu, 0, 30);
    run(&control, 0, 30);
    run(&donor, 0, 7);
    let mut state = donor.get_state();
    let bytes = donor.serialize(state);
    donor.free_state(&mut state);
    (fmu, control, bytes)
}

#[test]
fn every_truncated_buffer_is_refused_and_changes_nothing() {
    let (fmu, control, bytes) = stepped_pair();
    for len in 0..bytes.len() {
        fmu.log.clear();
        let (status, state) = fmu.deserialize(&bytes[..len]);
        assert_eq!(status, fmi2Error, "{len} bytes");
        assert!(state.is_null());
        let logged = fmu.logged_error("fmi2DeSerializeFMUstate", "truncated");
        assert!(logged, "{len}: {:?}", fmu.log.last());
    }
    assert_unchanged(&fmu, &control);
}

#[test]
fn every_corrupted_byte_is_refused_and_changes_nothing() {
    let (fmu, control, bytes) = stepped_pair();
    for i in 0..bytes.len() {
        let mut bad = bytes.clone();
        bad[i] ^= 0xA5;
        let (status, state) = fmu.deserialize(&bad);
        assert_eq!(status, fmi2Error, "byte {i}");
        assert!(state.is_null());
    }
    let checksum_covered = bytes.len() - 40;
    let mut bad = bytes.clone();
    bad[checksum_covered] ^= 1;
    assert_eq!(fmu.deserialize(&bad).0, fmi2Error);
    assert!(fmu.logged_error("fmi2DeSerializeFMUstate", "corrupted (checksum mismatch)"));
    let mut long = bytes.clone();
    long.extend_from_slice(&[0; 3]);
    assert_eq!(fmu.deserialize(&long).0, fmi2Error);
    assert!(fmu.logged_error("fmi2DeSerializeFMUstate", "where its header describes"));
    assert_unchanged(&fmu, &control);
}

#[test]
fn a_foreign_state_is_refused_as_bytes_and_as_a_pointer() {
    let (fmu, control, _) = stepped_pair();
    let counter = Fmu::test::<Counter>("counter").initialized(0.0, None);
    assert_eq!(counter.step(0.0, 1.0), fmi2OK);
    let mut foreign = counter.get_state();
    let bytes = counter.serialize(foreign);
    let counter_guid = hdd_servo_fmu::fmi::model::guid::<Counter>();

    let (status, state) = fmu.deserialize(&bytes);
    assert_eq!(status, fmi2Error);
    assert!(state.is_null());
    let reason = format!("the FMU state belongs to the model {counter_guid}");
    assert!(fmu.logged_error("fmi2DeSerializeFMUstate", &reason));

    assert_eq!(fmu.set_state(foreign), fmi2Error);
    assert!(fmu.logged_error("fmi2SetFMUstate", &reason));
    let mut size = 0;
    // SAFETY: a live instance, a live (foreign) state and a writable size.
    let status = unsafe { fmi2SerializedFMUstateSize(fmu.c, foreign, &mut size) };
    assert_eq!(status, fmi2Error);
    assert_unchanged(&fmu, &control);

    let not_a_state = b"certainly not an FMU state, but long enough to have a header";
    assert_eq!(fmu.deserialize(not_a_state).0, fmi2Error);
    assert!(fmu.logged_error("fmi2DeSerializeFMUstate", "not a serialized FMU state"));
    assert_eq!(counter.free_state(&mut foreign), fmi2OK);
}

#[test]
fn serialize_refuses_a_buffer_of_the_wrong_size() {
    let fmu = ramp();
    let mut state = fmu.get_state();
    let bytes = fmu.serialize(state);
    for size in [bytes.len() - 1, bytes.len() + 1] {
        let mut buffer = vec![0u8; size];
        // SAFETY: a buffer of `size` bytes.
        let status =
            unsafe { fmi2SerializeFMUstate(fmu.c, state, buffer.as_mut_ptr().cast(), size) };
        assert_eq!(status, fmi2Error);
        let reason = format!("buffer of {size} bytes given, fmi2SerializedFMUstateSize is");
        assert!(fmu.logged_error("fmi2SerializeFMUstate", &reason));
        assert!(buffer.iter().all(|&b| b == 0), "nothing written");
    }
    assert_eq!(fmu.free_state(&mut state), fmi2OK);
    // SAFETY: a NULL state pointer is refused before anything is read.
    let status = unsafe { fmi2SerializeFMUstate(fmu.c, ptr::null_mut(), ptr::null_mut(), 0) };
    assert_eq!(status, fmi2Error);
}

#[test]
fn a_state_outlives_the_instance_it_came_from() {
    let mut state = {
        let fmu = ramp();
        run(&fmu, 0, 10);
        fmu.get_state()
    };
    let fmu = Fmu::ramp();
    assert_eq!(fmu.set_state(state), fmi2OK);
    assert_eq!(fmu.integer(vr::STEPS), 10);
    assert_eq!(fmu.free_state(&mut state), fmi2OK);
}

#[test]
fn a_state_of_another_build_is_refused_although_its_checksum_is_valid() {
    let (fmu, control, bytes) = stepped_pair();
    assert_eq!(
        resealed(bytes.clone()),
        bytes,
        "resealing alone changes nothing"
    );
    for i in BUILD_TAG {
        let mut other_build = bytes.clone();
        other_build[i] ^= 0x01;
        let (status, state) = fmu.deserialize(&resealed(other_build));
        assert_eq!(status, fmi2Error, "tag byte {i}");
        assert!(state.is_null());
        let logged = fmu.logged_error(
            "fmi2DeSerializeFMUstate",
            "serialized by a different build of this FMU",
        );
        assert!(logged, "tag byte {i}: {:?}", fmu.log.last());
    }
    assert_unchanged(&fmu, &control);
}

/// `crafted`, resealed, is refused by the model: `fmi2Error`, no state, and a logged reason
/// that names `needle`.
fn assert_refused_by_the_model(target: &Fmu, crafted: Vec<u8>, needle: &str) {
    let (status, state) = target.deserialize(&resealed(crafted));
    assert_eq!(status, fmi2Error, "{:?}", target.log.last());
    assert!(state.is_null());
    assert!(
        target.logged_error("fmi2DeSerializeFMUstate", "refused by the model"),
        "{:?}",
        target.log.last()
    );
    let reason = target.log.last().unwrap().message;
    assert!(reason.contains(needle), "{reason}");
}

/// The serialised state of an initialised controller with `rbf_nodes = nodes`.
fn controller_state(nodes: i32) -> Vec<u8> {
    let fmu = Fmu::product::<AdaptiveFmu>("donor");
    assert_eq!(fmu.set_integer(vr_of("rbf_nodes"), nodes), fmi2OK);
    let fmu = fmu.initialized(0.0, None);
    let mut state = fmu.get_state();
    let bytes = fmu.serialize(state);
    assert_eq!(fmu.free_state(&mut state), fmi2OK);
    bytes
}

#[test]
fn a_crafted_controller_state_with_too_many_rbf_nodes_is_refused_by_the_model() {
    let (seven, eight) = (controller_state(7), controller_state(8));
    assert_eq!(
        seven.len(),
        eight.len(),
        "rbf_nodes is a one-byte varint either way"
    );
    // Bytes that are 7 in one state and 8 in the other encode rbf_nodes (postcard writes a
    // usize below 128 as that one byte); 50 is a one-byte varint too.
    let mut crafted = seven.clone();
    let mut patched = 0;
    for (i, pair) in seven.iter().zip(&eight).enumerate() {
        if (*pair.0, *pair.1) == (7, 8) {
            crafted[i] = 50;
            patched += 1;
        }
    }
    assert!(patched >= 1, "rbf_nodes not found in the payload");
    let target = Fmu::product::<AdaptiveFmu>("target").initialized(0.0, None);
    let (x, u) = (vr_of("x"), vr_of("u"));
    assert_eq!(target.set_real(x, 1e-3), fmi2OK);
    let before = (target.integer(vr_of("rbf_nodes")), target.real(u).to_bits());

    assert_refused_by_the_model(&target, crafted, "`rbf_nodes` = 50");
    let after = (target.integer(vr_of("rbf_nodes")), target.real(u).to_bits());
    assert_eq!(after, before, "the instance is unchanged");
    assert_eq!(target.step(0.0, 1e-3), fmi2OK);

    // The same bytes resealed without the patch are accepted: only the value was refused.
    let (status, mut state) = target.deserialize(&resealed(seven));
    assert_eq!(status, fmi2OK, "{:?}", target.log.last());
    assert_eq!(target.set_state(state), fmi2OK);
    assert_eq!(target.integer(vr_of("rbf_nodes")), 7);
    assert_eq!(target.free_state(&mut state), fmi2OK);
}

/// The value reference of the controller's variable `name`.
fn vr_of(name: &str) -> u32 {
    common::vr_named::<AdaptiveFmu>(name)
}

#[test]
fn a_restored_controller_shows_the_sample_held_over_its_last_step() {
    // Set x, v → step → the held u; save; set new inputs (the outputs move to the current
    // law); restoring the state, directly or through bytes, shows the held sample again.
    let law = ["u", "e", "r", "x_ref"].map(vr_of);
    let read = |fmu: &Fmu| law.map(|vr| fmu.real(vr).to_bits());
    let fmu = Fmu::product::<AdaptiveFmu>("held").initialized(0.0, None);
    assert_eq!(
        fmu.set_reals(&[vr_of("x"), vr_of("v")], &[0.1, -0.2]),
        fmi2OK
    );
    assert_eq!(fmu.step(0.0, 1e-3), fmi2OK);
    let held = read(&fmu);
    let mut state = fmu.get_state();
    let bytes = fmu.serialize(state);
    assert_eq!(fmu.set_reals(&[vr_of("x")], &[0.3]), fmi2OK);
    assert_ne!(read(&fmu), held, "a new input ends the hold");
    assert_eq!(fmu.set_state(state), fmi2OK);
    assert_eq!(read(&fmu), held);
    let other = Fmu::product::<AdaptiveFmu>("other").initialized(0.0, None);
    let (status, mut decoded) = other.deserialize(&bytes);
    assert_eq!(status, fmi2OK);
    assert_eq!(other.set_state(decoded), fmi2OK);
    assert_eq!(read(&other), held);
    assert_eq!(other.free_state(&mut decoded), fmi2OK);
    assert_eq!(fmu.free_state(&mut state), fmi2OK);
}

/// The serialised state of a controller `M` stepped once from `(x, v)`, and its held `u`.
fn held_state<M: Model>(x: f64, v: f64) -> (Vec<u8>, f64) {
    let fmu = Fmu::product::<M>("donor").initialized(0.0, None);
    assert_eq!(
        fmu.set_reals(
            &[common::vr_named::<M>("x"), common::vr_named::<M>("v")],
            &[x, v]
        ),
        fmi2OK
    );
    assert_eq!(fmu.step(0.0, 1e-3), fmi2OK);
    let held_u = fmu.real(common::vr_named::<M>("u"));
    let mut state = fmu.get_state();
    let bytes = fmu.serialize(state);
    assert_eq!(fmu.free_state(&mut state), fmi2OK);
    (bytes, held_u)
}

/// A crafted state whose held sample is not finite (valid checksum) is refused by the model,
/// so a restored controller never reports a NaN `u` with `fmi2OK`.
fn a_crafted_non_finite_held_u_is_refused<M: Model>() {
    let (bytes, held_u) = held_state::<M>(0.1, -0.2);
    let needle = held_u.to_le_bytes();
    let at: Vec<usize> = bytes
        .windows(8)
        .enumerate()
        .filter(|(_, w)| *w == needle)
        .map(|(i, _)| i)
        .collect();
    assert_eq!(at.len(), 1, "the held u {held_u} is in the payload once");
    let mut crafted = bytes.clone();
    crafted[at[0]..at[0] + 8].copy_from_slice(&f64::NAN.to_le_bytes());
    let target = Fmu::product::<M>("target").initialized(0.0, None);
    assert_refused_by_the_model(&target, crafted, "`u`");
    // Untouched, the same bytes restore and show the held u again.
    let (status, mut state) = target.deserialize(&resealed(bytes));
    assert_eq!(status, fmi2OK, "{:?}", target.log.last());
    assert_eq!(target.set_state(state), fmi2OK);
    assert_eq!(
        target.real(common::vr_named::<M>("u")).to_bits(),
        held_u.to_bits()
    );
    assert_eq!(target.free_state(&mut state), fmi2OK);
}

#[test]
fn a_crafted_adaptive_state_with_a_non_finite_held_u_is_refused() {
    a_crafted_non_finite_held_u_is_refused::<AdaptiveFmu>();
}

#[test]
fn a_crafted_pid_state_with_a_non_finite_held_u_is_refused() {
    a_crafted_non_finite_held_u_is_refused::<hdd_servo_fmu::models::pid::PidFmu>();
}

//! No allocation on the co-simulation hot path: `fmi2SetReal`, `fmi2GetReal` and
//! `fmi2DoStep` of a running plant + controller, counted by a test-only global allocator.

#![cfg(not(all(target_arch = "aarch64", target_vendor = "apple")))]

mod common;
mod ffi3_common;

use common::{vr_named as vr, Fmu};
use hdd_servo_fmu::fmi::model::Model;
use hdd_servo_fmu::fmi::types::fmi2OK;
use hdd_servo_fmu::models::adaptive::AdaptiveFmu;
use hdd_servo_fmu::models::pid::PidFmu;
use hdd_servo_fmu::models::plant::PlantFmu;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// Counts the allocations of the current thread, so parallel tests do not interfere.
struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

// SAFETY: every call is forwarded unchanged to the system allocator; the counter is a
// const-initialised thread-local without destructor, so touching it never allocates.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|n| n.set(n.get() + 1));
        // SAFETY: forwarded under the caller's contract.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded under the caller's contract.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.with(|n| n.set(n.get() + 1));
        // SAFETY: forwarded under the caller's contract.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

/// The order of a master's calls at each communication point.
#[derive(Clone, Copy, Debug)]
enum Order {
    /// Set x, v; get u; step (Set-then-Get).
    GetBeforeStep,
    /// Set x, v; step; get u (the standard's Gauss–Seidel sequence).
    StepBeforeGet,
}

/// Allocations during `steps` communication steps of plant + controller `C`, the controller's
/// Integer parameters set to `integers` first.
fn allocations_per_window<C: Model>(steps: usize, integers: &[(&str, i32)], order: Order) -> usize {
    let plant = Fmu::product::<PlantFmu>("plant").initialized(0.0, None);
    let controller = Fmu::product::<C>("controller");
    assert_eq!(controller.setup(0.0, None), fmi2OK);
    assert_eq!(controller.enter_init(), fmi2OK);
    for &(name, value) in integers {
        assert_eq!(
            controller.set_integer(vr::<C>(name), value),
            fmi2OK,
            "{name}"
        );
    }
    assert_eq!(controller.exit_init(), fmi2OK);
    let plant_out = [vr::<PlantFmu>("x"), vr::<PlantFmu>("v")];
    let plant_u = [vr::<PlantFmu>("u")];
    let controller_in = [vr::<C>("x"), vr::<C>("v")];
    let controller_u = [vr::<C>("u")];
    let h = 1e-4;
    let (mut y, mut u) = ([0.0; 2], [0.0; 1]);
    let mut window = |from: usize| {
        let before = allocations();
        for k in from..from + steps {
            let t = k as f64 * h;
            // SAFETY: live instances and arrays of the given lengths.
            unsafe {
                use hdd_servo_fmu::fmi::exports::*;
                let mut ok = fmi2GetReal(plant.c, plant_out.as_ptr(), 2, y.as_mut_ptr()) == fmi2OK;
                ok &= fmi2SetReal(controller.c, controller_in.as_ptr(), 2, y.as_ptr()) == fmi2OK;
                let get_u = |u: &mut [f64; 1]| {
                    fmi2GetReal(controller.c, controller_u.as_ptr(), 1, u.as_mut_ptr()) == fmi2OK
                };
                match order {
                    Order::GetBeforeStep => {
                        ok &= get_u(&mut u);
                        ok &= fmi2DoStep(controller.c, t, h, 1) == fmi2OK;
                    }
                    Order::StepBeforeGet => {
                        ok &= fmi2DoStep(controller.c, t, h, 1) == fmi2OK;
                        ok &= get_u(&mut u);
                    }
                }
                ok &= fmi2SetReal(plant.c, plant_u.as_ptr(), 1, u.as_ptr()) == fmi2OK;
                ok &= fmi2DoStep(plant.c, t, h, 1) == fmi2OK;
                assert!(ok, "step {k}");
            }
        }
        allocations() - before
    };
    window(0);
    window(steps)
}

#[test]
fn the_co_simulation_hot_path_does_not_allocate() {
    for order in [Order::GetBeforeStep, Order::StepBeforeGet] {
        for nodes in [5, 21] {
            assert_eq!(
                allocations_per_window::<AdaptiveFmu>(1000, &[("rbf_nodes", nodes)], order),
                0,
                "adaptive loop, {nodes}x{nodes} nodes, {order:?}"
            );
        }
        assert_eq!(
            allocations_per_window::<PidFmu>(1000, &[], order),
            0,
            "PID loop, {order:?}"
        );
    }
}

/// Allocations during `steps` communication points of plant + controller `C` through the FMI
/// 3.0 exports: plain (`fmi3GetFloat64`, `fmi3SetFloat64`, `fmi3DoStep`), or the clocked
/// controller in Event Mode at every tick (`fmi3SetClock`, `fmi3UpdateDiscreteStates`, the
/// mode changes too).
fn allocations_per_window3<C: hdd_servo_fmu::fmi::model::Clocked>(
    steps: usize,
    clocked: bool,
) -> usize {
    use ffi3_common::{Flags, Fmu3};
    use hdd_servo_fmu::fmi3::exports::*;
    use hdd_servo_fmu::fmi3::types::fmi3OK;
    let plant = Fmu3::plain::<PlantFmu>().initialized(0.0);
    let controller = if clocked {
        let flags = Flags {
            event_mode_used: true,
            ..Flags::PLAIN
        };
        let token = hdd_servo_fmu::fmi::model::clocked_instantiation_token::<C>();
        Fmu3::co_simulation(&token, flags)
            .expect("clocked")
            .initialized(0.0)
    } else {
        Fmu3::plain::<C>().initialized(0.0)
    };
    let plant_out = [vr::<PlantFmu>("x"), vr::<PlantFmu>("v")];
    let plant_u = [vr::<PlantFmu>("u")];
    let controller_in = [vr::<C>("x"), vr::<C>("v")];
    let controller_u = [vr::<C>("u")];
    let clock = [C::CLOCK.value_reference];
    let h = C::CLOCK.interval;
    let (mut y, mut u) = ([0.0; 2], [0.0; 1]);
    let (mut flags, mut next, mut last) = ([0u8; 5], 0.0, 0.0);
    let mut window = |from: usize| {
        let before = allocations();
        for k in from..from + steps {
            let t = k as f64 * h;
            let (p, c) = (plant.instance, controller.instance);
            // SAFETY: live instances, arrays of the given lengths, writable out-arguments.
            unsafe {
                let mut ok = fmi3GetFloat64(p, plant_out.as_ptr(), 2, y.as_mut_ptr(), 2) == fmi3OK;
                if clocked {
                    ok &= fmi3SetClock(c, clock.as_ptr(), 1, [1u8].as_ptr()) == fmi3OK;
                }
                ok &= fmi3SetFloat64(c, controller_in.as_ptr(), 2, y.as_ptr(), 2) == fmi3OK;
                if clocked {
                    ok &= fmi3GetFloat64(c, controller_u.as_ptr(), 1, u.as_mut_ptr(), 1) == fmi3OK;
                    let [a, b, d, e, f] = &mut flags;
                    ok &= fmi3UpdateDiscreteStates(c, a, b, d, e, f, &mut next) == fmi3OK;
                    ok &= fmi3EnterStepMode(c) == fmi3OK;
                }
                let [a, b, d, ..] = &mut flags;
                ok &= fmi3DoStep(c, t, h, 1, a, b, d, &mut last) == fmi3OK;
                if clocked {
                    ok &= fmi3EnterEventMode(c) == fmi3OK;
                } else {
                    ok &= fmi3GetFloat64(c, controller_u.as_ptr(), 1, u.as_mut_ptr(), 1) == fmi3OK;
                }
                ok &= fmi3SetFloat64(p, plant_u.as_ptr(), 1, u.as_ptr(), 1) == fmi3OK;
                let [a, b, d, ..] = &mut flags;
                ok &= fmi3DoStep(p, t, h, 1, a, b, d, &mut last) == fmi3OK;
                assert!(ok, "step {k}");
            }
        }
        allocations() - before
    };
    window(0);
    window(steps)
}

#[test]
fn the_fmi3_hot_path_does_not_allocate() {
    for clocked in [false, true] {
        assert_eq!(
            allocations_per_window3::<AdaptiveFmu>(1000, clocked),
            0,
            "adaptive, clocked: {clocked}"
        );
        assert_eq!(
            allocations_per_window3::<PidFmu>(1000, clocked),
            0,
            "PID, clocked: {clocked}"
        );
    }
}

#[test]
fn the_counter_sees_allocations() {
    let before = allocations();
    let v = std::hint::black_box(vec![1u8; 16]);
    assert_eq!(allocations() - before, 1);
    drop(v);
}

//! Shared by the `ffi3_*` tests: a Rust `fmi3LogMessageCallback` that records into a
//! per-instance buffer, and a thin wrapper over the exported `fmi3…` functions.

#![allow(dead_code)]

use hdd_servo_fmu::fmi::model::{
    clocked_instantiation_token, instantiation_token, Clocked, Model, ValueReference,
};
use hdd_servo_fmu::fmi3::exports::*;
use hdd_servo_fmu::fmi3::types::*;
use std::ffi::{c_char, c_void, CStr, CString};
use std::ptr;
use std::sync::Mutex;

/// One logger call as the FMU made it.
#[derive(Debug, Clone)]
pub struct Entry {
    pub status: fmi3Status,
    pub category: String,
    pub message: String,
}

/// What one instance logged.
#[derive(Default, Debug)]
pub struct Log {
    entries: Mutex<Vec<Entry>>,
}

impl Log {
    pub fn entries(&self) -> Vec<Entry> {
        self.entries.lock().unwrap().clone()
    }

    pub fn clear(&self) {
        self.entries.lock().unwrap().clear();
    }

    /// The entries whose message contains `needle`.
    pub fn matching(&self, needle: &str) -> Vec<Entry> {
        self.entries()
            .into_iter()
            .filter(|e| e.message.contains(needle))
            .collect()
    }

    /// Whether an `fmi3Error` line names `function` and contains `needle`.
    pub fn has_error(&self, function: &str, needle: &str) -> bool {
        self.entries().iter().any(|e| {
            e.status == fmi3Error
                && e.message.starts_with(&format!("{function}: "))
                && e.message.contains(needle)
        })
    }
}

/// The `fmi3LogMessageCallback`: `environment` is the instance's [`Log`].
pub unsafe extern "C" fn record(
    environment: *mut c_void,
    status: fmi3Status,
    category: *const c_char,
    message: *const c_char,
) {
    // SAFETY: every test instance gets a live `Log` as its environment, and the FMU passes
    // NUL-terminated strings valid for this call.
    let (log, category, message) = unsafe {
        (
            &*environment.cast::<Log>(),
            CStr::from_ptr(category).to_string_lossy().into_owned(),
            CStr::from_ptr(message).to_string_lossy().into_owned(),
        )
    };
    log.entries.lock().unwrap().push(Entry {
        status,
        category,
        message,
    });
}

/// The value reference of `M`'s variable `name`.
pub fn vr<M: Model>(name: &str) -> ValueReference {
    M::variables()
        .iter()
        .find(|v| v.name == name)
        .unwrap_or_else(|| panic!("{} has no `{name}`", M::MODEL_IDENTIFIER))
        .value_reference
}

/// The loop's value references: the plant's `x`, `v`, `u`, then the controller `C`'s.
pub fn loop_wiring<C: Model>() -> [ValueReference; 6] {
    use hdd_servo_fmu::models::plant::PlantFmu;
    [
        vr::<PlantFmu>("x"),
        vr::<PlantFmu>("v"),
        vr::<PlantFmu>("u"),
        vr::<C>("x"),
        vr::<C>("v"),
        vr::<C>("u"),
    ]
}

/// The standard's controller-first sequence with the plain 3.0 plant and controller `C`, for
/// `steps` steps of `h`: the controller's `u` and the plant's `x` at each step, as bits.
pub fn plain_loop<C: Model>(steps: usize, h: f64) -> Vec<(u64, u64)> {
    use hdd_servo_fmu::models::plant::PlantFmu;
    let plant = Fmu3::plain::<PlantFmu>().initialized(0.0);
    let controller = Fmu3::plain::<C>().initialized(0.0);
    let [px, pv, pu, cx, cv, cu] = loop_wiring::<C>();
    let mut trace = Vec::with_capacity(steps);
    for k in 0..steps {
        let t = k as f64 * h;
        let (status, y) = plant.get_f64(&[px, pv], 2);
        assert_eq!(status, fmi3OK);
        assert_eq!(controller.set_f64(&[cx, cv], &y), fmi3OK);
        assert_eq!(controller.step(t, h), (fmi3OK, false, t + h));
        let (status, u) = controller.get_f64(&[cu], 1);
        assert_eq!(status, fmi3OK);
        assert_eq!(plant.set_f64(&[pu], &u), fmi3OK);
        assert_eq!(plant.step(t, h).0, fmi3OK);
        let (_, x) = plant.get_f64(&[px], 1);
        trace.push((u[0].to_bits(), x[0].to_bits()));
    }
    trace
}

/// Instantiated with Event Mode, as a clocked FMU must be.
pub const EVENT_MODE: Flags = Flags {
    logging_on: false,
    event_mode_used: true,
    early_return_allowed: false,
};

/// A co-simulation instance of the clocked FMU of `C`.
pub fn clocked<C: Clocked>(flags: Flags) -> Fmu3 {
    Fmu3::co_simulation(&clocked_instantiation_token::<C>(), flags)
        .unwrap_or_else(|log| panic!("instantiated: {:?}", log.entries()))
}

pub fn set_clock(c: &Fmu3, clock: u32, active: bool) -> fmi3Status {
    // SAFETY: a live instance and one-element arrays.
    unsafe { fmi3SetClock(c.instance, [clock].as_ptr(), 1, [u8::from(active)].as_ptr()) }
}

pub fn enter_event_mode(c: &Fmu3) -> fmi3Status {
    // SAFETY: a live instance.
    unsafe { fmi3EnterEventMode(c.instance) }
}

pub fn enter_step_mode(c: &Fmu3) -> fmi3Status {
    // SAFETY: a live instance.
    unsafe { fmi3EnterStepMode(c.instance) }
}

/// The Event Mode master: the plant (plain 3.0) and the clocked controller `C`, the
/// controller's `u` at each tick as bits.
pub fn event_mode_loop<C: Clocked>(steps: usize, h: f64) -> Vec<u64> {
    use hdd_servo_fmu::models::plant::PlantFmu;
    let plant = Fmu3::plain::<PlantFmu>().initialized(0.0);
    let controller = clocked::<C>(EVENT_MODE).initialized(0.0);
    let clock = C::CLOCK.value_reference;
    let [px, pv, pu, cx, cv, cu] = loop_wiring::<C>();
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

/// An FMI 3.0 instance made through the exported functions, freed on drop.
pub struct Fmu3 {
    pub instance: fmi3Instance,
    pub log: Box<Log>,
}

/// How to instantiate.
#[derive(Debug, Clone, Copy)]
pub struct Flags {
    pub logging_on: bool,
    pub event_mode_used: bool,
    pub early_return_allowed: bool,
}

impl Flags {
    pub const PLAIN: Flags = Flags {
        logging_on: false,
        event_mode_used: false,
        early_return_allowed: false,
    };
}

impl Fmu3 {
    /// A co-simulation instance of the FMU whose token is `token`, or the log of the refusal.
    pub fn co_simulation(token: &str, flags: Flags) -> Result<Fmu3, Box<Log>> {
        let log = Box::<Log>::default();
        let name = CString::new("instance").unwrap();
        let token = CString::new(token).unwrap();
        // SAFETY: valid strings, a live log as environment, the recording callback.
        let instance = unsafe {
            fmi3InstantiateCoSimulation(
                name.as_ptr(),
                token.as_ptr(),
                ptr::null(),
                fmi3False,
                u8::from(flags.logging_on),
                u8::from(flags.event_mode_used),
                u8::from(flags.early_return_allowed),
                ptr::null(),
                0,
                (&*log as *const Log).cast_mut().cast(),
                Some(record),
                None,
            )
        };
        if instance.is_null() {
            Err(log)
        } else {
            Ok(Fmu3 { instance, log })
        }
    }

    /// A plain co-simulation instance of the entry of `registry` whose token is `token`.
    pub fn from_registry(
        registry: &[hdd_servo_fmu::fmi::registry::ModelEntry],
        token: &str,
    ) -> Fmu3 {
        let log = Box::<Log>::default();
        let name = CString::new("instance").unwrap();
        let token = CString::new(token).unwrap();
        let instantiation = Instantiation {
            instance_name: name.as_ptr(),
            token: token.as_ptr(),
            resource_path: ptr::null(),
            visible: fmi3False,
            logging_on: fmi3False,
            environment: (&*log as *const Log).cast_mut().cast(),
            log_message: Some(record),
        };
        let options = hdd_servo_fmu::fmi3::instance::Options {
            interface: hdd_servo_fmu::fmi::state::Interface::CoSimulation,
            event_mode_used: false,
            early_return_allowed: false,
        };
        let call = hdd_servo_fmu::fmi3::state::Call3::InstantiateCoSimulation;
        // SAFETY: valid strings, a live log as environment, the recording callback.
        let instance = unsafe { instantiate_from(registry, call, instantiation, options) };
        assert!(!instance.is_null(), "{:?}", log.entries());
        Fmu3 { instance, log }
    }

    /// A plain co-simulation instance of `M`.
    pub fn plain<M: Model>() -> Fmu3 {
        Self::co_simulation(&instantiation_token::<M>(), Flags::PLAIN)
            .unwrap_or_else(|log| panic!("instantiated: {:?}", log.entries()))
    }

    /// A Model Exchange instance of `M`, or the log.
    pub fn model_exchange<M: Model>() -> Result<Fmu3, Box<Log>> {
        let log = Box::<Log>::default();
        let name = CString::new("instance").unwrap();
        let token = CString::new(instantiation_token::<M>()).unwrap();
        // SAFETY: valid strings, a live log as environment, the recording callback.
        let instance = unsafe {
            fmi3InstantiateModelExchange(
                name.as_ptr(),
                token.as_ptr(),
                ptr::null(),
                fmi3False,
                fmi3False,
                (&*log as *const Log).cast_mut().cast(),
                Some(record),
            )
        };
        if instance.is_null() {
            Err(log)
        } else {
            Ok(Fmu3 { instance, log })
        }
    }

    pub fn enter_init(&self, start: f64) -> fmi3Status {
        // SAFETY: a live instance.
        unsafe { fmi3EnterInitializationMode(self.instance, 0, 0.0, start, 0, 0.0) }
    }

    pub fn exit_init(&self) -> fmi3Status {
        // SAFETY: a live instance.
        unsafe { fmi3ExitInitializationMode(self.instance) }
    }

    /// Through initialisation at `start`, every call OK.
    pub fn initialized(self, start: f64) -> Fmu3 {
        assert_eq!(self.enter_init(start), fmi3OK);
        assert_eq!(self.exit_init(), fmi3OK, "{:?}", self.log.entries());
        self
    }

    pub fn get_f64(&self, vr: &[ValueReference], n_values: usize) -> (fmi3Status, Vec<f64>) {
        let mut values = vec![f64::NAN; n_values];
        // SAFETY: arrays of the lengths given.
        let status = unsafe {
            fmi3GetFloat64(
                self.instance,
                vr.as_ptr(),
                vr.len(),
                values.as_mut_ptr(),
                values.len(),
            )
        };
        (status, values)
    }

    pub fn set_f64(&self, vr: &[ValueReference], values: &[f64]) -> fmi3Status {
        // SAFETY: arrays of the lengths given.
        unsafe {
            fmi3SetFloat64(
                self.instance,
                vr.as_ptr(),
                vr.len(),
                values.as_ptr(),
                values.len(),
            )
        }
    }

    pub fn set_i32(&self, vr: &[ValueReference], values: &[i32]) -> fmi3Status {
        // SAFETY: arrays of the lengths given.
        unsafe {
            fmi3SetInt32(
                self.instance,
                vr.as_ptr(),
                vr.len(),
                values.as_ptr(),
                values.len(),
            )
        }
    }

    pub fn set_u64(&self, vr: &[ValueReference], values: &[u64]) -> fmi3Status {
        // SAFETY: arrays of the lengths given.
        unsafe {
            fmi3SetUInt64(
                self.instance,
                vr.as_ptr(),
                vr.len(),
                values.as_ptr(),
                values.len(),
            )
        }
    }

    /// `fmi3DoStep`: the status, `earlyReturn` and `lastSuccessfulTime`.
    pub fn step(&self, t: f64, h: f64) -> (fmi3Status, bool, f64) {
        let (mut event, mut terminate, mut early, mut last) = (9u8, 9u8, 9u8, f64::NAN);
        // SAFETY: a live instance and writable out-arguments.
        let status = unsafe {
            fmi3DoStep(
                self.instance,
                t,
                h,
                fmi3True,
                &mut event,
                &mut terminate,
                &mut early,
                &mut last,
            )
        };
        if status == fmi3OK {
            assert_eq!((event, terminate), (0, 0), "no event, no termination");
        }
        (status, early != 0, last)
    }

    /// `fmi3UpdateDiscreteStates`: the status and the next event time, if defined.
    pub fn update(&self) -> (fmi3Status, Option<f64>) {
        let mut flags = [9u8; 5];
        let mut next = f64::NAN;
        // SAFETY: a live instance and writable out-arguments.
        let status = unsafe {
            let [a, b, c, d, e] = &mut flags;
            fmi3UpdateDiscreteStates(self.instance, a, b, c, d, e, &mut next)
        };
        (status, (flags[4] != 0).then_some(next))
    }

    pub fn terminate(&self) -> fmi3Status {
        // SAFETY: a live instance.
        unsafe { fmi3Terminate(self.instance) }
    }
}

impl Drop for Fmu3 {
    fn drop(&mut self) {
        // SAFETY: the instance is live and not used after this.
        unsafe { fmi3FreeInstance(self.instance) }
    }
}

//! Shared by the `ffi_*` tests: a logger that records into a per-test buffer, small test
//! models, and a thin safe wrapper over the exported C functions.

#![allow(dead_code)]

use hdd_servo_fmu::fmi::exports::*;
use hdd_servo_fmu::fmi::model::{
    Access, Causality, Model, ModelError, Setter, ValueReference, Variability, Variable,
};
use hdd_servo_fmu::fmi::registry::ModelEntry;
use hdd_servo_fmu::fmi::types::*;
use hdd_servo_fmu::integrator::IntegrationError;
use hdd_servo_fmu::params::{check, Rule};
use serde::{Deserialize, Serialize};
use std::ffi::{c_char, c_void, CStr, CString};
use std::ptr;
use std::sync::Mutex;

/// One logger call as the FMU made it.
#[derive(Debug, Clone)]
pub struct Entry {
    pub instance: String,
    pub status: fmi2Status,
    pub category: String,
    /// The `message` argument as passed: the text with `%` as `%%` and `#` as `##`.
    pub raw: String,
    /// The text a logger shows, the escapes undone.
    pub message: String,
}

/// Undoes the FMU's message escapes (`%%` → `%`, `##` → `#`), as a printf-style logger and
/// the standard's `#` rule read them; `None` if a `%` or `#` stands alone.
pub fn unescape(raw: &str) -> Option<String> {
    let mut text = String::with_capacity(raw.len());
    let mut chars = raw.chars();
    while let Some(c) = chars.next() {
        if (c == '%' || c == '#') && chars.next() != Some(c) {
            return None;
        }
        text.push(c);
    }
    Some(text)
}

/// The messages of one test's instances (reached through `componentEnvironment`).
#[derive(Debug, Default)]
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

    /// Messages containing `needle`.
    pub fn matching(&self, needle: &str) -> Vec<Entry> {
        self.entries()
            .into_iter()
            .filter(|e| e.message.contains(needle))
            .collect()
    }

    pub fn last(&self) -> Option<Entry> {
        self.entries().last().cloned()
    }

    pub fn callbacks(&self, with_logger: bool) -> fmi2CallbackFunctions {
        let record: extern "C" fn(
            fmi2ComponentEnvironment,
            fmi2String,
            fmi2Status,
            fmi2String,
            fmi2String,
        ) = record;
        fmi2CallbackFunctions {
            // SAFETY: this logger reads only the five fixed arguments, as a logger that
            // ignores the variadic part does (FMI.jl's, for one), and the FMU passes none. On
            // the System V x86-64 and AAPCS64 (non-Apple) ABIs a variadic call passes its
            // fixed arguments in the same registers as a non-variadic call, so a non-variadic
            // callee reads them (Rust cannot define a variadic function on stable). The test
            // crates are only built for such targets, see the `cfg` at the top of each.
            logger: with_logger.then(|| unsafe { std::mem::transmute(record) }),
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: ptr::from_ref(self).cast_mut().cast::<c_void>(),
        }
    }
}

extern "C" fn record(
    environment: fmi2ComponentEnvironment,
    instance: fmi2String,
    status: fmi2Status,
    category: fmi2String,
    message: fmi2String,
) {
    let text = |p: *const c_char| {
        if p.is_null() {
            "<NULL>".to_owned()
        } else {
            // SAFETY: the FMU passes NUL-terminated strings valid for this call.
            unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
        }
    };
    // SAFETY: the environment is the `Log` the test put into the callbacks; it outlives
    // every instance made with them.
    let log = unsafe { &*environment.cast::<Log>() };
    let raw = text(message);
    let entry = Entry {
        instance: text(instance),
        status,
        category: text(category),
        // A lone `%` or `#` would be a bug in the FMU's escaping: kept visible, and the
        // logging test checks that it never happens.
        message: unescape(&raw).unwrap_or_else(|| format!("<unescaped> {raw}")),
        raw,
    };
    log.entries.lock().unwrap().push(entry);
}

/// The value reference of `M`'s variable `name`.
pub fn vr_named<M: Model>(name: &str) -> u32 {
    M::variables()
        .iter()
        .find(|v| v.name == name)
        .unwrap_or_else(|| panic!("{} has no `{name}`", M::MODEL_IDENTIFIER))
        .value_reference
}

/// Sets every parameter of the plant FMU (before initialisation) to `p`'s values.
pub fn set_plant_params(fmu: &Fmu, p: &hdd_servo_fmu::plant::PlantParams) {
    use hdd_servo_fmu::models::plant::PlantFmu;
    for (name, value) in [
        ("m", p.mass),
        ("sigma0", p.sigma0),
        ("sigma1", p.sigma1),
        ("sigma2", p.sigma2),
        ("fc", p.coulomb),
        ("fs", p.stiction),
        ("vs", p.stribeck_velocity),
        ("kappa", p.kappa),
        ("d_amp", p.disturbance_amplitude),
        ("d_omega", p.disturbance_omega),
    ] {
        let status = fmu.set_real(vr_named::<PlantFmu>(name), value);
        assert_eq!(status, fmi2OK, "{name} = {value}: {:?}", fmu.log.last());
    }
}

// ---------------------------------------------------------------------------------------
// Test models

/// `dx/dt = gain·u + bias`, with knobs to make it fail or panic.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Ramp {
    gain: f64,
    bias: f64,
    x_start: f64,
    mode: i32,
    frozen: bool,
    panic_at: i32,
    u: f64,
    fail: bool,
    x: f64,
    steps: i32,
}

pub mod vr {
    pub const GAIN: u32 = 1;
    pub const BIAS: u32 = 2;
    pub const X_START: u32 = 3;
    pub const MODE: u32 = 4;
    pub const REVISION: u32 = 5;
    pub const U: u32 = 10;
    pub const FAIL: u32 = 11;
    pub const X: u32 = 20;
    pub const STEPS: u32 = 21;
    pub const DOUBLED: u32 = 22;
    pub const FROZEN: u32 = 30;
    pub const PANIC_AT: u32 = 31;
    /// No variable has it.
    pub const NONE: u32 = 15;
}

const fn real<M>(
    name: &'static str,
    value_reference: ValueReference,
    causality: Causality,
    variability: Variability,
    get: fn(&M) -> f64,
    set: Option<Setter<M, f64>>,
) -> Variable<M> {
    Variable {
        name,
        value_reference,
        description: "test variable",
        causality,
        variability,
        unit: None,
        access: Access::Real { get, set },
        depends_on: &[],
    }
}

static RAMP_VARIABLES: [Variable<Ramp>; 12] = [
    real(
        "gain",
        vr::GAIN,
        Causality::Parameter,
        Variability::Fixed,
        |m| m.gain,
        Some(|m, v| {
            check("gain", v, Rule::Positive)?;
            m.gain = v;
            Ok(())
        }),
    ),
    real(
        "bias",
        vr::BIAS,
        Causality::Parameter,
        Variability::Tunable,
        |m| m.bias,
        Some(|m, v| {
            check("bias", v, Rule::Finite)?;
            m.bias = v;
            Ok(())
        }),
    ),
    real(
        "x_start",
        vr::X_START,
        Causality::Parameter,
        Variability::Fixed,
        |m| m.x_start,
        Some(|m, v| {
            m.x_start = v;
            Ok(())
        }),
    ),
    Variable {
        name: "mode",
        value_reference: vr::MODE,
        description: "0 or 1 run; 2 makes initialization fail",
        causality: Causality::Parameter,
        variability: Variability::Fixed,
        unit: None,
        access: Access::Integer {
            get: |m| m.mode,
            set: Some(|m, v| {
                check("mode", f64::from(v), Rule::Within(0.0, 2.0))?;
                m.mode = v;
                Ok(())
            }),
        },
        depends_on: &[],
    },
    real(
        "revision",
        vr::REVISION,
        Causality::Parameter,
        Variability::Fixed,
        |_| 3.0,
        None,
    ),
    real(
        "u",
        vr::U,
        Causality::Input,
        Variability::Continuous,
        |m| m.u,
        Some(|m, v| {
            m.u = v;
            Ok(())
        }),
    ),
    Variable {
        name: "fail",
        value_reference: vr::FAIL,
        description: "makes the next step fail",
        causality: Causality::Input,
        variability: Variability::Discrete,
        unit: None,
        access: Access::Boolean {
            get: |m| m.fail,
            set: Some(|m, v| {
                m.fail = v;
                Ok(())
            }),
        },
        depends_on: &[],
    },
    real(
        "x",
        vr::X,
        Causality::Output,
        Variability::Continuous,
        |m| m.x,
        None,
    ),
    Variable {
        name: "steps",
        value_reference: vr::STEPS,
        description: "steps taken",
        causality: Causality::Output,
        variability: Variability::Discrete,
        unit: None,
        access: Access::Integer {
            get: |m| m.steps,
            set: None,
        },
        depends_on: &[],
    },
    real(
        "doubled",
        vr::DOUBLED,
        Causality::Local,
        Variability::Continuous,
        |m| 2.0 * m.x,
        Some(|m, v| {
            m.x = v / 2.0;
            Ok(())
        }),
    ),
    Variable {
        name: "frozen",
        value_reference: vr::FROZEN,
        description: "holds x",
        causality: Causality::Parameter,
        variability: Variability::Tunable,
        unit: None,
        access: Access::Boolean {
            get: |m| m.frozen,
            set: Some(|m, v| {
                m.frozen = v;
                Ok(())
            }),
        },
        depends_on: &[],
    },
    Variable {
        name: "panic_at",
        value_reference: vr::PANIC_AT,
        description: "the step count at which do_step panics (-1: never)",
        causality: Causality::Parameter,
        variability: Variability::Tunable,
        unit: None,
        access: Access::Integer {
            get: |m| m.panic_at,
            set: Some(|m, v| {
                m.panic_at = v;
                Ok(())
            }),
        },
        depends_on: &[],
    },
];

impl Model for Ramp {
    const MODEL_IDENTIFIER: &'static str = "TestRamp";
    const DESCRIPTION: &'static str = "dx/dt = gain*u + bias";

    fn variables() -> &'static [Variable<Self>] {
        &RAMP_VARIABLES
    }

    fn new() -> Self {
        Self {
            gain: 1.0,
            bias: 0.0,
            x_start: 0.0,
            mode: 0,
            frozen: false,
            panic_at: -1,
            u: 0.0,
            fail: false,
            x: 0.0,
            steps: 0,
        }
    }

    fn initialize(&mut self, _start_time: f64, _tolerance: Option<f64>) -> Result<(), ModelError> {
        if self.mode == 2 {
            check("mode", 2.0, Rule::Within(0.0, 1.0))?;
        }
        self.x = self.x_start;
        Ok(())
    }

    fn do_step(&mut self, t: f64, h: f64) -> Result<(), ModelError> {
        if self.steps == self.panic_at {
            panic!("test model panics at step {}", self.steps);
        }
        if self.fail {
            return Err(IntegrationError::NonFinite { t }.into());
        }
        if !self.frozen {
            self.x += (self.gain * self.u + self.bias) * h;
        }
        self.steps += 1;
        Ok(())
    }

    fn documentation() -> &'static str {
        "test model"
    }
}

/// A second model, so that states and GUIDs have something foreign to be checked against.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Counter {
    n: i32,
}

static COUNTER_VARIABLES: [Variable<Counter>; 1] = [Variable {
    name: "n",
    value_reference: 1,
    description: "steps taken",
    causality: Causality::Output,
    variability: Variability::Discrete,
    unit: None,
    access: Access::Integer {
        get: |m| m.n,
        set: None,
    },
    depends_on: &[],
}];

impl Model for Counter {
    const MODEL_IDENTIFIER: &'static str = "TestCounter";
    const DESCRIPTION: &'static str = "counts steps";

    fn variables() -> &'static [Variable<Self>] {
        &COUNTER_VARIABLES
    }

    fn new() -> Self {
        Self { n: 0 }
    }

    fn initialize(&mut self, _: f64, _: Option<f64>) -> Result<(), ModelError> {
        Ok(())
    }

    fn do_step(&mut self, _: f64, _: f64) -> Result<(), ModelError> {
        self.n += 1;
        Ok(())
    }

    fn documentation() -> &'static str {
        "test model"
    }
}

/// A model whose table repeats a value reference: it must not instantiate.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Broken;

static BROKEN_VARIABLES: [Variable<Broken>; 2] = [
    real(
        "a",
        7,
        Causality::Output,
        Variability::Continuous,
        |_| 0.0,
        None,
    ),
    real(
        "b",
        7,
        Causality::Output,
        Variability::Continuous,
        |_| 1.0,
        None,
    ),
];

impl Model for Broken {
    const MODEL_IDENTIFIER: &'static str = "TestBroken";
    const DESCRIPTION: &'static str = "duplicate value references";

    fn variables() -> &'static [Variable<Self>] {
        &BROKEN_VARIABLES
    }

    fn new() -> Self {
        Self
    }

    fn initialize(&mut self, _: f64, _: Option<f64>) -> Result<(), ModelError> {
        Ok(())
    }

    fn do_step(&mut self, _: f64, _: f64) -> Result<(), ModelError> {
        Ok(())
    }

    fn documentation() -> &'static str {
        "test model"
    }
}

pub static TEST_REGISTRY: &[ModelEntry] = &[
    ModelEntry::of::<Ramp>(),
    ModelEntry::of::<Counter>(),
    ModelEntry::of::<Broken>(),
];

// ---------------------------------------------------------------------------------------
// A thin safe wrapper; every method is one exported call.

/// One instance with its own log. Freed on drop.
pub struct Fmu {
    pub c: fmi2Component,
    pub log: Box<Log>,
}

impl Fmu {
    /// An instance of `M` made through `instantiate_from` over the test registry.
    pub fn test<M: Model>(name: &str) -> Fmu {
        Self::try_new(
            TEST_REGISTRY,
            &hdd_servo_fmu::fmi::model::guid::<M>(),
            name,
            false,
        )
        .expect("instantiates")
    }

    pub fn ramp() -> Fmu {
        Self::test::<Ramp>("ramp")
    }

    /// A co-simulation instance of a model of this library, through the exported
    /// `fmi2Instantiate`.
    pub fn product<M: Model>(name: &str) -> Fmu {
        Self::product_as::<M>(fmi2CoSimulation, name)
    }

    /// An instance of `M` for `fmu_type`, through the exported `fmi2Instantiate`.
    pub fn product_as<M: Model>(fmu_type: fmi2Type, name: &str) -> Fmu {
        Self::try_product_as::<M>(fmu_type, name)
            .unwrap_or_else(|log| panic!("{:?}", log.entries()))
    }

    /// `Err(log)` if the exported `fmi2Instantiate` returned NULL for `M` and `fmu_type`.
    pub fn try_product_as<M: Model>(fmu_type: fmi2Type, name: &str) -> Result<Fmu, Box<Log>> {
        let log = Box::<Log>::default();
        let functions = log.callbacks(true);
        let name = CString::new(name).unwrap();
        let guid = CString::new(hdd_servo_fmu::fmi::model::guid::<M>()).unwrap();
        // SAFETY: valid strings and callbacks for the duration of the call.
        let c = unsafe {
            fmi2Instantiate(
                name.as_ptr(),
                fmu_type,
                guid.as_ptr(),
                ptr::null(),
                &functions,
                fmi2False,
                fmi2False,
            )
        };
        if c.is_null() {
            Err(log)
        } else {
            Ok(Fmu { c, log })
        }
    }

    /// `Err(log)` if instantiation returned NULL.
    pub fn try_new(
        registry: &[ModelEntry],
        guid: &str,
        name: &str,
        logging_on: bool,
    ) -> Result<Fmu, Box<Log>> {
        let log = Box::<Log>::default();
        let functions = log.callbacks(true);
        let name = CString::new(name).unwrap();
        let guid = CString::new(guid).unwrap();
        // SAFETY: valid strings and callbacks for the duration of the call.
        let c = unsafe {
            instantiate_from(
                registry,
                name.as_ptr(),
                fmi2CoSimulation,
                guid.as_ptr(),
                ptr::null(),
                &functions,
                fmi2False,
                if logging_on { fmi2True } else { fmi2False },
            )
        };
        if c.is_null() {
            Err(log)
        } else {
            Ok(Fmu { c, log })
        }
    }

    /// Set up, initialised, ready to step at `start`.
    pub fn initialized(self, start: f64, stop: Option<f64>) -> Fmu {
        assert_eq!(self.setup(start, stop), fmi2OK);
        assert_eq!(self.enter_init(), fmi2OK);
        assert_eq!(self.exit_init(), fmi2OK, "{:?}", self.log.entries());
        self
    }

    pub fn setup(&self, start: f64, stop: Option<f64>) -> fmi2Status {
        // SAFETY: a live instance.
        unsafe {
            fmi2SetupExperiment(
                self.c,
                fmi2False,
                0.0,
                start,
                stop.is_some().into(),
                stop.unwrap_or(0.0),
            )
        }
    }

    pub fn enter_init(&self) -> fmi2Status {
        // SAFETY: a live instance.
        unsafe { fmi2EnterInitializationMode(self.c) }
    }

    pub fn exit_init(&self) -> fmi2Status {
        // SAFETY: a live instance.
        unsafe { fmi2ExitInitializationMode(self.c) }
    }

    pub fn step(&self, t: f64, h: f64) -> fmi2Status {
        // SAFETY: a live instance.
        unsafe { fmi2DoStep(self.c, t, h, fmi2True) }
    }

    pub fn terminate(&self) -> fmi2Status {
        // SAFETY: a live instance.
        unsafe { fmi2Terminate(self.c) }
    }

    pub fn reset(&self) -> fmi2Status {
        // SAFETY: a live instance.
        unsafe { fmi2Reset(self.c) }
    }

    pub fn set_real(&self, vr: u32, value: f64) -> fmi2Status {
        // SAFETY: one-element arrays.
        unsafe { fmi2SetReal(self.c, &vr, 1, &value) }
    }

    pub fn set_reals(&self, vr: &[u32], value: &[f64]) -> fmi2Status {
        assert_eq!(vr.len(), value.len());
        // SAFETY: arrays of the given length.
        unsafe { fmi2SetReal(self.c, vr.as_ptr(), vr.len(), value.as_ptr()) }
    }

    pub fn real(&self, vr: u32) -> f64 {
        let mut value = f64::NAN;
        // SAFETY: one-element arrays.
        let status = unsafe { fmi2GetReal(self.c, &vr, 1, &mut value) };
        assert_eq!(status, fmi2OK, "get {vr}: {:?}", self.log.last());
        value
    }

    pub fn reals(&self, vr: &[u32]) -> Vec<f64> {
        let mut value = vec![f64::NAN; vr.len()];
        // SAFETY: arrays of the given length.
        let status = unsafe { fmi2GetReal(self.c, vr.as_ptr(), vr.len(), value.as_mut_ptr()) };
        assert_eq!(status, fmi2OK, "{:?}", self.log.last());
        value
    }

    pub fn set_integer(&self, vr: u32, value: i32) -> fmi2Status {
        // SAFETY: one-element arrays.
        unsafe { fmi2SetInteger(self.c, &vr, 1, &value) }
    }

    pub fn integer(&self, vr: u32) -> i32 {
        let mut value = i32::MIN;
        // SAFETY: one-element arrays.
        let status = unsafe { fmi2GetInteger(self.c, &vr, 1, &mut value) };
        assert_eq!(status, fmi2OK, "{:?}", self.log.last());
        value
    }

    pub fn set_boolean(&self, vr: u32, value: bool) -> fmi2Status {
        let value: fmi2Boolean = value.into();
        // SAFETY: one-element arrays.
        unsafe { fmi2SetBoolean(self.c, &vr, 1, &value) }
    }

    pub fn boolean(&self, vr: u32) -> bool {
        let mut value = -1;
        // SAFETY: one-element arrays.
        let status = unsafe { fmi2GetBoolean(self.c, &vr, 1, &mut value) };
        assert_eq!(status, fmi2OK, "{:?}", self.log.last());
        assert!(value == fmi2True || value == fmi2False);
        value == fmi2True
    }

    /// A new FMU state (the caller frees it).
    pub fn get_state(&self) -> fmi2FMUstate {
        let mut state: fmi2FMUstate = ptr::null_mut();
        // SAFETY: a writable slot holding NULL.
        let status = unsafe { fmi2GetFMUstate(self.c, &mut state) };
        assert_eq!(status, fmi2OK, "{:?}", self.log.last());
        assert!(!state.is_null());
        state
    }

    pub fn set_state(&self, state: fmi2FMUstate) -> fmi2Status {
        // SAFETY: a state from `get_state` (or NULL, which the FMU refuses).
        unsafe { fmi2SetFMUstate(self.c, state) }
    }

    pub fn free_state(&self, state: &mut fmi2FMUstate) -> fmi2Status {
        // SAFETY: a writable slot holding NULL or a live state.
        unsafe { fmi2FreeFMUstate(self.c, state) }
    }

    pub fn serialize(&self, state: fmi2FMUstate) -> Vec<u8> {
        let mut size = 0usize;
        // SAFETY: a live state and a writable size.
        let status = unsafe { fmi2SerializedFMUstateSize(self.c, state, &mut size) };
        assert_eq!(status, fmi2OK, "{:?}", self.log.last());
        let mut bytes = vec![0u8; size];
        // SAFETY: a buffer of `size` bytes.
        let status =
            unsafe { fmi2SerializeFMUstate(self.c, state, bytes.as_mut_ptr().cast(), size) };
        assert_eq!(status, fmi2OK, "{:?}", self.log.last());
        bytes
    }

    /// `(status, state)`: the state is NULL unless the call succeeded.
    pub fn deserialize(&self, bytes: &[u8]) -> (fmi2Status, fmi2FMUstate) {
        let mut state: fmi2FMUstate = ptr::null_mut();
        // SAFETY: a buffer of `bytes.len()` bytes and a writable slot.
        let status = unsafe {
            fmi2DeSerializeFMUstate(self.c, bytes.as_ptr().cast(), bytes.len(), &mut state)
        };
        (status, state)
    }

    /// Whether the last message is an error of `function` containing `needle`.
    pub fn logged_error(&self, function: &str, needle: &str) -> bool {
        self.log.last().is_some_and(|e| {
            e.status >= fmi2Error
                && e.category == "logStatusError"
                && e.message.starts_with(&format!("{function}: "))
                && e.message.contains(needle)
        })
    }
}

impl Fmu {
    /// Frees the instance and hands back its log (which must outlive the instance).
    pub fn free(self) -> Box<Log> {
        let this = std::mem::ManuallyDrop::new(self);
        // SAFETY: the instance is live and not used again; `this` is never dropped, so the
        // log is moved out exactly once.
        unsafe {
            fmi2FreeInstance(this.c);
            ptr::read(&this.log)
        }
    }
}

impl Drop for Fmu {
    fn drop(&mut self) {
        // SAFETY: the instance is live and not used again.
        unsafe { fmi2FreeInstance(self.c) };
    }
}

/// The plant with a controller `C`, sampled-data, through the C functions: `x`, `u` of each
/// step as bits.
pub fn closed_loop_bits<C: Model>(steps: usize, step: f64) -> Vec<[u64; 2]> {
    let plant =
        Fmu::product::<hdd_servo_fmu::models::plant::PlantFmu>("plant").initialized(0.0, None);
    let controller = Fmu::product::<C>("controller").initialized(0.0, None);
    let (px, pv, pu) = (
        vr_named::<hdd_servo_fmu::models::plant::PlantFmu>("x"),
        vr_named::<hdd_servo_fmu::models::plant::PlantFmu>("v"),
        vr_named::<hdd_servo_fmu::models::plant::PlantFmu>("u"),
    );
    let (cx, cv, cu) = (vr_named::<C>("x"), vr_named::<C>("v"), vr_named::<C>("u"));
    (0..steps)
        .map(|k| {
            let t = k as f64 * step;
            let measured = plant.reals(&[px, pv]);
            assert_eq!(controller.set_reals(&[cx, cv], &measured), fmi2OK);
            let u = controller.real(cu);
            assert_eq!(plant.set_real(pu, u), fmi2OK);
            assert_eq!(controller.step(t, step), fmi2OK);
            assert_eq!(plant.step(t, step), fmi2OK, "{:?}", plant.log.last());
            [measured[0].to_bits(), u.to_bits()]
        })
        .collect()
}

//! No `fmi2OK` ever comes with a non-finite number: seeded random call sequences through the
//! exported C functions of every model of the registry (so a model added later is covered
//! without an edit here), in both interfaces a model offers, in every state, with the values
//! that break arithmetic (NaN, ±∞, ±1e300, ±1e12, denormals, zero, negatives).
//!
//! After every call: no panic reached the boundary, the status is one of the standard's, and
//! if it is `fmi2OK` every number the call wrote is finite. A `fmi2DoStep` that is refused with
//! `fmi2Discard` must leave the instance as it was: the same serialised state, and
//! `fmi2LastSuccessfulTime` at the step's start.
//!
//! `HDD_FINITENESS_SEQUENCES` sets the number of sequences per model and interface (default
//! 60, a few seconds); `HDD_FINITENESS_SEED` the seed. The totals are printed at the end.

#![cfg(not(all(target_arch = "aarch64", target_vendor = "apple")))]

mod common;

use common::Log;
use hdd_servo_fmu::fmi::exports::*;
use hdd_servo_fmu::fmi::model::Causality;
use hdd_servo_fmu::fmi::registry::{ModelEntry, VariableSummary};
use hdd_servo_fmu::fmi::types::*;
use hdd_servo_fmu::models::REGISTRY;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestCaseError, TestRng, TestRunner};
use std::ffi::CString;
use std::ptr;

/// The values an importer may pass that break arithmetic, large ones that parameters may
/// take, and some ordinary ones.
const EXTREMES: [f64; 22] = [
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    1e300,
    -1e300,
    1e12,
    -1e12,
    1e-320,
    -1e-320,
    f64::MIN_POSITIVE,
    1e49,
    -1e40,
    1e25,
    1e-49,
    -2e20,
    0.0,
    -0.0,
    -1.0,
    1.0,
    0.5,
    10.0,
    -3.5,
];

fn real() -> impl Strategy<Value = f64> {
    prop_oneof![
        3 => prop::sample::select(&EXTREMES[..]),
        1 => -100.0..100.0_f64,
        1 => (-320..300_i32, any::<bool>()).prop_map(|(e, neg)| {
            let v = 10f64.powi(e);
            if neg { -v } else { v }
        }),
    ]
}

/// One call; `usize` fields pick a variable (modulo the model's count).
#[derive(Debug, Clone)]
enum Op {
    Setup {
        start: f64,
    },
    EnterInit,
    ExitInit,
    SetReal(Vec<(usize, f64)>),
    /// A Real the model has a setter for (a parameter or an input).
    SetSettable(Vec<(usize, f64)>),
    SetInteger(usize, i32),
    SetBoolean(usize, bool),
    GetReal(Vec<usize>),
    GetAllReals,
    /// From the instance's time, with this step size (or an extreme one).
    Step(f64),
    SaveState,
    RestoreState,
    Serialize,
    Terminate,
    Reset,
    Directional(Vec<usize>, Vec<(usize, f64)>),
    // Model Exchange.
    SetTime(f64),
    SetStates(Vec<f64>),
    Derivatives,
    EventIndicators,
    States,
    ContinuousTimeMode,
    EventMode,
    NewDiscreteStates,
}

fn op() -> impl Strategy<Value = Op> {
    let index = || 0..64usize;
    prop_oneof![
        1 => real().prop_map(|start| Op::Setup { start }),
        2 => Just(Op::EnterInit),
        2 => Just(Op::ExitInit),
        2 => prop::collection::vec((index(), real()), 1..4).prop_map(Op::SetReal),
        8 => prop::collection::vec((index(), real()), 1..4).prop_map(Op::SetSettable),
        1 => (index(), -3..30_i32).prop_map(|(i, v)| Op::SetInteger(i, v)),
        1 => (index(), any::<bool>()).prop_map(|(i, b)| Op::SetBoolean(i, b)),
        3 => prop::collection::vec(index(), 1..5).prop_map(Op::GetReal),
        3 => Just(Op::GetAllReals),
        8 => prop_oneof![
            3 => (-5.0..-1.0_f64).prop_map(|e| 10f64.powf(e)),
            1 => real(),
        ]
        .prop_map(Op::Step),
        1 => Just(Op::SaveState),
        1 => Just(Op::RestoreState),
        1 => Just(Op::Serialize),
        1 => Just(Op::Terminate),
        1 => Just(Op::Reset),
        1 => (
            prop::collection::vec(index(), 1..3),
            prop::collection::vec((index(), real()), 1..3)
        )
            .prop_map(|(u, k)| Op::Directional(u, k)),
        1 => real().prop_map(Op::SetTime),
        2 => prop::collection::vec(real(), 3).prop_map(Op::SetStates),
        2 => Just(Op::Derivatives),
        1 => Just(Op::EventIndicators),
        1 => Just(Op::States),
        1 => Just(Op::ContinuousTimeMode),
        1 => Just(Op::EventMode),
        1 => Just(Op::NewDiscreteStates),
    ]
}

/// One instance of a registry entry and what the test knows of it.
struct Instance {
    c: fmi2Component,
    log: Box<Log>,
    variables: Vec<VariableSummary>,
    model_exchange: bool,
    /// Continuous states and event indicators (Model Exchange only).
    sizes: (usize, usize),
    saved: fmi2FMUstate,
    calls: u64,
    /// Steps refused with `fmi2Discard` (and checked to have changed nothing).
    discarded: u64,
}

impl Instance {
    fn new(entry: &ModelEntry, model_exchange: bool) -> Instance {
        let log = Box::<Log>::default();
        let functions = log.callbacks(true);
        let name = CString::new(format!("{} finiteness", entry.identifier)).unwrap();
        let guid = CString::new((entry.guid)()).unwrap();
        let fmu_type = if model_exchange {
            fmi2ModelExchange
        } else {
            fmi2CoSimulation
        };
        // SAFETY: valid strings and callbacks for the duration of the call.
        let c = unsafe {
            fmi2Instantiate(
                name.as_ptr(),
                fmu_type,
                guid.as_ptr(),
                ptr::null(),
                &functions,
                fmi2False,
                fmi2True,
            )
        };
        assert!(!c.is_null(), "{}: {:?}", entry.identifier, log.entries());
        Instance {
            c,
            log,
            variables: (entry.variables)(),
            model_exchange,
            sizes: entry.model_exchange_sizes.unwrap_or((0, 0)),
            saved: ptr::null_mut(),
            calls: 0,
            discarded: 0,
        }
    }

    fn of_type(&self, type_name: &str) -> Vec<&VariableSummary> {
        self.variables
            .iter()
            .filter(|v| v.type_name == type_name)
            .collect()
    }

    fn pick(&self, type_name: &str, i: usize) -> Option<u32> {
        let vars = self.of_type(type_name);
        (!vars.is_empty()).then(|| vars[i % vars.len()].value_reference)
    }

    fn pick_where(&self, i: usize, keep: impl Fn(&VariableSummary) -> bool) -> Option<u32> {
        let vars: Vec<_> = self.variables.iter().filter(|v| keep(v)).collect();
        (!vars.is_empty()).then(|| vars[i % vars.len()].value_reference)
    }

    /// `fmi2LastSuccessfulTime`, if the state allows asking.
    fn last_time(&mut self) -> Option<f64> {
        let mut t = f64::NAN;
        self.calls += 1;
        // SAFETY: a live instance and a writable slot.
        let status = unsafe { fmi2GetRealStatus(self.c, fmi2LastSuccessfulTime, &mut t) };
        (status == fmi2OK).then_some(t)
    }

    /// The instance's serialised state, if it serialises.
    fn bytes(&mut self) -> Option<Vec<u8>> {
        let mut state: fmi2FMUstate = ptr::null_mut();
        self.calls += 3;
        // SAFETY: a writable slot holding NULL; the state is freed below.
        unsafe {
            if fmi2GetFMUstate(self.c, &mut state) != fmi2OK {
                return None;
            }
            let mut size = 0;
            let mut out = None;
            if fmi2SerializedFMUstateSize(self.c, state, &mut size) == fmi2OK {
                let mut bytes = vec![0u8; size];
                if fmi2SerializeFMUstate(self.c, state, bytes.as_mut_ptr().cast(), size) == fmi2OK {
                    out = Some(bytes);
                }
            }
            fmi2FreeFMUstate(self.c, &mut state);
            out
        }
    }

    /// Runs `op`; an error names the broken property.
    fn apply(&mut self, op: &Op) -> Result<(), String> {
        let c = self.c;
        let reals_ok = |status: fmi2Status, values: &[f64], what: &str| {
            if status == fmi2OK && !values.iter().all(|v| v.is_finite()) {
                Err(format!("{what}: fmi2OK with {values:?}"))
            } else {
                Ok(())
            }
        };
        self.calls += 1;
        // SAFETY (every call below): a live instance and arrays of the lengths passed.
        let status = match op {
            Op::Setup { start } => unsafe { fmi2SetupExperiment(c, 0, 0.0, *start, 0, 0.0) },
            Op::EnterInit => unsafe { fmi2EnterInitializationMode(c) },
            Op::ExitInit => unsafe { fmi2ExitInitializationMode(c) },
            Op::SetReal(pairs) => {
                let (vr, value): (Vec<u32>, Vec<f64>) = pairs
                    .iter()
                    .filter_map(|&(i, v)| Some((self.pick("Real", i)?, v)))
                    .unzip();
                unsafe { fmi2SetReal(c, vr.as_ptr(), vr.len(), value.as_ptr()) }
            }
            Op::SetSettable(pairs) => {
                let (vr, value): (Vec<u32>, Vec<f64>) = pairs
                    .iter()
                    .filter_map(|&(i, v)| {
                        Some((
                            self.pick_where(i, |v| v.settable && v.type_name == "Real")?,
                            v,
                        ))
                    })
                    .unzip();
                unsafe { fmi2SetReal(c, vr.as_ptr(), vr.len(), value.as_ptr()) }
            }
            Op::SetInteger(i, v) => match self.pick("Integer", *i) {
                Some(vr) => unsafe { fmi2SetInteger(c, &vr, 1, v) },
                None => fmi2OK,
            },
            Op::SetBoolean(i, b) => match self.pick("Boolean", *i) {
                Some(vr) => unsafe { fmi2SetBoolean(c, &vr, 1, &i32::from(*b)) },
                None => fmi2OK,
            },
            Op::GetReal(picks) => {
                let vr: Vec<u32> = picks.iter().filter_map(|&i| self.pick("Real", i)).collect();
                let mut value = vec![0.25; vr.len()];
                let status = unsafe { fmi2GetReal(c, vr.as_ptr(), vr.len(), value.as_mut_ptr()) };
                reals_ok(status, &value, "fmi2GetReal")?;
                status
            }
            Op::GetAllReals => {
                let vr: Vec<u32> = self
                    .of_type("Real")
                    .iter()
                    .map(|v| v.value_reference)
                    .collect();
                let mut value = vec![0.25; vr.len()];
                let status = unsafe { fmi2GetReal(c, vr.as_ptr(), vr.len(), value.as_mut_ptr()) };
                reals_ok(status, &value, "fmi2GetReal of every Real")?;
                status
            }
            Op::Step(h) => {
                let Some(t) = self.last_time() else {
                    // Not in a state that steps: the call must be refused.
                    let status = unsafe { fmi2DoStep(c, 0.0, *h, fmi2True) };
                    return if status == fmi2OK && self.model_exchange {
                        Err("fmi2DoStep accepted in Model Exchange".into())
                    } else {
                        Ok(())
                    };
                };
                let before = self.bytes();
                let status = unsafe { fmi2DoStep(c, t, *h, fmi2True) };
                if status == fmi2Discard {
                    self.discarded += 1;
                    let after_time = self.last_time();
                    if after_time.map(f64::to_bits) != Some(t.to_bits()) {
                        return Err(format!(
                            "fmi2DoStep discarded, fmi2LastSuccessfulTime {after_time:?}, not {t}"
                        ));
                    }
                    if before.is_some() && self.bytes() != before {
                        return Err("a discarded fmi2DoStep changed the instance".into());
                    }
                }
                status
            }
            Op::SaveState => {
                if !self.saved.is_null() {
                    unsafe { fmi2FreeFMUstate(c, &mut self.saved) };
                }
                unsafe { fmi2GetFMUstate(c, &mut self.saved) }
            }
            Op::RestoreState => {
                if self.saved.is_null() {
                    fmi2OK
                } else {
                    unsafe { fmi2SetFMUstate(c, self.saved) }
                }
            }
            Op::Serialize => {
                if let Some(bytes) = self.bytes() {
                    let mut state: fmi2FMUstate = ptr::null_mut();
                    self.calls += 2;
                    let status = unsafe {
                        fmi2DeSerializeFMUstate(c, bytes.as_ptr().cast(), bytes.len(), &mut state)
                    };
                    if status != fmi2OK {
                        return Err(format!(
                            "a state this FMU serialized was refused: {:?}",
                            self.log.last()
                        ));
                    }
                    unsafe { fmi2FreeFMUstate(c, &mut state) };
                }
                fmi2OK
            }
            Op::Terminate => unsafe { fmi2Terminate(c) },
            Op::Reset => unsafe { fmi2Reset(c) },
            Op::Directional(unknowns, knowns) => {
                let u: Vec<u32> = unknowns
                    .iter()
                    .filter_map(|&i| self.pick_where(i, |v| v.causality == Causality::Output))
                    .collect();
                let (k, seed): (Vec<u32>, Vec<f64>) = knowns
                    .iter()
                    .filter_map(|&(i, s)| {
                        let vr = self.pick_where(i, |v| {
                            v.causality == Causality::Input && v.type_name == "Real"
                        })?;
                        Some((vr, s))
                    })
                    .unzip();
                let mut out = vec![0.25; u.len()];
                let status = unsafe {
                    fmi2GetDirectionalDerivative(
                        c,
                        u.as_ptr(),
                        u.len(),
                        k.as_ptr(),
                        k.len(),
                        seed.as_ptr(),
                        out.as_mut_ptr(),
                    )
                };
                reals_ok(status, &out, "fmi2GetDirectionalDerivative")?;
                status
            }
            Op::SetTime(t) => unsafe { fmi2SetTime(c, *t) },
            Op::SetStates(x) => {
                let n = self.sizes.0.min(x.len());
                unsafe { fmi2SetContinuousStates(c, x.as_ptr(), n) }
            }
            Op::Derivatives => {
                let mut dx = vec![0.25; self.sizes.0];
                let status = unsafe { fmi2GetDerivatives(c, dx.as_mut_ptr(), dx.len()) };
                reals_ok(status, &dx, "fmi2GetDerivatives")?;
                status
            }
            Op::EventIndicators => {
                let mut z = vec![0.25; self.sizes.1];
                let status = unsafe { fmi2GetEventIndicators(c, z.as_mut_ptr(), z.len()) };
                reals_ok(status, &z, "fmi2GetEventIndicators")?;
                status
            }
            Op::States => {
                let mut x = vec![0.25; self.sizes.0];
                let status = unsafe { fmi2GetContinuousStates(c, x.as_mut_ptr(), x.len()) };
                reals_ok(status, &x, "fmi2GetContinuousStates")?;
                status
            }
            Op::ContinuousTimeMode => unsafe { fmi2EnterContinuousTimeMode(c) },
            Op::EventMode => unsafe { fmi2EnterEventMode(c) },
            Op::NewDiscreteStates => {
                let mut info = fmi2EventInfo {
                    newDiscreteStatesNeeded: 0,
                    terminateSimulation: 0,
                    nominalsOfContinuousStatesChanged: 0,
                    valuesOfContinuousStatesChanged: 0,
                    nextEventTimeDefined: 0,
                    nextEventTime: 0.0,
                };
                unsafe { fmi2NewDiscreteStates(c, &mut info) }
            }
        };
        if !(fmi2OK..fmi2Fatal).contains(&status) {
            return Err(format!("{op:?} returned status {status}"));
        }
        if let Some(entry) = self
            .log
            .entries()
            .iter()
            .find(|e| e.message.contains("panic"))
        {
            return Err(format!("{op:?}: a panic reached the boundary: {entry:?}"));
        }
        if status != fmi2OK && self.log.entries().is_empty() {
            return Err(format!("{op:?} returned {status} and logged no reason"));
        }
        self.log.clear();
        Ok(())
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        // SAFETY: the instance and its saved state are live and not used again.
        unsafe {
            fmi2FreeFMUstate(self.c, &mut self.saved);
            fmi2FreeInstance(self.c);
        }
    }
}

fn env(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// What the sequences of one model and interface made.
#[derive(Default)]
struct Totals {
    sequences: u64,
    calls: u64,
    discarded_steps: u64,
}

fn run(entry: &ModelEntry, model_exchange: bool, sequences: u32, seed: u64) -> Totals {
    let config = Config {
        cases: sequences,
        failure_persistence: None,
        ..Config::default()
    };
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    key[8] = u8::from(model_exchange);
    for (k, b) in key[9..].iter_mut().zip(entry.identifier.bytes()) {
        *k = b;
    }
    let rng = TestRng::from_seed(RngAlgorithm::ChaCha, &key);
    let mut runner = TestRunner::new_with_rng(config, rng);
    let totals = std::cell::RefCell::new(Totals::default());
    // Each sequence starts in one of the three states a prefix reaches (instantiated; in
    // initialization with parameters set; initialised), then makes random calls.
    let prefix = (0..3u8, prop::collection::vec((0..64usize, real()), 0..6));
    let sequence = (prefix, prop::collection::vec(op(), 1..48));
    let result = runner.run(&sequence, |((depth, parameters), ops)| {
        let mut instance = Instance::new(entry, model_exchange);
        let mut start = Vec::new();
        if depth >= 1 {
            start.extend([Op::Setup { start: 0.0 }, Op::EnterInit]);
            start.push(Op::SetSettable(parameters));
        }
        if depth >= 2 {
            start.push(Op::ExitInit);
        }
        for (n, op) in start.iter().chain(&ops).enumerate() {
            if let Err(broken) = instance.apply(op) {
                return Err(TestCaseError::fail(format!(
                    "{} ({}), call {n}: {broken}",
                    entry.identifier,
                    if model_exchange { "ME" } else { "CS" }
                )));
            }
        }
        let mut totals = totals.borrow_mut();
        totals.sequences += 1;
        totals.calls += instance.calls;
        totals.discarded_steps += instance.discarded;
        Ok(())
    });
    if let Err(failure) = result {
        panic!("{failure}");
    }
    totals.into_inner()
}

#[test]
fn no_fmu_returns_ok_with_a_non_finite_number() {
    let sequences = u32::try_from(env("HDD_FINITENESS_SEQUENCES", 60)).unwrap_or(u32::MAX);
    let seed = env("HDD_FINITENESS_SEED", 16);
    let mut all = Totals::default();
    assert!(!REGISTRY.is_empty());
    for entry in REGISTRY {
        let interfaces: &[bool] = if entry.instantiate_model_exchange.is_some() {
            &[false, true]
        } else {
            &[false]
        };
        for &me in interfaces {
            let totals = run(entry, me, sequences, seed);
            all.sequences += totals.sequences;
            all.calls += totals.calls;
            all.discarded_steps += totals.discarded_steps;
        }
    }
    eprintln!(
        "finiteness: {} sequences, {} calls over {} models (seed {seed}), {} steps discarded \
         and checked to change nothing",
        all.sequences,
        all.calls,
        REGISTRY.len(),
        all.discarded_steps
    );
    assert!(all.calls > all.sequences, "the sequences made calls");
}

/// A step whose result overflows (gains at the edge of their range, measurements at 1e300)
/// is discarded and leaves the instance as it was; the importer then steps on with other
/// inputs from the same time.
#[test]
fn a_step_that_would_overflow_is_discarded_and_changes_nothing() {
    use common::{vr_named, Fmu};
    use hdd_servo_fmu::models::adaptive::AdaptiveFmu;
    type M = AdaptiveFmu;
    let fmu = Fmu::product::<M>("overflow");
    // The status categories, so that the Discard is logged.
    // SAFETY: a live instance; no category names.
    let status = unsafe { fmi2SetDebugLogging(fmu.c, fmi2True, 0, ptr::null()) };
    assert_eq!(status, fmi2OK);
    assert_eq!(fmu.setup(0.0, None), fmi2OK);
    assert_eq!(fmu.enter_init(), fmi2OK);
    assert_eq!(fmu.set_real(vr_named::<M>("k_sigma"), 1e49), fmi2OK);
    assert_eq!(fmu.exit_init(), fmi2OK);
    let (x, v) = (vr_named::<M>("x"), vr_named::<M>("v"));
    assert_eq!(fmu.step(0.0, 1e-3), fmi2OK);
    let state = fmu.get_state();
    let before = fmu.serialize(state);
    assert_eq!(fmu.set_reals(&[x, v], &[1e300, 1e300]), fmi2OK);
    let set = fmu.get_state();
    let with_inputs = fmu.serialize(set);
    assert_eq!(fmu.step(1e-3, 1e-3), fmi2Discard, "{:?}", fmu.log.last());
    let message = fmu.log.last().unwrap().message;
    assert!(
        message.starts_with("fmi2DoStep: the step to t = 0.002 would make `sigma_hat` -inf"),
        "{message}"
    );
    let after = fmu.get_state();
    assert_eq!(
        fmu.serialize(after),
        with_inputs,
        "the discarded step changed nothing"
    );
    let mut t = f64::NAN;
    // SAFETY: a live instance and a writable slot.
    let status = unsafe { fmi2GetRealStatus(fmu.c, fmi2LastSuccessfulTime, &mut t) };
    assert_eq!((status, t), (fmi2OK, 1e-3));
    // The importer retries from the same point with other inputs.
    assert_eq!(fmu.set_reals(&[x, v], &[0.1, 0.2]), fmi2OK);
    assert_eq!(fmu.step(1e-3, 1e-3), fmi2OK, "{:?}", fmu.log.last());
    assert_eq!(fmu.set_state(state), fmi2OK);
    let restored = fmu.get_state();
    assert_eq!(fmu.serialize(restored), before);
    let mut states = [state, set, after, restored];
    for s in &mut states {
        assert_eq!(fmu.free_state(s), fmi2OK);
    }
}

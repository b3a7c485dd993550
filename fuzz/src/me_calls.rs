//! Target `me_calls`: random sequences of FMI 2.0 Model Exchange calls with random arguments
//! on two Model Exchange instances of the plant (and one co-simulation instance, whose
//! states must not restore into them), through the exported C functions.
//!
//! A shadow of the standard's Model Exchange state machine (§3.2.3, written here from the
//! standard, not taken from `src/fmi/state.rs`) predicts which calls must be refused.
//! Invariants: no panic (none escapes, none is caught at the boundary either), every status
//! is a valid non-fatal one, a refused call logs why, a call the state forbids is refused
//! with "illegal call sequence", NULL arrays and `nx ≠ 3` are refused, a non-finite time or
//! state is refused, and no NaN or Inf in states, derivatives, nominals, event indicators,
//! directional derivatives or Real outputs after an OK status.

use crate::common::Fmu;
use crate::{assert_no_panic, assert_status, Real};
use arbitrary::Arbitrary;
use hdd_servo_fmu::fmi::exports::*;
use hdd_servo_fmu::fmi::model::{Access, Causality, Model, ModelExchange};
use hdd_servo_fmu::fmi::types::*;
use hdd_servo_fmu::models::plant::PlantFmu;
use std::ptr;

/// The plant's number of continuous states.
const NX: usize = PlantFmu::CONTINUOUS_STATES.len();
/// The plant's number of event indicators.
const NZ: usize = PlantFmu::EVENT_INDICATORS.len();

/// An instance of the plant for `fmu_type`, through the exported `fmi2Instantiate`.
fn instantiate(fmu_type: fmi2Type, name: &str) -> Fmu {
    Fmu::product_as::<PlantFmu>(fmu_type, name)
}

/// The length of an array argument: the right one or any other.
#[derive(Arbitrary, Debug, Clone, Copy)]
pub enum Len {
    Right,
    /// `n % 8` elements (which may be right by chance).
    Other(u8),
    /// NULL, with the right length.
    Null,
}

impl Len {
    fn of(self, right: usize) -> usize {
        match self {
            Self::Right | Self::Null => right,
            Self::Other(n) => usize::from(n % 8),
        }
    }
}

/// The time passed to `fmi2SetTime`.
#[derive(Arbitrary, Debug, Clone, Copy)]
pub enum Time {
    /// The last time set plus (or minus: backwards) this.
    NowPlus(Real),
    Absolute(Real),
}

/// A value reference for `fmi2GetDirectionalDerivative`.
#[derive(Arbitrary, Debug, Clone, Copy)]
pub enum Ref {
    /// One the call accepts as an unknown (an output or a state derivative).
    Unknown(u8),
    /// One the call accepts as a known (an input or a state).
    Known(u8),
    /// Any of the model's.
    Any(u8),
    Raw(u32),
}

#[derive(Arbitrary, Debug, Clone)]
pub enum Op {
    Setup {
        i: u8,
        tolerance: Option<Real>,
        start: Real,
        stop: Option<Real>,
    },
    EnterInit {
        i: u8,
    },
    ExitInit {
        i: u8,
    },
    Terminate {
        i: u8,
    },
    Reset {
        i: u8,
    },
    SetTime {
        i: u8,
        t: Time,
    },
    SetStates {
        i: u8,
        x: Vec<Real>,
        len: Len,
    },
    GetStates {
        i: u8,
        len: Len,
    },
    GetDerivatives {
        i: u8,
        len: Len,
    },
    GetEventIndicators {
        i: u8,
        len: Len,
    },
    GetNominals {
        i: u8,
        len: Len,
    },
    EnterEventMode {
        i: u8,
    },
    NewDiscreteStates {
        i: u8,
        null: bool,
    },
    EnterContinuousTimeMode {
        i: u8,
    },
    CompletedIntegratorStep {
        i: u8,
        no_set_prior: bool,
        /// Bit 0: `enterEventMode` NULL, bit 1: `terminateSimulation` NULL.
        nulls: u8,
    },
    SetReal {
        i: u8,
        refs: Vec<u8>,
        values: Vec<Real>,
        null: bool,
    },
    GetReal {
        i: u8,
        refs: Vec<u8>,
        null: bool,
    },
    Directional {
        i: u8,
        unknowns: Vec<Ref>,
        knowns: Vec<Ref>,
        seeds: Vec<Real>,
        /// Bit 0: unknowns NULL, bit 1: knowns NULL, bit 2: seeds NULL, bit 3: output NULL.
        nulls: u8,
    },
    GetState {
        i: u8,
        slot: u8,
    },
    SetState {
        i: u8,
        slot: u8,
        null: bool,
    },
    FreeState {
        slot: u8,
    },
    Serialize {
        i: u8,
        slot: u8,
        buffer: u8,
    },
    Deserialize {
        i: u8,
        buffer: u8,
        slot: u8,
        flip: Option<(u16, u8)>,
    },
    /// Restores a state of the co-simulation instance, which must be refused.
    SetCoSimulationState {
        i: u8,
    },
    Reinstantiate {
        i: u8,
    },
}

/// The mode each instance is brought to, by valid calls, before the random ones: random
/// bytes alone rarely get through setup, initialisation and the event iteration.
#[derive(Arbitrary, Debug, Clone, Copy)]
pub enum Start {
    Instantiated,
    InitializationMode,
    EventMode,
    ContinuousTimeMode,
    Terminated,
}

#[derive(Arbitrary, Debug)]
pub struct Input {
    pub start: [Start; 2],
    pub ops: Vec<Op>,
}

/// The shadow's view of an instance's mode.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    Instantiated,
    InitializationMode,
    EventMode,
    ContinuousTimeMode,
    Terminated,
    Error,
    /// After a failure the shadow cannot classify: no prediction until a reset or a
    /// restored state.
    Unknown,
}

#[derive(Debug, Clone, Copy)]
struct Shadow {
    phase: Phase,
    time: f64,
}

impl Shadow {
    fn fresh() -> Self {
        Self {
            phase: Phase::Instantiated,
            time: 0.0,
        }
    }
}

/// Calls the standard's Model Exchange table refuses in `phase` (with the README's lenient
/// point: getters are allowed before initialisation). Calls allowed everywhere are absent.
fn forbidden(op: &Op, phase: Phase) -> bool {
    use Phase::*;
    let continuous = matches!(phase, EventMode | ContinuousTimeMode);
    match op {
        Op::Setup { .. } | Op::EnterInit { .. } => phase != Instantiated,
        Op::ExitInit { .. } => phase != InitializationMode,
        Op::SetTime { .. } | Op::EnterEventMode { .. } | Op::Terminate { .. } => !continuous,
        Op::NewDiscreteStates { .. } | Op::EnterContinuousTimeMode { .. } => phase != EventMode,
        Op::SetStates { .. } | Op::CompletedIntegratorStep { .. } => phase != ContinuousTimeMode,
        Op::SetReal { .. } => !matches!(
            phase,
            Instantiated | InitializationMode | EventMode | ContinuousTimeMode
        ),
        Op::GetNominals { .. } => phase == InitializationMode,
        _ => false,
    }
}

struct Instance {
    fmu: Fmu,
    shadow: Shadow,
}

struct Slot {
    state: fmi2FMUstate,
    shadow: Shadow,
}

struct World {
    instances: [Instance; 2],
    /// A co-simulation plant, the source of foreign states.
    cs: Fmu,
    slots: [Option<Slot>; 3],
    buffers: [Option<(Vec<u8>, Shadow)>; 2],
}

fn name(i: usize) -> String {
    format!("me{i}")
}

/// Decodes `data` and runs it; panics on a broken invariant.
pub fn run(data: &[u8]) {
    if let Some(input) = crate::decode::<Input>(data) {
        execute(&input);
    }
}

pub fn execute(input: &Input) {
    let mut world = World {
        instances: [0, 1].map(|i| Instance {
            fmu: instantiate(fmi2ModelExchange, &name(i)),
            shadow: Shadow::fresh(),
        }),
        cs: instantiate(fmi2CoSimulation, "cs"),
        slots: Default::default(),
        buffers: Default::default(),
    };
    for (i, start) in input.start.iter().enumerate() {
        for (n, op) in prefix(*start, i as u8).iter().enumerate() {
            world.apply(op, n);
        }
        assert_eq!(
            world.instances[i].shadow.phase,
            phase_of(*start),
            "instance {i} did not reach {start:?}"
        );
    }
    for (n, op) in input.ops.iter().take(256).enumerate() {
        world.apply(op, n);
    }
    for s in 0..world.slots.len() {
        world.free_slot(s);
    }
    for instance in &world.instances {
        assert_no_panic(&instance.fmu.log, "end of run");
    }
}

/// The valid calls that bring instance `i` from Instantiated to `start`, one op each.
fn prefix(start: Start, i: u8) -> Vec<Op> {
    let mut ops = Vec::new();
    if matches!(start, Start::Instantiated) {
        return ops;
    }
    ops.push(Op::EnterInit { i });
    if matches!(start, Start::InitializationMode) {
        return ops;
    }
    ops.push(Op::ExitInit { i });
    match start {
        Start::ContinuousTimeMode => ops.push(Op::EnterContinuousTimeMode { i }),
        Start::Terminated => ops.push(Op::Terminate { i }),
        _ => {}
    }
    ops
}

/// The shadow's phase after [`prefix`]`(start)`.
fn phase_of(start: Start) -> Phase {
    match start {
        Start::Instantiated => Phase::Instantiated,
        Start::InitializationMode => Phase::InitializationMode,
        Start::EventMode => Phase::EventMode,
        Start::ContinuousTimeMode => Phase::ContinuousTimeMode,
        Start::Terminated => Phase::Terminated,
    }
}

/// The plant's variables: all value references, the Reals, and the valid unknowns and
/// knowns of a Model Exchange directional derivative.
struct Refs {
    all: Vec<u32>,
    reals: Vec<u32>,
    unknowns: Vec<u32>,
    knowns: Vec<u32>,
}

fn refs() -> Refs {
    let variables = PlantFmu::variables();
    let with = |f: &dyn Fn(Causality) -> bool| -> Vec<u32> {
        variables
            .iter()
            .filter(|v| f(v.causality))
            .map(|v| v.value_reference)
            .collect()
    };
    let mut unknowns = with(&|c| c == Causality::Output);
    let mut knowns = with(&|c| c == Causality::Input);
    for s in PlantFmu::CONTINUOUS_STATES {
        unknowns.push(s.derivative);
        knowns.push(s.state);
    }
    Refs {
        all: variables.iter().map(|v| v.value_reference).collect(),
        reals: variables
            .iter()
            .filter(|v| matches!(v.access, Access::Real { .. }))
            .map(|v| v.value_reference)
            .collect(),
        unknowns,
        knowns,
    }
}

fn pick(list: &[u32], k: u8) -> u32 {
    list[usize::from(k) % list.len()]
}

/// A pointer to `v`, or NULL.
fn ptr_or_null<T>(v: &[T], null: bool) -> *const T {
    if null {
        ptr::null()
    } else {
        v.as_ptr()
    }
}

fn mut_or_null<T>(v: &mut [T], null: bool) -> *mut T {
    if null {
        ptr::null_mut()
    } else {
        v.as_mut_ptr()
    }
}

fn all_finite(values: &[f64]) -> bool {
    values.iter().all(|v| v.is_finite())
}

impl World {
    fn apply(&mut self, op: &Op, n: usize) {
        let what = format!("op {n}: {op:?}");
        let i = match op {
            Op::FreeState { slot } => {
                self.free_slot(usize::from(*slot) % self.slots.len());
                return;
            }
            Op::Setup { i, .. }
            | Op::EnterInit { i }
            | Op::ExitInit { i }
            | Op::Terminate { i }
            | Op::Reset { i }
            | Op::SetTime { i, .. }
            | Op::SetStates { i, .. }
            | Op::GetStates { i, .. }
            | Op::GetDerivatives { i, .. }
            | Op::GetEventIndicators { i, .. }
            | Op::GetNominals { i, .. }
            | Op::EnterEventMode { i }
            | Op::NewDiscreteStates { i, .. }
            | Op::EnterContinuousTimeMode { i }
            | Op::CompletedIntegratorStep { i, .. }
            | Op::SetReal { i, .. }
            | Op::GetReal { i, .. }
            | Op::Directional { i, .. }
            | Op::GetState { i, .. }
            | Op::SetState { i, .. }
            | Op::Serialize { i, .. }
            | Op::Deserialize { i, .. }
            | Op::SetCoSimulationState { i }
            | Op::Reinstantiate { i } => usize::from(*i) % 2,
        };
        let before = self.instances[i].shadow;
        let known = before.phase != Phase::Unknown;
        let status = self.call(i, op, &what);
        assert_status(status, &what);
        let log = &self.instances[i].fmu.log;
        assert_no_panic(log, &what);
        if status == fmi2Error && !matches!(op, Op::Reinstantiate { .. }) {
            assert!(
                log.entries()
                    .iter()
                    .any(|e| e.status == fmi2Error && !e.message.is_empty()),
                "{what}: fmi2Error without a log line saying why"
            );
        }
        if status == fmi2Discard {
            // The standard's Discard for Model Exchange: the model cannot be evaluated at
            // the states set (it overflows there); only the evaluating calls return it.
            assert!(
                matches!(
                    op,
                    Op::GetDerivatives { .. } | Op::GetReal { .. } | Op::Directional { .. }
                ),
                "{what}: fmi2Discard"
            );
        }
        if known && forbidden(op, before.phase) {
            assert_eq!(
                status, fmi2Error,
                "{what}: allowed in phase {:?}",
                before.phase
            );
            assert!(
                log.entries()
                    .iter()
                    .any(|e| e.message.contains("illegal call sequence")),
                "{what}: refused without saying it is the call sequence: {:?}",
                log.entries()
            );
            // A refused call changes nothing.
            self.instances[i].shadow = before;
        }
        log.clear();
    }

    /// Makes the call, updates the shadow and checks the call's own contract when the shadow
    /// says the call is allowed.
    fn call(&mut self, i: usize, op: &Op, what: &str) -> fmi2Status {
        let c = self.instances[i].fmu.c;
        let shadow = self.instances[i].shadow;
        let allowed = shadow.phase != Phase::Unknown && !forbidden(op, shadow.phase);
        let set_phase = |world: &mut World, phase: Phase| world.instances[i].shadow.phase = phase;
        let status;
        match op {
            Op::Setup {
                tolerance,
                start,
                stop,
                ..
            } => {
                let experiment = crate::Experiment::new(*tolerance, *start, *stop);
                status = experiment.call(&self.instances[i].fmu);
                let valid = experiment.valid();
                let start = experiment.start;
                if allowed {
                    assert_eq!(status == fmi2OK, valid, "{what}");
                }
                if status == fmi2OK {
                    self.instances[i].shadow.time = start;
                }
            }
            Op::EnterInit { .. } => {
                // SAFETY: a live instance.
                status = unsafe { fmi2EnterInitializationMode(c) };
                if allowed {
                    assert_eq!(status, fmi2OK, "{what}");
                }
                if status == fmi2OK {
                    set_phase(self, Phase::InitializationMode);
                }
            }
            Op::ExitInit { .. } => {
                // SAFETY: a live instance.
                status = unsafe { fmi2ExitInitializationMode(c) };
                if allowed {
                    // Model Exchange continues in Event Mode (§3.2.3); a failed
                    // initialisation (parameters set to something unusable) leaves no prediction.
                    set_phase(
                        self,
                        if status == fmi2OK {
                            Phase::EventMode
                        } else {
                            Phase::Unknown
                        },
                    );
                }
                if status == fmi2OK {
                    self.check_outputs(i, what);
                }
            }
            Op::Terminate { .. } => {
                // SAFETY: a live instance.
                status = unsafe { fmi2Terminate(c) };
                if allowed {
                    assert_eq!(status, fmi2OK, "{what}");
                    set_phase(self, Phase::Terminated);
                }
            }
            Op::Reset { .. } => {
                // SAFETY: a live instance.
                status = unsafe { fmi2Reset(c) };
                assert_eq!(status, fmi2OK, "{what}: reset is allowed in every state");
                self.instances[i].shadow = Shadow::fresh();
            }
            Op::SetTime { t, .. } => {
                let t = match *t {
                    Time::NowPlus(d) => shadow.time + d.value(),
                    Time::Absolute(a) => a.value(),
                };
                // SAFETY: a live instance.
                status = unsafe { fmi2SetTime(c, t) };
                if allowed {
                    // Backwards is allowed: a solver that rejects a step goes back.
                    assert_eq!(status == fmi2OK, t.is_finite(), "{what}: time {t}");
                }
                if status == fmi2OK {
                    self.instances[i].shadow.time = t;
                }
            }
            Op::SetStates { x, len, .. } => {
                let n = len.of(NX);
                let x: Vec<f64> = (0..n)
                    .map(|k| x.get(k).map_or(0.0, |v| v.value()))
                    .collect();
                // SAFETY: `x` holds `n` elements, or NULL.
                status = unsafe {
                    fmi2SetContinuousStates(c, ptr_or_null(&x, matches!(len, Len::Null)), n)
                };
                if allowed {
                    if n != NX || matches!(len, Len::Null) {
                        // An argument error: the mode is unchanged.
                        assert_eq!(status, fmi2Error, "{what}: nx = {n} or NULL accepted");
                    } else if !all_finite(&x) {
                        // The importer's solver diverged: an error of the simulation.
                        assert_eq!(status, fmi2Error, "{what}: non-finite states accepted");
                        set_phase(self, Phase::Error);
                    } else if status != fmi2OK {
                        // Finite but unusable (a documented refusal, logged): no prediction.
                        set_phase(self, Phase::Unknown);
                    }
                }
                if status == fmi2OK {
                    self.check_continuous(i, what);
                }
            }
            Op::GetStates { len, .. }
            | Op::GetDerivatives { len, .. }
            | Op::GetEventIndicators { len, .. }
            | Op::GetNominals { len, .. } => {
                type Get = unsafe extern "C" fn(fmi2Component, *mut f64, usize) -> fmi2Status;
                let (get, right): (Get, usize) = match op {
                    Op::GetStates { .. } => (fmi2GetContinuousStates, NX),
                    Op::GetDerivatives { .. } => (fmi2GetDerivatives, NX),
                    Op::GetEventIndicators { .. } => (fmi2GetEventIndicators, NZ),
                    _ => (fmi2GetNominalsOfContinuousStates, NX),
                };
                let n = len.of(right);
                let mut out = vec![f64::NAN; n];
                // SAFETY: `out` holds `n` writable elements, or NULL.
                status = unsafe { get(c, mut_or_null(&mut out, matches!(len, Len::Null)), n) };
                if allowed && (n != right || (matches!(len, Len::Null) && n > 0)) {
                    assert_eq!(status, fmi2Error, "{what}: wrong array accepted");
                }
                if status == fmi2OK {
                    assert!(all_finite(&out), "{what}: OK with {out:?}");
                }
                if status == fmi2Discard {
                    // The standard's Discard for values the model cannot evaluate at these
                    // states (derivatives, event indicators): the solver retries with a
                    // smaller step. Nothing in the array may pass for a result.
                    assert!(out.iter().all(|v| v.is_nan()), "{what}: Discard with {out:?}");
                    return status;
                }
                if allowed && status != fmi2OK && n == right && !matches!(len, Len::Null) {
                    panic!("{what}: refused with valid arguments");
                }
            }
            Op::EnterEventMode { .. } => {
                // SAFETY: a live instance.
                status = unsafe { fmi2EnterEventMode(c) };
                if allowed {
                    assert_eq!(status, fmi2OK, "{what}");
                    set_phase(self, Phase::EventMode);
                }
            }
            Op::NewDiscreteStates { null, .. } => {
                let mut info = fmi2EventInfo {
                    newDiscreteStatesNeeded: 7,
                    terminateSimulation: 7,
                    nominalsOfContinuousStatesChanged: 7,
                    valuesOfContinuousStatesChanged: 7,
                    nextEventTimeDefined: 7,
                    nextEventTime: f64::NAN,
                };
                let p = if *null {
                    ptr::null_mut()
                } else {
                    &mut info as *mut fmi2EventInfo
                };
                // SAFETY: NULL or a writable struct.
                status = unsafe { fmi2NewDiscreteStates(c, p) };
                if allowed {
                    assert_eq!(status == fmi2OK, !*null, "{what}");
                }
                if status == fmi2OK {
                    let flags = [
                        info.newDiscreteStatesNeeded,
                        info.terminateSimulation,
                        info.nominalsOfContinuousStatesChanged,
                        info.valuesOfContinuousStatesChanged,
                        info.nextEventTimeDefined,
                    ];
                    assert!(
                        flags.iter().all(|&f| f == fmi2True || f == fmi2False),
                        "{what}: {flags:?}"
                    );
                    if info.nextEventTimeDefined == fmi2True {
                        assert!(info.nextEventTime.is_finite(), "{what}");
                    }
                }
            }
            Op::EnterContinuousTimeMode { .. } => {
                // SAFETY: a live instance.
                status = unsafe { fmi2EnterContinuousTimeMode(c) };
                if allowed {
                    assert_eq!(status, fmi2OK, "{what}");
                    set_phase(self, Phase::ContinuousTimeMode);
                }
            }
            Op::CompletedIntegratorStep {
                no_set_prior,
                nulls,
                ..
            } => {
                let (mut event, mut terminate) = (7, 7);
                let pe = if nulls & 1 != 0 {
                    ptr::null_mut()
                } else {
                    &mut event as *mut fmi2Boolean
                };
                let pt = if nulls & 2 != 0 {
                    ptr::null_mut()
                } else {
                    &mut terminate as *mut fmi2Boolean
                };
                // SAFETY: NULL or writable flags.
                status = unsafe { fmi2CompletedIntegratorStep(c, (*no_set_prior).into(), pe, pt) };
                if allowed {
                    assert_eq!(status == fmi2OK, nulls & 3 == 0, "{what}");
                }
                if status == fmi2OK {
                    for flag in [event, terminate] {
                        assert!(flag == fmi2True || flag == fmi2False, "{what}: {flag}");
                    }
                }
            }
            Op::SetReal {
                refs: r,
                values,
                null,
                ..
            } => {
                let reals = refs().reals;
                let vr: Vec<u32> = r.iter().take(16).map(|&k| pick(&reals, k)).collect();
                let value: Vec<f64> = (0..vr.len())
                    .map(|k| values.get(k).map_or(0.0, |v| v.value()))
                    .collect();
                // SAFETY: arrays of `vr.len()` elements, or a NULL one.
                status =
                    unsafe { fmi2SetReal(c, vr.as_ptr(), vr.len(), ptr_or_null(&value, *null)) };
                if allowed && *null && !vr.is_empty() {
                    assert_eq!(status, fmi2Error, "{what}: NULL accepted");
                }
                if allowed && !all_finite(&value) {
                    assert_eq!(status, fmi2Error, "{what}: non-finite accepted");
                }
                if status == fmi2OK {
                    self.check_outputs(i, what);
                }
            }
            Op::GetReal { refs: r, null, .. } => {
                let all = refs().all;
                let vr: Vec<u32> = r.iter().take(16).map(|&k| pick(&all, k)).collect();
                let mut value = vec![f64::NAN; vr.len()];
                // SAFETY: as above.
                status = unsafe {
                    fmi2GetReal(c, vr.as_ptr(), vr.len(), mut_or_null(&mut value, *null))
                };
                if allowed && *null && !vr.is_empty() {
                    assert_eq!(status, fmi2Error, "{what}: NULL accepted");
                }
                if status == fmi2OK {
                    assert!(all_finite(&value), "{what}: OK with {value:?}");
                }
            }
            Op::Directional {
                unknowns,
                knowns,
                seeds,
                nulls,
                ..
            } => {
                status = self.directional(i, unknowns, knowns, seeds, *nulls, allowed, what);
            }
            Op::GetState { slot, .. } => {
                let s = usize::from(*slot) % self.slots.len();
                self.free_slot(s);
                let mut state: fmi2FMUstate = ptr::null_mut();
                // SAFETY: a live instance and a writable slot holding NULL.
                status = unsafe { fmi2GetFMUstate(c, &mut state) };
                if shadow.phase != Phase::Unknown {
                    assert_eq!(status, fmi2OK, "{what}");
                }
                if status == fmi2OK {
                    assert!(!state.is_null(), "{what}");
                    self.slots[s] = Some(Slot { state, shadow });
                } else {
                    assert!(state.is_null(), "{what}: a failed get handed out a state");
                }
            }
            Op::SetState { slot, null, .. } => {
                if *null {
                    // SAFETY: NULL, which must be refused.
                    status = unsafe { fmi2SetFMUstate(c, ptr::null_mut()) };
                    assert_eq!(status, fmi2Error, "{what}");
                } else {
                    let Some(saved) = &self.slots[usize::from(*slot) % self.slots.len()] else {
                        return fmi2OK;
                    };
                    // SAFETY: a live state of this model and interface.
                    status = unsafe { fmi2SetFMUstate(c, saved.state) };
                    assert_eq!(status, fmi2OK, "{what}: its own state refused");
                    self.instances[i].shadow = saved.shadow;
                }
            }
            Op::FreeState { .. } => unreachable!("handled before"),
            Op::Serialize { slot, buffer, .. } => {
                let Some(saved) = &self.slots[usize::from(*slot) % self.slots.len()] else {
                    return fmi2OK;
                };
                let (state, saved_shadow) = (saved.state, saved.shadow);
                let mut size = 0usize;
                // SAFETY: a live state of this model and a writable size.
                status = unsafe { fmi2SerializedFMUstateSize(c, state, &mut size) };
                if status != fmi2OK {
                    assert_eq!(shadow.phase, Phase::Unknown, "{what}: size refused");
                    return status;
                }
                let mut bytes = vec![0u8; size];
                // SAFETY: a buffer of `size` bytes.
                let status2 =
                    unsafe { fmi2SerializeFMUstate(c, state, bytes.as_mut_ptr().cast(), size) };
                if status2 == fmi2OK {
                    self.buffers[usize::from(*buffer) % 2] = Some((bytes, saved_shadow));
                }
                return status2;
            }
            Op::Deserialize {
                buffer, slot, flip, ..
            } => {
                let Some((source, source_shadow)) = &self.buffers[usize::from(*buffer) % 2] else {
                    return fmi2OK;
                };
                let mut bytes = source.clone();
                let source_shadow = *source_shadow;
                let changed = crate::flip_byte(&mut bytes, *flip);
                let mut state: fmi2FMUstate = ptr::null_mut();
                // SAFETY: a buffer of `bytes.len()` bytes and a writable slot holding NULL.
                status = unsafe {
                    fmi2DeSerializeFMUstate(c, bytes.as_ptr().cast(), bytes.len(), &mut state)
                };
                if changed {
                    assert_eq!(status, fmi2Error, "{what}: altered bytes accepted");
                } else {
                    assert_eq!(status, fmi2OK, "{what}: its own bytes refused");
                }
                if status == fmi2OK {
                    let s = usize::from(*slot) % self.slots.len();
                    self.free_slot(s);
                    self.slots[s] = Some(Slot {
                        state,
                        shadow: source_shadow,
                    });
                } else {
                    assert!(state.is_null(), "{what}: a refused one handed out a state");
                }
            }
            Op::SetCoSimulationState { .. } => {
                let mut state: fmi2FMUstate = ptr::null_mut();
                // SAFETY: the live co-simulation instance and a writable slot.
                let got = unsafe { fmi2GetFMUstate(self.cs.c, &mut state) };
                assert_eq!(got, fmi2OK, "{what}: {:?}", self.cs.log.entries());
                // SAFETY: a live state, of the other interface.
                status = unsafe { fmi2SetFMUstate(c, state) };
                assert_eq!(status, fmi2Error, "{what}: a co-simulation state accepted");
                // SAFETY: the state's own instance frees it.
                let freed = unsafe { fmi2FreeFMUstate(self.cs.c, &mut state) };
                assert_eq!(freed, fmi2OK, "{what}");
                assert_no_panic(&self.cs.log, what);
                self.cs.log.clear();
            }
            Op::Reinstantiate { .. } => {
                self.instances[i] = Instance {
                    fmu: instantiate(fmi2ModelExchange, &name(i)),
                    shadow: Shadow::fresh(),
                };
                status = fmi2OK;
            }
        }
        status
    }

    /// `fmi2GetDirectionalDerivative`: refused for an operand that is not in the Jacobian,
    /// a non-finite seed or a NULL array; finite when OK.
    #[allow(clippy::too_many_arguments)]
    fn directional(
        &mut self,
        i: usize,
        unknowns: &[Ref],
        knowns: &[Ref],
        seeds: &[Real],
        nulls: u8,
        allowed: bool,
        what: &str,
    ) -> fmi2Status {
        let c = self.instances[i].fmu.c;
        let table = refs();
        let resolve = |r: &Ref| match *r {
            Ref::Unknown(k) => pick(&table.unknowns, k),
            Ref::Known(k) => pick(&table.knowns, k),
            Ref::Any(k) => pick(&table.all, k),
            Ref::Raw(v) => v,
        };
        let vu: Vec<u32> = unknowns.iter().take(8).map(resolve).collect();
        let vk: Vec<u32> = knowns.iter().take(8).map(resolve).collect();
        let dv: Vec<f64> = (0..vk.len())
            .map(|k| seeds.get(k).map_or(1.0, |s| s.value()))
            .collect();
        let mut out = vec![f64::NAN; vu.len()];
        // SAFETY: arrays of the lengths passed, or NULL ones.
        let status = unsafe {
            fmi2GetDirectionalDerivative(
                c,
                ptr_or_null(&vu, nulls & 1 != 0),
                vu.len(),
                ptr_or_null(&vk, nulls & 2 != 0),
                vk.len(),
                ptr_or_null(&dv, nulls & 4 != 0),
                mut_or_null(&mut out, nulls & 8 != 0),
            )
        };
        let null = (nulls & 1 != 0 && !vu.is_empty())
            || (nulls & 2 != 0 && !vk.is_empty())
            || (nulls & 4 != 0 && !vk.is_empty())
            || (nulls & 8 != 0 && !vu.is_empty());
        let valid = vu.iter().all(|v| table.unknowns.contains(v))
            && vk.iter().all(|v| table.knowns.contains(v))
            && all_finite(&dv)
            && !null;
        if allowed && !valid {
            assert_eq!(status, fmi2Error, "{what}: invalid operands accepted");
        }
        if status == fmi2OK {
            assert!(all_finite(&out), "{what}: OK with {out:?}");
        }
        status
    }

    /// After an OK call that may change them: every Real variable reads OK and finite.
    fn check_outputs(&self, i: usize, what: &str) {
        let fmu = &self.instances[i].fmu;
        let vr = refs().reals;
        let mut value = vec![f64::NAN; vr.len()];
        // SAFETY: arrays of `vr.len()` elements.
        let status = unsafe { fmi2GetReal(fmu.c, vr.as_ptr(), vr.len(), value.as_mut_ptr()) };
        // Discard: the states the importer set are outside the model's domain.
        assert!(
            status == fmi2OK || status == fmi2Discard,
            "{what}: Reals unreadable after OK: {status}"
        );
        if status == fmi2OK {
            assert!(
                all_finite(&value),
                "{what}: OK, then non-finite Reals {value:?}"
            );
        }
    }

    /// After OK continuous states: the states read back, and derivatives and event
    /// indicators are finite (or the derivatives are a Discard the solver can act on).
    fn check_continuous(&self, i: usize, what: &str) {
        let c = self.instances[i].fmu.c;
        let mut x = [f64::NAN; NX];
        let mut dx = [f64::NAN; NX];
        let mut z = [f64::NAN; NZ];
        // SAFETY: arrays of the lengths passed.
        let (sx, sdx, sz) = unsafe {
            (
                fmi2GetContinuousStates(c, x.as_mut_ptr(), NX),
                fmi2GetDerivatives(c, dx.as_mut_ptr(), NX),
                fmi2GetEventIndicators(c, z.as_mut_ptr(), NZ),
            )
        };
        assert_eq!(sx, fmi2OK, "{what}");
        assert!(all_finite(&x), "{what}: states {x:?}");
        assert!(
            sdx == fmi2OK || sdx == fmi2Discard,
            "{what}: derivatives {sdx}"
        );
        if sdx == fmi2OK {
            assert!(all_finite(&dx), "{what}: OK, then derivatives {dx:?}");
        }
        assert_eq!(sz, fmi2OK, "{what}");
        assert!(all_finite(&z), "{what}: event indicators {z:?}");
        assert_no_panic(&self.instances[i].fmu.log, what);
    }

    fn free_slot(&mut self, s: usize) {
        if let Some(mut saved) = self.slots[s].take() {
            let owner = self.instances[0].fmu.c;
            // SAFETY: a live state of this model, freed through an instance of it.
            let status = unsafe { fmi2FreeFMUstate(owner, &mut saved.state) };
            assert_eq!(status, fmi2OK, "freeing a saved state");
            assert!(
                saved.state.is_null(),
                "fmi2FreeFMUstate leaves the slot NULL"
            );
        }
    }
}

//! Target `fmi3_calls`: random sequences of FMI 3.0 calls with random arguments on one
//! instance of any 3.0 model entry (the plain FMUs in Co-Simulation, the plant in Model
//! Exchange, the clocked controllers), through the exported C functions.
//!
//! A shadow of FMI 3.0.2's state machine (§2.3, §3.2, §4.2; written here from the standard,
//! not taken from `src/fmi3/state.rs`) says which calls a state allows. Invariants: no panic
//! (none escapes, none is caught at the boundary), no `fmi3Fatal` or unknown status, a call
//! the shadow forbids returns `fmi3Error` and logs why, an `fmi3Error` leaves the instance in
//! Terminated (§2.3.1: an error in the super state FMU State Settable), and no `fmi3OK`
//! `fmi3GetFloat64` answers a non-finite output. The shadow also judges what must succeed: a
//! get of known Float64 variables in a state whose table lists `fmi3Get{VariableType}`
//! answers `fmi3OK` with finite values (in Step Mode after a set too for the plain FMUs: the
//! project's decision, for ecos and fmucontainer; the clocked FMUs must refuse that get, as
//! §4.2 lets them), and the FMU-state functions, allowed in the whole super state
//! FMU State Settable (§2.3.1, §2.2.6.7), answer `fmi3OK` on states the FMU gave out, and
//! `fmi3SetFMUState` returns the instance to the mode its state was taken in.

use crate::fmi_calls::Ref;
use crate::{decode, Real};
use arbitrary::Arbitrary;
use hdd_servo_fmu::fmi::model::{
    clocked_instantiation_token, instantiation_token, Access, Causality, Clocked, Model,
};
use hdd_servo_fmu::fmi3::exports::*;
use hdd_servo_fmu::fmi3::types::*;
use hdd_servo_fmu::models::adaptive::AdaptiveFmu;
use hdd_servo_fmu::models::pid::PidFmu;
use hdd_servo_fmu::models::plant::PlantFmu;
use hdd_servo_fmu::models::servo_loop::LoopFmu;
use std::ffi::{c_char, c_void, CStr, CString};
use std::ptr;
use std::sync::Mutex;

/// The 3.0 model entries: what to instantiate and how.
#[derive(Arbitrary, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Entry {
    Plant,
    PlantModelExchange,
    Adaptive,
    Pid,
    Loop,
    AdaptiveClocked,
    PidClocked,
}

/// The variable facts the harness needs of one model.
struct Facts {
    token: String,
    model_exchange: bool,
    clocked: bool,
    /// `(value reference, 0 Float64 / 1 Int32 / 2 Boolean)` of every scalar variable.
    variables: Vec<(u32, u8)>,
    /// The Float64 outputs.
    outputs: Vec<u32>,
    /// Every scalar Float64 variable.
    float64: Vec<u32>,
    structural: Vec<u32>,
    /// The clock's value reference, for a clocked FMU.
    clock: Option<u32>,
}

fn facts_of<M: Model>(token: String, model_exchange: bool, clock: Option<u32>) -> Facts {
    let variables = M::variables()
        .iter()
        .map(|v| {
            let kind = match v.access {
                Access::Real { .. } => 0,
                Access::Integer { .. } => 1,
                Access::Boolean { .. } => 2,
            };
            (v.value_reference, kind)
        })
        .collect();
    let outputs = M::variables()
        .iter()
        .filter(|v| v.causality == Causality::Output && matches!(v.access, Access::Real { .. }))
        .map(|v| v.value_reference)
        .collect();
    let float64 = M::variables()
        .iter()
        .filter(|v| matches!(v.access, Access::Real { .. }))
        .map(|v| v.value_reference)
        .collect();
    Facts {
        token,
        model_exchange,
        clocked: clock.is_some(),
        variables,
        outputs,
        float64,
        structural: M::STRUCTURAL_PARAMETERS.to_vec(),
        clock,
    }
}

fn clocked_facts<M: Clocked>() -> Facts {
    facts_of::<M>(
        clocked_instantiation_token::<M>(),
        false,
        Some(M::CLOCK.value_reference),
    )
}

impl Entry {
    fn facts(self) -> Facts {
        match self {
            Entry::Plant => facts_of::<PlantFmu>(instantiation_token::<PlantFmu>(), false, None),
            Entry::PlantModelExchange => {
                facts_of::<PlantFmu>(instantiation_token::<PlantFmu>(), true, None)
            }
            Entry::Adaptive => {
                facts_of::<AdaptiveFmu>(instantiation_token::<AdaptiveFmu>(), false, None)
            }
            Entry::Pid => facts_of::<PidFmu>(instantiation_token::<PidFmu>(), false, None),
            Entry::Loop => facts_of::<LoopFmu>(instantiation_token::<LoopFmu>(), false, None),
            Entry::AdaptiveClocked => clocked_facts::<AdaptiveFmu>(),
            Entry::PidClocked => clocked_facts::<PidFmu>(),
        }
    }
}

/// The shadow's states (FMI 3.0.2 Figure 5 and the Model Exchange one).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shadow {
    Instantiated,
    Configuration,
    Initialization,
    Event,
    Step,
    ContinuousTime,
    Terminated,
}

/// How the array arguments of a getter or setter are passed.
#[derive(Arbitrary, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arrays {
    Valid,
    NullVr,
    NullValue,
    /// One value fewer than references.
    Short,
}

impl Arrays {
    /// The references' pointer: NULL for `NullVr`.
    fn refs(self, vr: &[u32]) -> *const u32 {
        if self == Arrays::NullVr {
            ptr::null()
        } else {
            vr.as_ptr()
        }
    }

    /// The values' pointer (NULL for `NullValue`) and the `nValues` passed.
    fn values<T>(self, values: &mut [T]) -> (*mut T, usize) {
        let n = if self == Arrays::Short {
            values.len().saturating_sub(1)
        } else {
            values.len()
        };
        if self == Arrays::NullValue {
            (ptr::null_mut(), n)
        } else {
            (values.as_mut_ptr(), n)
        }
    }
}

#[derive(Arbitrary, Debug, Clone)]
pub enum Op {
    EnterInit {
        tolerance: Option<Real>,
        start: Real,
        stop: Option<Real>,
    },
    ExitInit,
    EnterConfiguration,
    ExitConfiguration,
    EnterEventMode,
    EnterStepMode,
    EnterContinuousTime,
    Terminate,
    Reset,
    DoStep {
        h: Real,
        /// Steps from the last successful time when true, else at `h`'s value as a time.
        now: bool,
    },
    Update,
    SetClock {
        active: bool,
        raw: Option<u32>,
    },
    GetClock,
    SetFloat64 {
        refs: Vec<Ref>,
        values: Vec<Real>,
        arrays: Arrays,
    },
    GetFloat64 {
        refs: Vec<Ref>,
        arrays: Arrays,
    },
    GetOutputs,
    SetInt32 {
        r: Ref,
        value: i32,
    },
    SetBoolean {
        r: Ref,
        value: u8,
    },
    SetUInt64 {
        r: Ref,
        value: u64,
    },
    GetUInt64 {
        r: Ref,
    },
    SetTime {
        t: Real,
    },
    SetStates {
        x: Vec<Real>,
        short: bool,
    },
    GetDerivatives,
    CompletedIntegratorStep,
    /// A capability no FMU declares.
    Adjoint,
    /// `fmi3GetFloat64` of known scalar Float64 variables (indices into them), valid arrays.
    GetKnown {
        picks: Vec<u8>,
    },
    GetFmuState {
        slot: Slot,
    },
    SetFmuState {
        slot: Slot,
    },
    FreeFmuState {
        slot: Slot,
    },
    /// `fmi3SerializedFMUStateSize` then `fmi3SerializeFMUState` of the slot's state into a
    /// buffer of that size (one byte short when `short`), kept for a later deserialisation.
    SerializeFmuState {
        slot: Slot,
        short: bool,
    },
    /// `fmi3DeserializeFMUState` of the last serialised bytes into the slot, cut to `keep`
    /// bytes when given and one byte xor-ed when `flip` is given.
    DeserializeFmuState {
        slot: Slot,
        keep: Option<u16>,
        flip: Option<(u16, u8)>,
    },
}

/// One of the harness's three FMU-state slots.
#[derive(Arbitrary, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Slot {
    A,
    B,
    C,
}

impl Slot {
    fn index(self) -> usize {
        self as usize
    }
}

/// The fuzzer's input: which entry, the instantiation flags, the calls.
#[derive(Arbitrary, Debug)]
pub struct Input {
    pub entry: Entry,
    pub event_mode_used: bool,
    pub early_return_allowed: bool,
    pub ops: Vec<Op>,
}

/// What the instance logged: `(status, message)`.
#[derive(Default)]
struct Log {
    entries: Mutex<Vec<(fmi3Status, String)>>,
}

impl Log {
    fn take(&self) -> Vec<(fmi3Status, String)> {
        std::mem::take(&mut *self.entries.lock().unwrap())
    }
}

/// The logger callback: `environment` is the harness's [`Log`].
unsafe extern "C" fn record(
    environment: *mut c_void,
    status: fmi3Status,
    _category: *const c_char,
    message: *const c_char,
) {
    // SAFETY: the instance's environment is a live `Log`, and the FMU passes a NUL-terminated
    // message valid for this call.
    let (log, message) = unsafe {
        (
            &*environment.cast::<Log>(),
            CStr::from_ptr(message).to_string_lossy().into_owned(),
        )
    };
    log.entries.lock().unwrap().push((status, message));
}

/// Whether `state` allows the call, by the standard's tables; `None` for calls allowed in
/// every state (or whose refusal depends on more than the state), which the shadow does not
/// judge.
fn allowed(op: &Op, state: Shadow, me: bool) -> Option<bool> {
    use Shadow::*;
    let allowed = match op {
        Op::EnterInit { .. } | Op::EnterConfiguration => state == Instantiated,
        Op::ExitInit => state == Initialization,
        Op::ExitConfiguration => state == Configuration,
        Op::EnterEventMode => {
            if me {
                matches!(state, Event | ContinuousTime)
            } else {
                state == Step
            }
        }
        Op::EnterStepMode => !me && state == Event,
        Op::EnterContinuousTime => me && state == Event,
        Op::Terminate => matches!(state, Event | Step | ContinuousTime),
        Op::DoStep { .. } => !me && state == Step,
        Op::Update | Op::SetClock { .. } | Op::GetClock => state == Event,
        Op::SetFloat64 { .. } => {
            matches!(state, Instantiated | Initialization | Event)
                || state == if me { ContinuousTime } else { Step }
        }
        Op::SetInt32 { .. } | Op::SetBoolean { .. } => {
            matches!(state, Instantiated | Initialization | Event) || (!me && state == Step)
        }
        Op::SetUInt64 { .. } => state == Configuration,
        Op::SetTime { .. } => me && matches!(state, Event | ContinuousTime),
        Op::SetStates { .. } | Op::CompletedIntegratorStep => me && state == ContinuousTime,
        Op::GetDerivatives => me && state != Configuration,
        // §2.3: every state's table lists `fmi3Get{VariableType}` but Configuration Mode's,
        // whose getters the FMU answers as Instantiated's (as 2.0 allows getters before
        // initialisation): there the shadow does not judge. Step Mode after a set: answered
        // by the plain FMUs (the project's decision), refused by the clocked ones (`execute`).
        Op::GetKnown { .. } if state == Configuration => return None,
        Op::GetKnown { .. } => true,
        // The FMU State Settable super state holds every state (§2.3.1).
        Op::GetFmuState { .. }
        | Op::SetFmuState { .. }
        | Op::FreeFmuState { .. }
        | Op::SerializeFmuState { .. }
        | Op::DeserializeFmuState { .. } => true,
        Op::Reset | Op::GetFloat64 { .. } | Op::GetOutputs | Op::GetUInt64 { .. } | Op::Adjoint => {
            return None
        }
    };
    Some(allowed)
}

/// The state after a call that returned OK (or Warning).
fn next(op: &Op, state: Shadow, me: bool, event_mode_used: bool) -> Shadow {
    use Shadow::*;
    match op {
        Op::EnterInit { .. } => Initialization,
        Op::EnterConfiguration => Configuration,
        Op::ExitConfiguration | Op::Reset => Instantiated,
        Op::ExitInit => {
            if me || event_mode_used {
                Event
            } else {
                Step
            }
        }
        Op::EnterEventMode => Event,
        Op::EnterStepMode => Step,
        Op::EnterContinuousTime => ContinuousTime,
        Op::Terminate => Terminated,
        _ => state,
    }
}

/// One instance under test, freed on drop.
struct Instance {
    c: fmi3Instance,
    log: Box<Log>,
    facts: Facts,
    state: Shadow,
    event_mode_used: bool,
    /// The last time the FMU reached (a step's end, or the start).
    time: f64,
    states: usize,
    /// The FMU states the harness holds, with the shadow's state and the time each was taken
    /// in.
    slots: [(fmi3FMUState, Shadow, f64); 3],
    /// The last serialised bytes and the state and time they were taken in.
    bytes: Option<(Vec<u8>, Shadow, f64)>,
    /// What the last call must have answered `fmi3OK` to, and the mode it restores.
    expect: Expectation,
    /// A clocked instance was set in Step Mode since its last step: a get is refused
    /// (FMI 3.0.2 §4.2, which the clocked FMUs enforce).
    set_in_step: bool,
}

/// What the shadow knows a call must do beyond the state table.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Expectation {
    /// Nothing more.
    Any,
    /// `fmi3OK` (the arguments are valid and the state allows the call).
    Ok,
    /// `fmi3OK`, and then the instance is in this mode at this time (`fmi3SetFMUState`).
    OkInto(Shadow, f64),
    /// `fmi3Error`: an argument is invalid whatever the state.
    Refused,
}

impl Drop for Instance {
    fn drop(&mut self) {
        for (state, _, _) in &mut self.slots {
            if !state.is_null() {
                // SAFETY: a live instance and a state it gave out, freed once.
                unsafe { fmi3FreeFMUState(self.c, state) };
            }
        }
        // SAFETY: a live instance, not used after this.
        unsafe { fmi3FreeInstance(self.c) }
    }
}

fn instantiate(input: &Input, facts: Facts) -> Option<Instance> {
    let log = Box::<Log>::default();
    let name = c"fuzz";
    let token = CString::new(facts.token.as_str()).unwrap();
    let environment = (&*log as *const Log).cast_mut().cast::<c_void>();
    // SAFETY: valid C strings, a live log as the environment, the recording callback.
    let c = unsafe {
        if facts.model_exchange {
            fmi3InstantiateModelExchange(
                name.as_ptr(),
                token.as_ptr(),
                ptr::null(),
                fmi3False,
                fmi3True,
                environment,
                Some(record),
            )
        } else {
            fmi3InstantiateCoSimulation(
                name.as_ptr(),
                token.as_ptr(),
                ptr::null(),
                fmi3False,
                fmi3True,
                u8::from(input.event_mode_used),
                u8::from(input.early_return_allowed),
                ptr::null(),
                0,
                environment,
                Some(record),
                None,
            )
        }
    };
    // A plain FMU has no Event Mode, a clocked one needs it (FMI 3.0.2 §4.2.1).
    let refused = !facts.model_exchange && facts.clocked != input.event_mode_used;
    if refused {
        assert!(
            c.is_null(),
            "instantiated with eventModeUsed against the FMU"
        );
        let entries = log.take();
        assert!(
            entries.iter().any(|(s, _)| *s == fmi3Error),
            "refused without a reason: {entries:?}"
        );
        return None;
    }
    assert!(!c.is_null(), "not instantiated: {:?}", log.take());
    let mut states = 0;
    if facts.model_exchange {
        // SAFETY: a live instance and a writable slot.
        let status = unsafe { fmi3GetNumberOfContinuousStates(c, &mut states) };
        assert_eq!(status, fmi3OK);
    }
    Some(Instance {
        c,
        log,
        event_mode_used: !facts.model_exchange && input.event_mode_used,
        facts,
        state: Shadow::Instantiated,
        time: 0.0,
        states,
        slots: [(ptr::null_mut(), Shadow::Instantiated, 0.0); 3],
        bytes: None,
        expect: Expectation::Any,
        set_in_step: false,
    })
}

impl Instance {
    fn vr(&self, r: Ref) -> u32 {
        match r {
            Ref::Known(i) if !self.facts.variables.is_empty() => {
                self.facts.variables[usize::from(i) % self.facts.variables.len()].0
            }
            Ref::Known(_) => 0,
            Ref::Raw(vr) => vr,
        }
    }

    /// Whether a get must be refused now (a set in Step Mode of a clocked instance).
    fn get_refused(&self) -> bool {
        self.set_in_step && self.state == Shadow::Step
    }

    /// Reads every output; the status (finite values whenever it is `fmi3OK`).
    fn outputs_finite(&self) -> fmi3Status {
        let refs = &self.facts.outputs;
        let mut values = vec![f64::NAN; refs.len()];
        // SAFETY: arrays of the lengths given.
        let status = unsafe {
            fmi3GetFloat64(
                self.c,
                refs.as_ptr(),
                refs.len(),
                values.as_mut_ptr(),
                values.len(),
            )
        };
        if status == fmi3OK {
            assert!(
                values.iter().all(|v| v.is_finite()),
                "fmi3OK with a non-finite output in {:?}: {values:?}",
                self.state
            );
        }
        status
    }

    /// Runs `op`; the status.
    fn call(&mut self, op: &Op) -> fmi3Status {
        let c = self.c;
        // SAFETY (every call below): `c` is a live instance, and each array is passed with
        // its true length or as NULL, which the call must refuse.
        unsafe {
            match op {
                Op::EnterInit {
                    tolerance,
                    start,
                    stop,
                } => {
                    let start = start.value();
                    if start.is_finite() {
                        self.time = start;
                    }
                    fmi3EnterInitializationMode(
                        c,
                        u8::from(tolerance.is_some()),
                        tolerance.map_or(0.0, Real::value),
                        start,
                        u8::from(stop.is_some()),
                        stop.map_or(0.0, Real::value),
                    )
                }
                Op::ExitInit => fmi3ExitInitializationMode(c),
                Op::EnterConfiguration => fmi3EnterConfigurationMode(c),
                Op::ExitConfiguration => fmi3ExitConfigurationMode(c),
                Op::EnterEventMode => fmi3EnterEventMode(c),
                Op::EnterStepMode => fmi3EnterStepMode(c),
                Op::EnterContinuousTime => fmi3EnterContinuousTimeMode(c),
                Op::Terminate => fmi3Terminate(c),
                Op::Reset => {
                    self.time = 0.0;
                    fmi3Reset(c)
                }
                Op::DoStep { h, now } => {
                    let (mut event, mut terminate, mut early, mut last) = (0, 0, 0, f64::NAN);
                    let t = if *now { self.time } else { h.value() };
                    let h = if *now { h.value().abs() } else { 1e-4 };
                    let status = fmi3DoStep(
                        c,
                        t,
                        h,
                        fmi3True,
                        &mut event,
                        &mut terminate,
                        &mut early,
                        &mut last,
                    );
                    if status == fmi3OK {
                        assert!(last.is_finite(), "lastSuccessfulTime {last}");
                        self.time = last;
                    }
                    status
                }
                Op::Update => {
                    let mut flags = [0u8; 5];
                    let mut next_time = 0.0;
                    let [a, b, d, e, f] = &mut flags;
                    let status = fmi3UpdateDiscreteStates(c, a, b, d, e, f, &mut next_time);
                    if status == fmi3OK && flags[4] != 0 {
                        assert!(next_time.is_finite(), "nextEventTime {next_time}");
                    }
                    status
                }
                Op::SetClock { active, raw } => {
                    let vr = [raw.or(self.facts.clock).unwrap_or(0)];
                    fmi3SetClock(c, vr.as_ptr(), 1, &u8::from(*active))
                }
                Op::GetClock => {
                    let vr = [self.facts.clock.unwrap_or(0)];
                    let mut value = 0u8;
                    fmi3GetClock(c, vr.as_ptr(), 1, &mut value)
                }
                Op::SetFloat64 {
                    refs,
                    values,
                    arrays,
                } => {
                    let vr: Vec<u32> = refs.iter().map(|&r| self.vr(r)).collect();
                    let mut v: Vec<f64> = values.iter().map(|r| r.value()).collect();
                    v.resize(vr.len(), 0.0);
                    let (values, n) = arrays.values(&mut v);
                    fmi3SetFloat64(c, arrays.refs(&vr), vr.len(), values, n)
                }
                Op::GetFloat64 { refs, arrays } => {
                    let vr: Vec<u32> = refs.iter().map(|&r| self.vr(r)).collect();
                    let mut v = vec![f64::NAN; vr.len()];
                    let (values, n) = arrays.values(&mut v);
                    fmi3GetFloat64(c, arrays.refs(&vr), vr.len(), values, n)
                }
                Op::GetOutputs => self.outputs_finite(),
                Op::SetInt32 { r, value } => {
                    let vr = [self.vr(*r)];
                    fmi3SetInt32(c, vr.as_ptr(), 1, value, 1)
                }
                Op::SetBoolean { r, value } => {
                    let vr = [self.vr(*r)];
                    fmi3SetBoolean(c, vr.as_ptr(), 1, value, 1)
                }
                Op::SetUInt64 { r, value } => {
                    let vr = [match (r, self.facts.structural.first()) {
                        (Ref::Known(_), Some(&s)) => s,
                        _ => self.vr(*r),
                    }];
                    fmi3SetUInt64(c, vr.as_ptr(), 1, value, 1)
                }
                Op::GetUInt64 { r } => {
                    let vr = [self.vr(*r)];
                    let mut value = 0u64;
                    fmi3GetUInt64(c, vr.as_ptr(), 1, &mut value, 1)
                }
                Op::SetTime { t } => fmi3SetTime(c, t.value()),
                Op::SetStates { x, short } => {
                    let mut v: Vec<f64> = x.iter().map(|r| r.value()).collect();
                    v.resize(self.states, 0.0);
                    let n = if *short {
                        v.len().saturating_sub(1)
                    } else {
                        v.len()
                    };
                    fmi3SetContinuousStates(c, v.as_ptr(), n)
                }
                Op::GetDerivatives => {
                    let mut v = vec![f64::NAN; self.states];
                    let status = fmi3GetContinuousStateDerivatives(c, v.as_mut_ptr(), v.len());
                    if status == fmi3OK {
                        assert!(v.iter().all(|d| d.is_finite()), "derivatives {v:?}");
                    }
                    status
                }
                Op::CompletedIntegratorStep => {
                    let (mut event, mut terminate) = (0u8, 0u8);
                    fmi3CompletedIntegratorStep(c, fmi3True, &mut event, &mut terminate)
                }
                Op::Adjoint => {
                    let (vr, mut out) = ([0u32], [0.0f64]);
                    let status = fmi3GetAdjointDerivative(
                        c,
                        vr.as_ptr(),
                        1,
                        vr.as_ptr(),
                        1,
                        [1.0].as_ptr(),
                        1,
                        out.as_mut_ptr(),
                        1,
                    );
                    assert_eq!(status, fmi3Error, "an undeclared capability answered");
                    status
                }
                Op::GetKnown { picks } => {
                    let known = &self.facts.float64;
                    let vr: Vec<u32> = picks
                        .iter()
                        .map(|&i| known[usize::from(i) % known.len()])
                        .collect();
                    let mut v = vec![f64::NAN; vr.len()];
                    let status = fmi3GetFloat64(c, vr.as_ptr(), vr.len(), v.as_mut_ptr(), v.len());
                    if status == fmi3OK {
                        assert!(
                            v.iter().all(|x| x.is_finite()),
                            "fmi3OK with non-finite values of {vr:?} in {:?}: {v:?}",
                            self.state
                        );
                    }
                    self.expect = Expectation::Ok;
                    status
                }
                Op::GetFmuState { slot } => {
                    let (held, _, _) = &mut self.slots[slot.index()];
                    let status = fmi3GetFMUState(c, held);
                    if status == fmi3OK {
                        assert!(!held.is_null(), "fmi3OK without a state");
                        self.slots[slot.index()].1 = self.state;
                        self.slots[slot.index()].2 = self.time;
                    }
                    self.expect = Expectation::Ok;
                    status
                }
                Op::SetFmuState { slot } => {
                    let (held, taken, time) = self.slots[slot.index()];
                    self.expect = if held.is_null() {
                        Expectation::Refused
                    } else {
                        Expectation::OkInto(taken, time)
                    };
                    fmi3SetFMUState(c, held)
                }
                Op::FreeFmuState { slot } => {
                    let (held, _, _) = &mut self.slots[slot.index()];
                    // §2.2.6.7: freeing NULL is ignored; the slot comes back NULL.
                    let status = fmi3FreeFMUState(c, held);
                    assert!(held.is_null(), "fmi3FreeFMUState left the slot set");
                    self.expect = Expectation::Ok;
                    status
                }
                Op::SerializeFmuState { slot, short } => {
                    let (held, taken, time) = self.slots[slot.index()];
                    if held.is_null() {
                        self.expect = Expectation::Refused;
                        let mut size = 0;
                        return fmi3SerializedFMUStateSize(c, held, &mut size);
                    }
                    let mut size = 0usize;
                    let status = fmi3SerializedFMUStateSize(c, held, &mut size);
                    if status != fmi3OK {
                        self.expect = Expectation::Ok;
                        return status;
                    }
                    assert!(size > 0, "a serialised state of no bytes");
                    let mut bytes = vec![0u8; size - usize::from(*short)];
                    let status = fmi3SerializeFMUState(c, held, bytes.as_mut_ptr(), bytes.len());
                    if status == fmi3OK {
                        self.bytes = Some((bytes, taken, time));
                    }
                    self.expect = if *short {
                        Expectation::Refused
                    } else {
                        Expectation::Ok
                    };
                    status
                }
                Op::DeserializeFmuState { slot, keep, flip } => {
                    let Some((mut bytes, taken, time)) = self.bytes.clone() else {
                        // Nothing serialised yet: no bytes at all.
                        let mut fresh = ptr::null_mut();
                        self.expect = Expectation::Refused;
                        return fmi3DeserializeFMUState(c, ptr::null(), 0, &mut fresh);
                    };
                    let truncated = keep.is_some_and(|k| usize::from(k) < bytes.len());
                    if let Some(k) = keep {
                        bytes.truncate(usize::from(*k));
                    }
                    if let Some((at, mask)) = flip.filter(|&(_, m)| m != 0) {
                        if !bytes.is_empty() {
                            let i = usize::from(at) % bytes.len();
                            bytes[i] ^= mask;
                        }
                    }
                    let mut fresh = ptr::null_mut();
                    let status =
                        fmi3DeserializeFMUState(c, bytes.as_ptr(), bytes.len(), &mut fresh);
                    if status == fmi3OK {
                        assert!(!fresh.is_null(), "fmi3OK without a state");
                        let (held, _, _) = &mut self.slots[slot.index()];
                        if !held.is_null() {
                            fmi3FreeFMUState(c, held);
                        }
                        self.slots[slot.index()] = (fresh, taken, time);
                    } else {
                        assert!(fresh.is_null(), "a refused deserialisation wrote a state");
                    }
                    self.expect = if truncated {
                        Expectation::Refused
                    } else if flip.is_some_and(|(_, m)| m != 0) {
                        // A flipped byte may still be a valid state: either answer.
                        Expectation::Any
                    } else {
                        Expectation::Ok
                    };
                    status
                }
            }
        }
    }
}

/// Decodes `data` into an [`Input`] and runs it; panics on a broken invariant.
pub fn run(data: &[u8]) {
    if let Some(input) = decode::<Input>(data) {
        let _ = execute(&input);
    }
}

/// Runs the calls of `input` against the shadow; the shadow's state after each call (empty
/// if the instantiation was refused).
pub fn execute(input: &Input) -> Vec<Shadow> {
    let facts = input.entry.facts();
    let me = facts.model_exchange;
    let mut visited = Vec::new();
    let Some(mut fmu) = instantiate(input, facts) else {
        return visited;
    };
    fmu.log.take();
    for op in input.ops.iter().take(64) {
        let before = fmu.state;
        let gets = matches!(
            op,
            Op::GetKnown { .. } | Op::GetFloat64 { .. } | Op::GetUInt64 { .. } | Op::GetOutputs
        );
        let judged = if gets && fmu.get_refused() {
            Some(false)
        } else {
            allowed(op, before, me)
        };
        fmu.expect = Expectation::Any;
        let status = fmu.call(op);
        let logged = fmu.log.take();
        let what = format!("{op:?} in {before:?} on {:?}", input.entry);
        assert!(
            (fmi3OK..fmi3Fatal).contains(&status),
            "{what}: status {status}"
        );
        assert!(
            logged
                .iter()
                .all(|(s, m)| *s != fmi3Fatal && !m.contains("panic")),
            "{what}: a panic was caught at the boundary: {logged:?}"
        );
        if judged == Some(false) {
            assert_eq!(
                status, fmi3Error,
                "{what}: a forbidden call was not refused"
            );
        }
        let restored = match fmu.expect {
            Expectation::Refused => {
                assert_eq!(
                    status, fmi3Error,
                    "{what}: an invalid argument was accepted"
                );
                None
            }
            Expectation::Ok | Expectation::OkInto(..) if judged == Some(true) => {
                assert_eq!(status, fmi3OK, "{what}: an allowed call failed: {logged:?}");
                match fmu.expect {
                    Expectation::OkInto(mode, time) => {
                        fmu.time = time;
                        Some(mode)
                    }
                    _ => None,
                }
            }
            _ => None,
        };
        if status >= fmi3Discard {
            assert!(
                logged.iter().any(|(s, _)| *s == status),
                "{what}: status {status} without a logged reason: {logged:?}"
            );
        }
        let sets = matches!(
            op,
            Op::SetFloat64 { .. } | Op::SetInt32 { .. } | Op::SetBoolean { .. } | Op::SetUInt64 { .. }
        );
        fmu.set_in_step = match op {
            _ if sets && status <= fmi3Warning && before == Shadow::Step => fmu.event_mode_used,
            Op::DoStep { .. } | Op::EnterEventMode | Op::Reset | Op::SetFmuState { .. } => false,
            _ => fmu.set_in_step,
        };
        fmu.state = if let Some(mode) = restored {
            mode
        } else if status <= fmi3Warning {
            next(op, before, me, fmu.event_mode_used)
        } else if status == fmi3Error {
            Shadow::Terminated
        } else {
            before
        };
        if status == fmi3Error && !matches!(op, Op::Reset) {
            // Terminated refuses stepping and initialising from here on (§2.3.1).
            let mut probe = Op::EnterInit {
                tolerance: None,
                start: Real::Zero,
                stop: None,
            };
            if me {
                probe = Op::SetStates {
                    x: Vec::new(),
                    short: false,
                };
            }
            assert_eq!(
                fmu.call(&probe),
                fmi3Error,
                "{what}: not Terminated after it"
            );
            fmu.log.take();
        }
        if !fmu.get_refused() {
            fmu.outputs_finite();
        }
        visited.push(fmu.state);
    }
    visited
}

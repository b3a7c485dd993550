//! Target `fmi_calls`: random sequences of FMI co-simulation calls with random arguments on
//! two instances of one model (and one of another, for foreign states), through the exported
//! C functions.
//!
//! A shadow of the standard's state machine (written here from the standard, not taken from
//! `src/fmi/state.rs`) predicts what each call may return. Invariants: no panic (none escapes,
//! none is caught at the boundary either), every status is a valid non-fatal one, a refused call
//! logs why, a call the state forbids is refused, an instance in Error refuses stepping,
//! setting and initialising, no NaN or Inf in any Real output after an OK status, and
//! `fmi2LastSuccessfulTime` is the time the importer stepped to.

use crate::common::Fmu;
use crate::{assert_no_panic, assert_status, Real};
use arbitrary::Arbitrary;
use hdd_servo_fmu::fmi::exports::*;
use hdd_servo_fmu::fmi::model::{Access, Causality, Model, Variable};
use hdd_servo_fmu::fmi::types::*;
use hdd_servo_fmu::models::adaptive::AdaptiveFmu;
use hdd_servo_fmu::models::pid::PidFmu;
use hdd_servo_fmu::models::plant::PlantFmu;
use hdd_servo_fmu::models::servo_loop::LoopFmu;
use std::ffi::c_char;
use std::ptr;

/// The models, by index: what an instance is and what its variables are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Plant,
    Adaptive,
    Pid,
    Loop,
}

impl Kind {
    pub const ALL: [Kind; 4] = [Kind::Plant, Kind::Adaptive, Kind::Pid, Kind::Loop];

    pub fn instantiate(self, name: &str) -> Fmu {
        match self {
            Kind::Plant => Fmu::product::<PlantFmu>(name),
            Kind::Adaptive => Fmu::product::<AdaptiveFmu>(name),
            Kind::Pid => Fmu::product::<PidFmu>(name),
            Kind::Loop => Fmu::product::<LoopFmu>(name),
        }
    }

    /// The value references of the Real outputs.
    fn outputs(self) -> Vec<u32> {
        fn of<M: Model>() -> Vec<u32> {
            M::variables()
                .iter()
                .filter(|v| {
                    v.causality == Causality::Output && matches!(v.access, Access::Real { .. })
                })
                .map(|v| v.value_reference)
                .collect()
        }
        match self {
            Kind::Plant => of::<PlantFmu>(),
            Kind::Adaptive => of::<AdaptiveFmu>(),
            Kind::Pid => of::<PidFmu>(),
            Kind::Loop => of::<LoopFmu>(),
        }
    }

    /// `(value reference, type: 0 Real, 1 Integer, 2 Boolean)` of every variable.
    fn variables(self) -> Vec<(u32, u8)> {
        fn of<M: Model>() -> Vec<(u32, u8)> {
            M::variables()
                .iter()
                .map(|v: &Variable<M>| (v.value_reference, kind(&v.access)))
                .collect()
        }
        fn kind<M>(a: &Access<M>) -> u8 {
            match a {
                Access::Real { .. } => 0,
                Access::Integer { .. } => 1,
                Access::Boolean { .. } => 2,
            }
        }
        match self {
            Kind::Plant => of::<PlantFmu>(),
            Kind::Adaptive => of::<AdaptiveFmu>(),
            Kind::Pid => of::<PidFmu>(),
            Kind::Loop => of::<LoopFmu>(),
        }
    }
}

/// A value reference: one of the model's, or any number.
#[derive(Arbitrary, Debug, Clone, Copy)]
pub enum Ref {
    Known(u8),
    Raw(u32),
}

/// How the array arguments are passed.
#[derive(Arbitrary, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arrays {
    Valid,
    NullVr,
    NullValue,
    /// `nvr` so large that no array of it can exist.
    Overflow,
}

/// The `currentCommunicationPoint` of a step.
#[derive(Arbitrary, Debug, Clone, Copy)]
pub enum Time {
    Now,
    NowPlus(Real),
    Absolute(Real),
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
    DoStep {
        i: u8,
        t: Time,
        h: Real,
        repeat: u8,
    },
    SetReal {
        i: u8,
        refs: Vec<Ref>,
        values: Vec<Real>,
        arrays: Arrays,
    },
    GetReal {
        i: u8,
        refs: Vec<Ref>,
        arrays: Arrays,
    },
    SetInteger {
        i: u8,
        refs: Vec<Ref>,
        values: Vec<i32>,
        arrays: Arrays,
    },
    GetInteger {
        i: u8,
        refs: Vec<Ref>,
        arrays: Arrays,
    },
    SetBoolean {
        i: u8,
        refs: Vec<Ref>,
        values: Vec<i32>,
        arrays: Arrays,
    },
    GetBoolean {
        i: u8,
        refs: Vec<Ref>,
        arrays: Arrays,
    },
    GetString {
        i: u8,
        refs: Vec<Ref>,
        arrays: Arrays,
    },
    GetState {
        i: u8,
        slot: u8,
        in_place: bool,
    },
    SetState {
        i: u8,
        slot: u8,
        null: bool,
    },
    FreeState {
        i: u8,
        slot: u8,
    },
    Serialize {
        i: u8,
        slot: u8,
        buffer: u8,
        short_by: u8,
    },
    Deserialize {
        i: u8,
        buffer: u8,
        slot: u8,
        flip: Option<(u16, u8)>,
        truncate: Option<u16>,
    },
    GetRealStatus {
        i: u8,
        kind: i32,
        null: bool,
    },
    GetStatus {
        i: u8,
        kind: i32,
    },
    SetDebugLogging {
        i: u8,
        on: bool,
        categories: Vec<u8>,
    },
    Reinstantiate {
        i: u8,
    },
    NullInstance {
        which: u8,
    },
}

/// The input: which model gets the two instances, then the calls.
#[derive(Arbitrary, Debug)]
pub struct Input {
    pub model: u8,
    pub ops: Vec<Op>,
}

/// The shadow's view of an instance's life-cycle state.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    Instantiated,
    Init,
    StepComplete,
    Terminated,
    Error,
    /// A call whose outcome the standard leaves open (e.g. `fmi2Terminate` in Error): no
    /// prediction until a reset or a restored state.
    Unknown,
}

#[derive(Debug, Clone, Copy)]
struct Shadow {
    phase: Phase,
    time: f64,
    stop: Option<f64>,
}

impl Shadow {
    fn fresh() -> Self {
        Self {
            phase: Phase::Instantiated,
            time: 0.0,
            stop: None,
        }
    }
}

/// Slack of the communication-point check (the standard leaves it to the FMU; ours is
/// `1e-9·max(1, |t|)`, documented in the README).
const TIME_TOLERANCE: f64 = 1e-9;

struct Slot {
    state: fmi2FMUstate,
    shadow: Shadow,
}

struct Bytes {
    bytes: Vec<u8>,
    shadow: Shadow,
}

struct Instance {
    kind: Kind,
    fmu: Fmu,
    shadow: Shadow,
}

/// Per model: saved states and serialised buffers, shared by that model's instances.
struct Pool {
    slots: [Option<Slot>; 4],
    buffers: [Option<Bytes>; 2],
}

struct World {
    instances: Vec<Instance>,
    /// Indexed like `Kind::ALL`.
    pools: Vec<Pool>,
}

fn name(i: usize) -> String {
    format!("fuzz{i}")
}

/// Decodes `data` and runs it; panics on a broken invariant.
pub fn run(data: &[u8]) {
    if let Some(input) = crate::decode::<Input>(data) {
        execute(&input);
    }
}

pub fn execute(input: &Input) {
    let count = Kind::ALL.len();
    let main = Kind::ALL[usize::from(input.model) % count];
    let other = Kind::ALL[(usize::from(input.model) + 1) % count];
    let kinds = [main, main, other];
    let mut world = World {
        instances: kinds
            .iter()
            .enumerate()
            .map(|(i, &kind)| Instance {
                kind,
                fmu: kind.instantiate(&name(i)),
                shadow: Shadow::fresh(),
            })
            .collect(),
        pools: (0..Kind::ALL.len())
            .map(|_| Pool {
                slots: Default::default(),
                buffers: Default::default(),
            })
            .collect(),
    };
    for (n, op) in input.ops.iter().take(256).enumerate() {
        world.apply(op, n);
    }
    // Every state is freed through an instance of its model before the instances go.
    for (k, pool) in world.pools.iter_mut().enumerate() {
        let kind = Kind::ALL[k];
        for slot in pool.slots.iter_mut() {
            if let Some(mut s) = slot.take() {
                let owner = world
                    .instances
                    .iter()
                    .find(|i| i.kind == kind)
                    .expect("an owner");
                // SAFETY: a live state of this model and a live instance of it.
                let status = unsafe { fmi2FreeFMUstate(owner.fmu.c, &mut s.state) };
                assert_eq!(status, fmi2OK);
            }
        }
    }
    for instance in &world.instances {
        assert_no_panic(&instance.fmu.log, "end of run");
    }
}

fn pool_index(kind: Kind) -> usize {
    Kind::ALL
        .iter()
        .position(|&k| k == kind)
        .expect("a listed kind")
}

/// Calls the state machine refuses, per phase (FMI 2.0 §4.2.4 table, with the lenient
/// points the README documents: getters before initialisation, reset and terminate after
/// an error).
fn forbidden(op: &Op, phase: Phase) -> bool {
    use Phase::*;
    match op {
        Op::Setup { .. } | Op::EnterInit { .. } => phase != Instantiated,
        Op::ExitInit { .. } => phase != Init,
        Op::DoStep { .. } => phase != StepComplete,
        Op::SetReal { .. } | Op::SetInteger { .. } | Op::SetBoolean { .. } => {
            !matches!(phase, Instantiated | Init | StepComplete)
        }
        Op::Terminate { .. } => !matches!(phase, StepComplete | Error),
        Op::GetRealStatus { .. } | Op::GetStatus { .. } => {
            !matches!(phase, StepComplete | Terminated | Error)
        }
        _ => false,
    }
}

/// What the loop FMU's refusal of a step says (its period is the default's in every run: no
/// operation sets parameters by name).
const LOOP_STEP_REFUSED: &str = "sampling periods of";

/// Whether the loop FMU at its default period takes a step of `h`: whole periods, 1e7 at most.
fn loop_step_is_whole(h: f64) -> bool {
    let periods = (h / 1e-4).round();
    (1.0..=1e7).contains(&periods) && (periods * 1e-4 - h).abs() <= 1e-9 * h
}

/// The argument errors of `fmi2DoStep`, which leave the state as it was.
const STEP_ARGUMENT_ERRORS: [&str; 3] = [
    "communicationStepSize",
    "is not the instance's time",
    "after stopTime",
];

impl World {
    fn apply(&mut self, op: &Op, n: usize) {
        let what = format!("op {n}: {op:?}");
        let i = match op {
            Op::NullInstance { which } => {
                null_instance(*which, &what);
                return;
            }
            Op::Setup { i, .. }
            | Op::EnterInit { i }
            | Op::ExitInit { i }
            | Op::Terminate { i }
            | Op::Reset { i }
            | Op::DoStep { i, .. }
            | Op::SetReal { i, .. }
            | Op::GetReal { i, .. }
            | Op::SetInteger { i, .. }
            | Op::GetInteger { i, .. }
            | Op::SetBoolean { i, .. }
            | Op::GetBoolean { i, .. }
            | Op::GetString { i, .. }
            | Op::GetState { i, .. }
            | Op::SetState { i, .. }
            | Op::FreeState { i, .. }
            | Op::Serialize { i, .. }
            | Op::Deserialize { i, .. }
            | Op::GetRealStatus { i, .. }
            | Op::GetStatus { i, .. }
            | Op::SetDebugLogging { i, .. }
            | Op::Reinstantiate { i } => usize::from(*i) % self.instances.len(),
        };
        let before = self.instances[i].shadow;
        let known = before.phase != Phase::Unknown;
        let status = self.call(i, op, &what);
        assert_status(status, &what);
        let instance = &self.instances[i];
        let log = &instance.fmu.log;
        assert_no_panic(log, &what);
        if status == fmi2Error && !matches!(op, Op::Reinstantiate { .. }) {
            assert!(
                log.entries()
                    .iter()
                    .any(|e| e.status == fmi2Error && !e.message.is_empty()),
                "{what}: fmi2Error without a log line saying why"
            );
        }
        if known && forbidden(op, before.phase) {
            assert_eq!(
                status, fmi2Error,
                "{what}: allowed in phase {:?}",
                before.phase
            );
        }
        if before.phase == Phase::Error
            && matches!(
                op,
                Op::DoStep { .. }
                    | Op::SetReal { .. }
                    | Op::SetInteger { .. }
                    | Op::SetBoolean { .. }
                    | Op::Setup { .. }
                    | Op::EnterInit { .. }
                    | Op::ExitInit { .. }
            )
        {
            assert_ne!(status, fmi2OK, "{what}: an instance in Error accepted it");
        }
        log.clear();
    }

    /// Makes the call, updates the shadow, checks what depends on the call's own contract.
    fn call(&mut self, i: usize, op: &Op, what: &str) -> fmi2Status {
        let kind = self.instances[i].kind;
        let c = self.instances[i].fmu.c;
        let shadow = self.instances[i].shadow;
        let variables = kind.variables();
        let refs = |refs: &[Ref]| -> Vec<u32> {
            refs.iter()
                .take(64)
                .map(|r| match *r {
                    Ref::Known(k) => variables[usize::from(k) % variables.len()].0,
                    Ref::Raw(v) => v,
                })
                .collect()
        };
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
                let (start, stop) = (experiment.start, experiment.stop);
                if shadow.phase == Phase::Instantiated {
                    assert_eq!(status == fmi2OK, valid, "{what}");
                }
                if status == fmi2OK {
                    self.instances[i].shadow = Shadow {
                        phase: shadow.phase,
                        time: start,
                        stop,
                    };
                }
            }
            Op::EnterInit { .. } => {
                // SAFETY: a live instance.
                status = unsafe { fmi2EnterInitializationMode(c) };
                if shadow.phase == Phase::Instantiated {
                    assert_eq!(status, fmi2OK, "{what}");
                }
                if status == fmi2OK {
                    self.instances[i].shadow.phase = Phase::Init;
                }
            }
            Op::ExitInit { .. } => {
                // SAFETY: a live instance.
                status = unsafe { fmi2ExitInitializationMode(c) };
                if shadow.phase == Phase::Init {
                    self.instances[i].shadow.phase = if status == fmi2OK {
                        Phase::StepComplete
                    } else {
                        Phase::Error
                    };
                }
                if status == fmi2OK {
                    self.check_outputs(i, what);
                }
            }
            Op::Terminate { .. } => {
                // SAFETY: a live instance.
                status = unsafe { fmi2Terminate(c) };
                match shadow.phase {
                    Phase::StepComplete => {
                        assert_eq!(status, fmi2OK, "{what}");
                        self.instances[i].shadow.phase = Phase::Terminated;
                    }
                    Phase::Error => self.instances[i].shadow.phase = Phase::Unknown,
                    _ => {}
                }
            }
            Op::Reset { .. } => {
                // SAFETY: a live instance.
                status = unsafe { fmi2Reset(c) };
                assert_eq!(
                    status, fmi2OK,
                    "{what}: reset is allowed in every state but Fatal"
                );
                self.instances[i].shadow = Shadow::fresh();
            }
            Op::DoStep { t, h, repeat, .. } => {
                let mut last = fmi2OK;
                // A few steps in a row, so that sequences get somewhere in time.
                for _ in 0..=(repeat % 8) {
                    let now = self.instances[i].shadow.time;
                    let t = match *t {
                        Time::Now => now,
                        Time::NowPlus(d) => now + d.value(),
                        Time::Absolute(a) => a.value(),
                    };
                    let h = h.value();
                    // SAFETY: a live instance.
                    last = unsafe { fmi2DoStep(c, t, h, fmi2True) };
                    let phase = self.instances[i].shadow.phase;
                    if phase != Phase::StepComplete {
                        break;
                    }
                    let stop = self.instances[i].shadow.stop;
                    let slack = TIME_TOLERANCE * now.abs().max(1.0);
                    // The loop FMU takes whole numbers of its sampling periods only (a model
                    // error, unlike the layer's argument checks: the instance is then in Error).
                    let whole = kind != Kind::Loop || loop_step_is_whole(h);
                    let clearly_valid = whole
                        && h.is_finite()
                        && h > 0.0
                        && t == now
                        && stop.is_none_or(|s| t + h <= s);
                    let clearly_invalid = !(h.is_finite() && h > 0.0 && t.is_finite())
                        || (t - now).abs() > 2.0 * slack
                        || stop
                            .is_some_and(|s| t + h > s + 2.0 * TIME_TOLERANCE * s.abs().max(1.0));
                    if clearly_invalid {
                        assert_eq!(last, fmi2Error, "{what}: invalid arguments accepted");
                    }
                    if last == fmi2OK {
                        self.instances[i].shadow.time = t + h;
                        self.check_outputs(i, what);
                    } else if last == fmi2Discard {
                        // A result that would not be finite: refused, the instance left
                        // where it was, its time the step's start.
                        assert_eq!(
                            last_successful_time(c).map(f64::to_bits),
                            Some(now.to_bits()),
                            "{what}: a discarded step moved the time"
                        );
                        self.check_outputs(i, what);
                        break;
                    } else {
                        let log = self.instances[i].fmu.log.entries();
                        let message = log.last().map(|e| e.message.clone()).unwrap_or_default();
                        let argument = STEP_ARGUMENT_ERRORS.iter().any(|s| message.contains(s))
                            && !message.contains(LOOP_STEP_REFUSED);
                        if clearly_valid {
                            assert!(!argument, "{what}: valid arguments refused: {message}");
                        }
                        if !argument {
                            self.instances[i].shadow.phase = Phase::Error;
                        }
                        break;
                    }
                }
                status = last;
            }
            Op::SetReal {
                refs: r,
                values,
                arrays,
                ..
            } => {
                let vr = refs(r);
                let value: Vec<f64> = (0..vr.len())
                    .map(|k| values.get(k).map_or(0.0, |v| v.value()))
                    .collect();
                let (pv, pval, n) = pointers(&vr, &value, *arrays);
                // SAFETY: arrays of `n` elements, NULL, or a length no array can have.
                status = unsafe { fmi2SetReal(c, pv, n, pval) };
                self.expect_array_error(i, *arrays, n, status, what);
            }
            Op::SetInteger {
                refs: r,
                values,
                arrays,
                ..
            }
            | Op::SetBoolean {
                refs: r,
                values,
                arrays,
                ..
            } => {
                let vr = refs(r);
                let value: Vec<i32> = (0..vr.len())
                    .map(|k| values.get(k).copied().unwrap_or(0))
                    .collect();
                let (pv, pval, n) = pointers(&vr, &value, *arrays);
                let set = if matches!(op, Op::SetInteger { .. }) {
                    fmi2SetInteger
                } else {
                    fmi2SetBoolean
                };
                // SAFETY: as above.
                status = unsafe { set(c, pv, n, pval) };
                self.expect_array_error(i, *arrays, n, status, what);
            }
            Op::GetReal {
                refs: r, arrays, ..
            } => {
                let vr = refs(r);
                let mut value = vec![f64::NAN; vr.len()];
                let (pv, pval, n) = pointers_mut(&vr, &mut value, *arrays);
                // SAFETY: as above.
                status = unsafe { fmi2GetReal(c, pv, n, pval) };
                self.expect_array_error(i, *arrays, n, status, what);
                if status == fmi2OK {
                    assert!(
                        value.iter().all(|v| v.is_finite()),
                        "{what}: OK with {value:?}"
                    );
                }
            }
            Op::GetInteger {
                refs: r, arrays, ..
            }
            | Op::GetBoolean {
                refs: r, arrays, ..
            } => {
                let boolean = matches!(op, Op::GetBoolean { .. });
                let vr = refs(r);
                let mut value = vec![7i32; vr.len()];
                let (pv, pval, n) = pointers_mut(&vr, &mut value, *arrays);
                let get = if boolean {
                    fmi2GetBoolean
                } else {
                    fmi2GetInteger
                };
                // SAFETY: as above.
                status = unsafe { get(c, pv, n, pval) };
                self.expect_array_error(i, *arrays, n, status, what);
                if boolean && status == fmi2OK {
                    assert!(
                        value.iter().all(|&b| b == fmi2True || b == fmi2False),
                        "{what}: {value:?}"
                    );
                }
            }
            Op::GetString {
                refs: r, arrays, ..
            } => {
                let vr = refs(r);
                let mut value: Vec<*const c_char> = vec![ptr::null(); vr.len()];
                let (pv, pval, n) = pointers_mut(&vr, &mut value, *arrays);
                // SAFETY: as above.
                status = unsafe { fmi2GetString(c, pv, n, pval) };
                self.expect_array_error(i, *arrays, n, status, what);
            }
            Op::GetState { slot, in_place, .. } => {
                let k = pool_index(kind);
                let s = usize::from(*slot) % 4;
                let mut state = match (&self.pools[k].slots[s], in_place) {
                    (Some(existing), true) => existing.state,
                    _ => {
                        self.free_slot(k, s);
                        ptr::null_mut()
                    }
                };
                // SAFETY: a live instance and a slot holding NULL or a state of its model.
                status = unsafe { fmi2GetFMUstate(c, &mut state) };
                if known(shadow) {
                    assert_eq!(status, fmi2OK, "{what}");
                }
                if status == fmi2OK {
                    self.pools[k].slots[s] = Some(Slot { state, shadow });
                } else if !state.is_null() && !*in_place {
                    panic!("{what}: a failed fmi2GetFMUstate handed out a state");
                }
            }
            Op::SetState { slot, null, .. } => {
                let s = usize::from(*slot) % 4;
                if *null {
                    // SAFETY: NULL, which must be refused.
                    status = unsafe { fmi2SetFMUstate(c, ptr::null_mut()) };
                    assert_eq!(status, fmi2Error, "{what}");
                } else {
                    // The slot of this model, or the same slot of another model's pool.
                    let foreign = slot & 0x80 != 0;
                    let k = if foreign {
                        pool_index(self.instances[(i + 1) % 3].kind)
                    } else {
                        pool_index(kind)
                    };
                    let Some(saved) = &self.pools[k].slots[s] else {
                        return fmi2OK;
                    };
                    // SAFETY: a live state (of this model or, deliberately, of another).
                    status = unsafe { fmi2SetFMUstate(c, saved.state) };
                    let same_model = Kind::ALL[k] == kind;
                    if !same_model {
                        assert_eq!(
                            status, fmi2Error,
                            "{what}: a foreign model's state accepted"
                        );
                    } else if known(shadow) {
                        assert_eq!(status, fmi2OK, "{what}");
                    }
                    if status == fmi2OK {
                        self.instances[i].shadow = saved.shadow;
                    }
                }
            }
            Op::FreeState { slot, .. } => {
                let k = pool_index(kind);
                self.free_slot(k, usize::from(*slot) % 4);
                status = fmi2OK;
            }
            Op::Serialize {
                slot,
                buffer,
                short_by,
                ..
            } => {
                let k = pool_index(kind);
                let Some(saved) = &self.pools[k].slots[usize::from(*slot) % 4] else {
                    return fmi2OK;
                };
                let state = saved.state;
                let saved_shadow = saved.shadow;
                let mut size = 0usize;
                // SAFETY: a live state of this model and a writable size.
                status = unsafe { fmi2SerializedFMUstateSize(c, state, &mut size) };
                if status != fmi2OK {
                    assert!(!known(shadow), "{what}: size refused");
                    return status;
                }
                let short = usize::from(*short_by).min(size);
                let mut bytes = vec![0u8; size - short];
                // SAFETY: a buffer of `bytes.len()` bytes.
                let status2 = unsafe {
                    fmi2SerializeFMUstate(c, state, bytes.as_mut_ptr().cast(), bytes.len())
                };
                assert_status(status2, what);
                if short > 0 {
                    assert_eq!(status2, fmi2Error, "{what}: a too-short buffer accepted");
                } else if status2 == fmi2OK {
                    self.pools[k].buffers[usize::from(*buffer) % 2] = Some(Bytes {
                        bytes,
                        shadow: saved_shadow,
                    });
                }
                return status2;
            }
            Op::Deserialize {
                buffer,
                slot,
                flip,
                truncate,
                ..
            } => {
                let foreign = buffer & 0x80 != 0;
                let k = if foreign {
                    pool_index(self.instances[(i + 1) % 3].kind)
                } else {
                    pool_index(kind)
                };
                let Some(source) = &self.pools[k].buffers[usize::from(*buffer) % 2] else {
                    return fmi2OK;
                };
                let mut bytes = source.bytes.clone();
                let source_shadow = source.shadow;
                let mut changed = crate::flip_byte(&mut bytes, *flip);
                if let Some(cut) = truncate {
                    let cut = usize::from(*cut) % (bytes.len() + 1);
                    if cut < bytes.len() {
                        bytes.truncate(cut);
                        changed = true;
                    }
                }
                let mut state: fmi2FMUstate = ptr::null_mut();
                // SAFETY: a buffer of `bytes.len()` bytes and a writable slot holding NULL.
                status = unsafe {
                    fmi2DeSerializeFMUstate(c, bytes.as_ptr().cast(), bytes.len(), &mut state)
                };
                let same_model = Kind::ALL[k] == kind;
                if changed || !same_model {
                    assert_eq!(
                        status, fmi2Error,
                        "{what}: altered or foreign bytes accepted"
                    );
                } else {
                    assert_eq!(status, fmi2OK, "{what}: its own bytes refused");
                }
                if status == fmi2OK {
                    assert!(!state.is_null(), "{what}");
                    let s = usize::from(*slot) % 4;
                    self.free_slot(pool_index(kind), s);
                    self.pools[pool_index(kind)].slots[s] = Some(Slot {
                        state,
                        shadow: source_shadow,
                    });
                } else {
                    assert!(
                        state.is_null(),
                        "{what}: a refused deserialisation handed out a state"
                    );
                }
            }
            Op::GetRealStatus {
                kind: status_kind,
                null,
                ..
            } => {
                let mut value = f64::NAN;
                let out = if *null {
                    ptr::null_mut()
                } else {
                    &mut value as *mut f64
                };
                // SAFETY: NULL or a writable slot.
                status = unsafe { fmi2GetRealStatus(c, *status_kind, out) };
                if status == fmi2OK && known(shadow) {
                    assert_eq!(*status_kind, fmi2LastSuccessfulTime, "{what}");
                    assert_eq!(
                        value.to_bits(),
                        shadow.time.to_bits(),
                        "{what}: last successful time"
                    );
                }
                if *null {
                    assert_ne!(status, fmi2OK, "{what}");
                }
            }
            Op::GetStatus {
                kind: status_kind, ..
            } => {
                let mut value: fmi2Status = -1;
                // SAFETY: a writable slot.
                status = unsafe { fmi2GetStatus(c, *status_kind, &mut value) };
            }
            Op::SetDebugLogging { on, categories, .. } => {
                const NAMES: [&std::ffi::CStr; 7] = [
                    c"logEvents",
                    c"logCalls",
                    c"logStatusError",
                    c"logStatusDiscard",
                    c"logStatusWarning",
                    c"logAll",
                    c"noSuchCategory",
                ];
                let names: Vec<*const c_char> = categories
                    .iter()
                    .take(8)
                    .map(|&k| NAMES[usize::from(k) % NAMES.len()].as_ptr())
                    .collect();
                // SAFETY: `names.len()` C strings.
                status =
                    unsafe { fmi2SetDebugLogging(c, (*on).into(), names.len(), names.as_ptr()) };
            }
            Op::Reinstantiate { .. } => {
                let instance = &mut self.instances[i];
                instance.fmu = instance.kind.instantiate(&name(i));
                instance.shadow = Shadow::fresh();
                status = fmi2OK;
            }
            Op::NullInstance { .. } => unreachable!("handled before"),
        }
        status
    }

    /// An array argument that is NULL or of an impossible length is refused (when the call
    /// itself is allowed, i.e. the state did not refuse it first).
    fn expect_array_error(
        &self,
        i: usize,
        arrays: Arrays,
        n: usize,
        status: fmi2Status,
        what: &str,
    ) {
        let _ = i;
        if arrays != Arrays::Valid && n > 0 {
            assert_eq!(status, fmi2Error, "{what}: bad arrays accepted");
        }
    }

    /// After an OK initialisation or step: every Real variable reads OK and finite.
    fn check_outputs(&self, i: usize, what: &str) {
        let instance = &self.instances[i];
        let vr: Vec<u32> = instance
            .kind
            .variables()
            .iter()
            .filter(|(_, t)| *t == 0)
            .map(|(r, _)| *r)
            .collect();
        let mut value = vec![f64::NAN; vr.len()];
        // SAFETY: arrays of `vr.len()` elements.
        let status =
            unsafe { fmi2GetReal(instance.fmu.c, vr.as_ptr(), vr.len(), value.as_mut_ptr()) };
        // Outputs are finite after an OK step; a local (a derivative of Model Exchange, say)
        // may still overflow, and is then refused rather than handed out.
        if status != fmi2OK {
            assert_eq!(status, fmi2Error, "{what}: outputs unreadable after OK");
            let log = instance.fmu.log.entries();
            assert!(
                log.iter().any(|e| e.message.contains("never handed out")),
                "{what}: Real variables refused after OK: {log:?}"
            );
            instance.fmu.log.clear();
        }
        assert!(
            value.iter().all(|v| v.is_finite()),
            "{what}: OK, then non-finite outputs {value:?}"
        );
        // The outputs themselves always read.
        let outputs: Vec<u32> = instance.kind.outputs();
        let mut out = vec![f64::NAN; outputs.len()];
        // SAFETY: arrays of `outputs.len()` elements.
        let status = unsafe {
            fmi2GetReal(
                instance.fmu.c,
                outputs.as_ptr(),
                outputs.len(),
                out.as_mut_ptr(),
            )
        };
        assert_eq!(status, fmi2OK, "{what}: outputs unreadable: {out:?}");
        assert!(out.iter().all(|v| v.is_finite()), "{what}: {out:?}");
    }

    fn free_slot(&mut self, k: usize, s: usize) {
        if let Some(mut saved) = self.pools[k].slots[s].take() {
            let owner = self
                .instances
                .iter()
                .find(|i| pool_index(i.kind) == k)
                .expect("an owner");
            // SAFETY: a live state of the owner's model.
            let status = unsafe { fmi2FreeFMUstate(owner.fmu.c, &mut saved.state) };
            assert_eq!(status, fmi2OK, "freeing a saved state");
            assert!(
                saved.state.is_null(),
                "fmi2FreeFMUstate leaves the slot NULL"
            );
        }
    }
}

/// Whether the shadow knows the instance is in a state that allows state handling.
/// `fmi2LastSuccessfulTime` of `c`, if it answers.
fn last_successful_time(c: fmi2Component) -> Option<f64> {
    let mut t = f64::NAN;
    // SAFETY: a live instance and a writable slot.
    let status = unsafe { fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &mut t) };
    (status == fmi2OK).then_some(t)
}

fn known(shadow: Shadow) -> bool {
    shadow.phase != Phase::Unknown
}

fn pointers<T>(vr: &[u32], value: &[T], arrays: Arrays) -> (*const u32, *const T, usize) {
    match arrays {
        Arrays::Valid => (vr.as_ptr(), value.as_ptr(), vr.len()),
        Arrays::NullVr => (ptr::null(), value.as_ptr(), vr.len()),
        Arrays::NullValue => (vr.as_ptr(), ptr::null(), vr.len()),
        Arrays::Overflow => (vr.as_ptr(), value.as_ptr(), usize::MAX / 2 + 1),
    }
}

fn pointers_mut<T>(vr: &[u32], value: &mut [T], arrays: Arrays) -> (*const u32, *mut T, usize) {
    match arrays {
        Arrays::Valid => (vr.as_ptr(), value.as_mut_ptr(), vr.len()),
        Arrays::NullVr => (ptr::null(), value.as_mut_ptr(), vr.len()),
        Arrays::NullValue => (vr.as_ptr(), ptr::null_mut(), vr.len()),
        Arrays::Overflow => (vr.as_ptr(), value.as_mut_ptr(), usize::MAX / 2 + 1),
    }
}

/// Calls on a NULL instance return fmi2Error and touch nothing.
fn null_instance(which: u8, what: &str) {
    let c: fmi2Component = ptr::null_mut();
    let mut x = 0.0;
    let vr = 0u32;
    // SAFETY: NULL instances, which every function must refuse before dereferencing.
    let status = unsafe {
        match which % 6 {
            0 => fmi2DoStep(c, 0.0, 1e-3, fmi2True),
            1 => fmi2GetReal(c, &vr, 1, &mut x),
            2 => fmi2Reset(c),
            3 => fmi2ExitInitializationMode(c),
            4 => fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &mut x),
            _ => {
                fmi2FreeInstance(c);
                fmi2Error
            }
        }
    };
    assert_eq!(status, fmi2Error, "{what}");
}

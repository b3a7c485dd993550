//! The FMI layer's one error type and the `fmi2Status` each error maps to.

use crate::fmi::model::{Causality, ModelError, ValueReference};
use crate::fmi::snapshot::SnapshotError;
use crate::fmi::state::State;
use crate::fmi::types::{fmi2Discard, fmi2Error, fmi2Status, fmi2StatusKind, fmi2Type};
use std::fmt;

/// Why an FMI call failed. Logged once, prefixed with the function's name.
#[derive(Debug, Clone, PartialEq)]
pub enum FmiError {
    /// The call is not allowed in the instance's current state.
    IllegalCallSequence {
        state: State,
    },
    /// A pointer argument the call needs was NULL.
    NullPointer {
        argument: &'static str,
    },
    /// A pointer argument is not aligned for its type.
    Misaligned {
        argument: &'static str,
    },
    /// An array length that no memory can hold.
    LengthOverflow {
        argument: &'static str,
        len: usize,
    },
    /// A string argument is not UTF-8.
    NotUtf8 {
        argument: &'static str,
    },
    /// A number argument outside its domain.
    InvalidArgument {
        argument: &'static str,
        value: f64,
        rule: &'static str,
    },
    /// No variable has this value reference.
    UnknownValueReference {
        vr: ValueReference,
    },
    /// The variable exists but has another type.
    WrongType {
        vr: ValueReference,
        name: &'static str,
        expected: &'static str,
        actual: &'static str,
    },
    /// The variable may not be set now, or not at all.
    NotSettable {
        name: &'static str,
        why: NotSettable,
    },
    /// The model refused a value, its initialisation or a step.
    Model(ModelError),
    /// A communication step size that is not a positive finite number.
    InvalidStep {
        h: f64,
    },
    /// `currentCommunicationPoint` is not the instance's time.
    TimeMismatch {
        expected: f64,
        got: f64,
    },
    /// The step would end after the stop time given to `fmi2SetupExperiment`.
    PastStopTime {
        end: f64,
        stop: f64,
    },
    /// The status kind has no value for this FMU (it never runs asynchronously).
    StatusUnavailable {
        kind: fmi2StatusKind,
    },
    /// A capability this FMU declares it does not have.
    Unsupported {
        why: &'static str,
    },
    Snapshot(SnapshotError),
    UnknownCategory {
        name: String,
    },
    /// No model of this library has the GUID given to `fmi2Instantiate`.
    UnknownModel {
        guid: String,
        known: String,
    },
    UnsupportedFmuType {
        fmu_type: fmi2Type,
    },
    /// A `fmuType` that is neither `fmi2ModelExchange` nor `fmi2CoSimulation`.
    InvalidFmuType {
        fmu_type: fmi2Type,
    },
    /// An array whose length must be the model's number of states or event indicators.
    ArrayLength {
        argument: &'static str,
        given: usize,
        expected: usize,
    },
    /// A value reference that has no place in the Jacobian as `role` ("unknown"/"known").
    NotInJacobian {
        vr: ValueReference,
        name: &'static str,
        role: &'static str,
        expected: &'static str,
    },
    /// Two rows of a model's variable table share a value reference.
    DuplicateValueReference {
        vr: ValueReference,
    },
    /// `fmi2Instantiate` got an instance name that is empty or only white space.
    BlankInstanceName,
    /// Model Exchange: at the states and time the importer set, the model evaluates to a
    /// non-finite number (the importer's solver has left the model's domain).
    NotEvaluable {
        what: &'static str,
        name: &'static str,
        value: f64,
    },
    /// A value the call would hand out is NaN or infinite: it is not handed out (the
    /// caller's array holds NaN instead, which no caller can take for a result).
    NonFinite {
        what: &'static str,
        name: &'static str,
        value: f64,
    },
    /// The step's result would hold a non-finite value; the instance is left as it was
    /// before the step, at `time`.
    StepNotFinite {
        name: &'static str,
        value: f64,
        time: f64,
        end: f64,
    },
    /// The call panicked; the instance is poisoned until it is reset or given a saved state.
    Panic {
        message: String,
    },
    /// FMI 3.0: no model of this library has the `instantiationToken` given.
    UnknownToken {
        token: String,
        known: String,
    },
    /// FMI 3.0: an interface (Model Exchange, Scheduled Execution) the FMU does not offer.
    InterfaceNotOffered {
        identifier: &'static str,
        interface: &'static str,
    },
    /// FMI 3.0: a clocked FMU instantiated with `eventModeUsed = fmi3False` (FMI 3.0.2
    /// §2.3.1: "for FMUs that have clocks, eventModeUsed = fmi3True is required").
    EventModeRequired {
        identifier: &'static str,
    },
    /// FMI 3.0: `eventModeUsed = fmi3True` for an FMU that declares no Event Mode (§2.3.1:
    /// "the flag may only be fmi3True if hasEventMode = true, otherwise the FMU must raise
    /// an error").
    NoEventMode {
        identifier: &'static str,
    },
    /// FMI 3.0, a clocked FMU: a get after a set in Step Mode with no `fmi3DoStep` between
    /// (FMI 3.0.2 §4.2).
    GetAfterSet,
    /// FMI 3.0: the clock refuses the call.
    Clock(ClockRefusal),
}

/// Why a clocked FMU refuses a call: its periodic input clock must tick at each of its
/// ticks, in Event Mode, and nowhere else.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ClockRefusal {
    /// The tick at `tick` (the instance's time) has not been handled in Event Mode yet.
    TickPending { tick: f64 },
    /// A step from `t` to `end` would pass the tick at `tick`, and early return is not
    /// allowed.
    StepSkipsTick { t: f64, end: f64, tick: f64 },
    /// The clock was set active at `time`, which is not its next tick.
    OffTick { time: f64, tick: f64 },
    /// The clock declares `canBeDeactivated="false"`.
    CannotDeactivate,
}

impl fmt::Display for ClockRefusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::TickPending { tick } => write!(
                f,
                "the clock ticks at t = {tick}, and that tick has not been handled: enter Event \
                 Mode, set the clock active, then fmi3UpdateDiscreteStates"
            ),
            Self::StepSkipsTick { t, end, tick } => write!(
                f,
                "the step from t = {t} to t = {end} would pass the clock's tick at t = {tick}: \
                 step to the tick and handle it in Event Mode (or instantiate with \
                 earlyReturnAllowed = fmi3True)"
            ),
            Self::OffTick { time, tick } => write!(
                f,
                "the clock was set active at t = {time}, but its next tick is at t = {tick}"
            ),
            Self::CannotDeactivate => {
                write!(
                    f,
                    "the clock cannot be deactivated (canBeDeactivated=\"false\")"
                )
            }
        }
    }
}

/// Why a variable may not be set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NotSettable {
    /// Outputs and locals are computed by the model.
    Causality(Causality),
    /// A fixed parameter after `fmi2ExitInitializationMode`.
    FixedAfterInitialization,
    /// The model offers no setter.
    ReadOnly,
}

impl FmiError {
    /// The variable the error is about, if it names one that exists (FMI 3.0 messages
    /// reference it as `#<vr>#`).
    pub fn variable(&self) -> Option<ValueReference> {
        match self {
            Self::WrongType { vr, .. } | Self::NotInJacobian { vr, .. } => Some(*vr),
            _ => None,
        }
    }

    /// The status the C function returns for this error.
    pub fn status(&self) -> fmi2Status {
        match self {
            Self::StatusUnavailable { .. } => fmi2Discard,
            // The standard's fmi2Discard for Model Exchange: "a function is outside of its
            // domain"; the solver retries with a smaller step.
            Self::NotEvaluable { .. } => fmi2Discard,
            // The standard's fmi2Discard of fmi2DoStep: the step did not complete, the FMU
            // is where it was (fmi2LastSuccessfulTime) and may be stepped again.
            Self::StepNotFinite { .. } => fmi2Discard,
            // A panic is `fmi2Error`, not `fmi2Fatal`: the standard's fmi2Fatal says every
            // instance is corrupted and none may be called again, but a caught panic poisons
            // only its own instance (there is no shared state), and `fmi2Reset` or
            // `fmi2SetFMUstate` replace its data wholesale: fmi2Error's recovery paths.
            _ => fmi2Error,
        }
    }
}

impl fmt::Display for FmiError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::IllegalCallSequence { state } => {
                write!(f, "illegal call sequence (state {state})")
            }
            Self::NullPointer { argument } => write!(f, "argument `{argument}` is NULL"),
            Self::Misaligned { argument } => write!(f, "argument `{argument}` is misaligned"),
            Self::LengthOverflow { argument, len } => {
                write!(f, "array `{argument}` of {len} elements cannot exist")
            }
            Self::NotUtf8 { argument } => write!(f, "argument `{argument}` is not UTF-8"),
            Self::InvalidArgument {
                argument,
                value,
                rule,
            } => write!(f, "`{argument}` = {value} must be {rule}"),
            Self::UnknownValueReference { vr } => write!(f, "unknown value reference {vr}"),
            Self::WrongType {
                vr,
                name,
                expected,
                actual,
            } => write!(
                f,
                "value reference {vr} (`{name}`) is a {actual} variable, not {expected}"
            ),
            Self::NotSettable { name, why } => match why {
                NotSettable::Causality(c) => {
                    write!(f, "`{name}` is {} and cannot be set", causality_name(*c))
                }
                NotSettable::FixedAfterInitialization => write!(
                    f,
                    "`{name}` is a fixed parameter and cannot be set after initialization"
                ),
                NotSettable::ReadOnly => write!(f, "`{name}` is read-only"),
            },
            Self::Model(e) => e.fmt(f),
            Self::InvalidStep { h } => {
                write!(
                    f,
                    "communicationStepSize = {h} must be a positive finite number"
                )
            }
            Self::TimeMismatch { expected, got } => write!(
                f,
                "currentCommunicationPoint = {got} is not the instance's time {expected}"
            ),
            Self::PastStopTime { end, stop } => {
                write!(f, "the step would end at {end}, after stopTime = {stop}")
            }
            Self::StatusUnavailable { kind } => write!(
                f,
                "status kind {kind} is not available (this FMU never runs asynchronously)"
            ),
            Self::Unsupported { why } => write!(f, "not supported: {why}"),
            Self::Snapshot(e) => e.fmt(f),
            Self::UnknownCategory { name } => write!(f, "unknown log category \"{name}\""),
            Self::UnknownModel { guid, known } => {
                write!(
                    f,
                    "no model with GUID {guid} in this binary (it has {known})"
                )
            }
            Self::UnsupportedFmuType { fmu_type } => write!(
                f,
                "fmuType = {fmu_type}: this FMU supports co-simulation (fmi2CoSimulation) only"
            ),
            Self::InvalidFmuType { fmu_type } => write!(
                f,
                "fmuType = {fmu_type} is neither fmi2ModelExchange (0) nor fmi2CoSimulation (1)"
            ),
            Self::ArrayLength {
                argument,
                given,
                expected,
            } => write!(
                f,
                "array `{argument}` has {given} elements; this model has {expected}"
            ),
            Self::NotInJacobian {
                vr,
                name,
                role,
                expected,
            } => write!(
                f,
                "`{name}` (value reference {vr}) cannot be a {role} of the directional \
                 derivative: it must be {expected}"
            ),
            Self::DuplicateValueReference { vr } => {
                write!(f, "the model's variable table repeats value reference {vr}")
            }
            Self::BlankInstanceName => write!(
                f,
                "instanceName is empty or white space; the standard requires a non-empty name"
            ),
            Self::NotEvaluable { what, name, value } => write!(
                f,
                "{what} `{name}` is {value} at the continuous states and time set: the model \
                 cannot be evaluated there (reduce the step size or restore a state)"
            ),
            Self::NonFinite { what, name, value } => write!(
                f,
                "{what} `{name}` is {value}: a non-finite number is never handed out as a \
                 result (the values set overflow the model's arithmetic); the array holds NaN"
            ),
            Self::StepNotFinite {
                name,
                value,
                time,
                end,
            } => write!(
                f,
                "the step to t = {end} would make `{name}` {value}: refused, the instance is \
                 left at t = {time} as it was before the step (retry with a smaller step or \
                 other inputs, or restore a state)"
            ),
            Self::UnknownToken { token, known } => write!(
                f,
                "no model with instantiationToken {token} in this binary (it has {known})"
            ),
            Self::InterfaceNotOffered {
                identifier,
                interface,
            } => write!(f, "{identifier} does not offer {interface}"),
            Self::EventModeRequired { identifier } => write!(
                f,
                "{identifier} has a clock, so it must be instantiated with eventModeUsed = \
                 fmi3True (FMI 3.0.2 §2.3.1, §4.4); instantiate the plain FMU without the clock \
                 for an importer without Event Mode"
            ),
            Self::NoEventMode { identifier } => write!(
                f,
                "{identifier} declares no Event Mode (hasEventMode=\"false\"), so \
                 eventModeUsed must be fmi3False (FMI 3.0.2 §2.3.1)"
            ),
            Self::Clock(why) => why.fmt(f),
            Self::GetAfterSet => write!(
                f,
                "illegal call sequence: a get after a set with no fmi3DoStep between is not \
                 allowed in Step Mode (FMI 3.0.2 §4.2); a clocked FMU's outputs change at its \
                 ticks, in Event Mode: step first, or set and read in Event Mode"
            ),
            Self::Panic { message } => write!(
                f,
                "internal error (panic: {message}); this instance is unusable until it is \
                 reset or given a saved FMU state (other instances are unaffected)"
            ),
        }
    }
}

impl std::error::Error for FmiError {}

impl From<ModelError> for FmiError {
    fn from(e: ModelError) -> Self {
        Self::Model(e)
    }
}

impl From<SnapshotError> for FmiError {
    fn from(e: SnapshotError) -> Self {
        Self::Snapshot(e)
    }
}

fn causality_name(c: Causality) -> &'static str {
    match c {
        Causality::Parameter => "a parameter",
        Causality::Input => "an input",
        Causality::Output => "an output",
        Causality::Local => "a local variable",
    }
}

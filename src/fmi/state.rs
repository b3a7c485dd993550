//! The FMI 2.0 co-simulation state machine: the states and which call each one allows.

use serde::{Deserialize, Serialize};
use std::fmt;

/// Where an instance is in the FMI 2.0 co-simulation life cycle (standard §4.2.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum State {
    /// After `fmi2Instantiate` or `fmi2Reset`.
    Instantiated,
    /// Between `fmi2EnterInitializationMode` and `fmi2ExitInitializationMode`.
    InitializationMode,
    /// Initialised and ready for the next `fmi2DoStep` (the standard's `stepComplete`).
    StepComplete,
    /// After `fmi2Terminate`.
    Terminated,
    /// Model Exchange: after `fmi2ExitInitializationMode` or `fmi2EnterEventMode`; discrete
    /// states may change here (standard §3.2.3).
    EventMode,
    /// Model Exchange: between `fmi2EnterContinuousTimeMode` and the next event; the
    /// importer's solver sets time and states and reads derivatives.
    ContinuousTimeMode,
    /// A call failed in the model; only inspection, restoring a state or a reset may follow.
    Error,
    /// A call panicked (it returned `fmi2Error`): its data may be half-updated, so nothing
    /// may read it; only `fmi2Reset`, `fmi2SetFMUstate` (both replace the data and end the
    /// poisoning), freeing FMU states and `fmi2FreeInstance` may follow.
    Poisoned,
    /// FMI 3.0 only: between `fmi3EnterConfigurationMode` and `fmi3ExitConfigurationMode`,
    /// where structural parameters may be set (FMI 3.0.2 §2.3.7). Last, so that the serde
    /// indices of the 2.0 states stay as they were.
    ConfigurationMode,
}

impl fmt::Display for State {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self, f)
    }
}

/// An FMI function that runs on an instance.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Call {
    Instantiate,
    FreeInstance,
    SetDebugLogging,
    SetupExperiment,
    EnterInitializationMode,
    ExitInitializationMode,
    Terminate,
    Reset,
    GetReal,
    GetInteger,
    GetBoolean,
    GetString,
    SetReal,
    SetInteger,
    SetBoolean,
    SetString,
    GetFmuState,
    SetFmuState,
    FreeFmuState,
    SerializedFmuStateSize,
    SerializeFmuState,
    DeserializeFmuState,
    GetDirectionalDerivative,
    SetRealInputDerivatives,
    GetRealOutputDerivatives,
    DoStep,
    CancelStep,
    GetStatus,
    GetRealStatus,
    GetIntegerStatus,
    GetBooleanStatus,
    GetStringStatus,
    SetTime,
    SetContinuousStates,
    GetDerivatives,
    GetEventIndicators,
    GetContinuousStates,
    GetNominalsOfContinuousStates,
    EnterEventMode,
    NewDiscreteStates,
    EnterContinuousTimeMode,
    CompletedIntegratorStep,
}

/// The interface an instance was created for (`fmuType` of `fmi2Instantiate`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interface {
    CoSimulation,
    ModelExchange,
}

impl Call {
    /// The C name, as it appears in log messages.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Instantiate => "fmi2Instantiate",
            Self::FreeInstance => "fmi2FreeInstance",
            Self::SetDebugLogging => "fmi2SetDebugLogging",
            Self::SetupExperiment => "fmi2SetupExperiment",
            Self::EnterInitializationMode => "fmi2EnterInitializationMode",
            Self::ExitInitializationMode => "fmi2ExitInitializationMode",
            Self::Terminate => "fmi2Terminate",
            Self::Reset => "fmi2Reset",
            Self::GetReal => "fmi2GetReal",
            Self::GetInteger => "fmi2GetInteger",
            Self::GetBoolean => "fmi2GetBoolean",
            Self::GetString => "fmi2GetString",
            Self::SetReal => "fmi2SetReal",
            Self::SetInteger => "fmi2SetInteger",
            Self::SetBoolean => "fmi2SetBoolean",
            Self::SetString => "fmi2SetString",
            Self::GetFmuState => "fmi2GetFMUstate",
            Self::SetFmuState => "fmi2SetFMUstate",
            Self::FreeFmuState => "fmi2FreeFMUstate",
            Self::SerializedFmuStateSize => "fmi2SerializedFMUstateSize",
            Self::SerializeFmuState => "fmi2SerializeFMUstate",
            Self::DeserializeFmuState => "fmi2DeSerializeFMUstate",
            Self::GetDirectionalDerivative => "fmi2GetDirectionalDerivative",
            Self::SetRealInputDerivatives => "fmi2SetRealInputDerivatives",
            Self::GetRealOutputDerivatives => "fmi2GetRealOutputDerivatives",
            Self::DoStep => "fmi2DoStep",
            Self::CancelStep => "fmi2CancelStep",
            Self::GetStatus => "fmi2GetStatus",
            Self::GetRealStatus => "fmi2GetRealStatus",
            Self::GetIntegerStatus => "fmi2GetIntegerStatus",
            Self::GetBooleanStatus => "fmi2GetBooleanStatus",
            Self::GetStringStatus => "fmi2GetStringStatus",
            Self::SetTime => "fmi2SetTime",
            Self::SetContinuousStates => "fmi2SetContinuousStates",
            Self::GetDerivatives => "fmi2GetDerivatives",
            Self::GetEventIndicators => "fmi2GetEventIndicators",
            Self::GetContinuousStates => "fmi2GetContinuousStates",
            Self::GetNominalsOfContinuousStates => "fmi2GetNominalsOfContinuousStates",
            Self::EnterEventMode => "fmi2EnterEventMode",
            Self::NewDiscreteStates => "fmi2NewDiscreteStates",
            Self::EnterContinuousTimeMode => "fmi2EnterContinuousTimeMode",
            Self::CompletedIntegratorStep => "fmi2CompletedIntegratorStep",
        }
    }

    /// Whether the call is allowed in `state`: the standard's table, made lenient where
    /// importers commonly deviate (getters before initialisation). `fmi2Terminate` is not
    /// allowed after an error: the standard's fmi2Error leaves `fmi2SetFMUstate`,
    /// `fmi2Reset` and `fmi2FreeInstance`, and terminating would claim a clean end.
    pub const fn allowed_in(self, state: State) -> bool {
        use State::*;
        match self {
            Self::Instantiate | Self::FreeInstance | Self::FreeFmuState => true,
            Self::SetupExperiment | Self::EnterInitializationMode => matches!(state, Instantiated),
            Self::ExitInitializationMode => matches!(state, InitializationMode),
            Self::SetReal | Self::SetInteger | Self::SetBoolean | Self::SetString => {
                matches!(state, Instantiated | InitializationMode | StepComplete)
            }
            // Saving the state after a failed step is allowed, as the standard's table has it.
            Self::GetFmuState => {
                matches!(
                    state,
                    Instantiated | InitializationMode | StepComplete | Terminated | Error
                )
            }
            Self::DoStep => matches!(state, StepComplete),
            Self::Terminate => matches!(state, StepComplete),
            Self::Reset | Self::SetFmuState => true,
            Self::GetStatus
            | Self::GetRealStatus
            | Self::GetIntegerStatus
            | Self::GetBooleanStatus
            | Self::GetStringStatus => matches!(state, StepComplete | Terminated | Error),
            Self::SetDebugLogging
            | Self::GetReal
            | Self::GetInteger
            | Self::GetBoolean
            | Self::GetString
            | Self::SerializedFmuStateSize
            | Self::SerializeFmuState
            | Self::DeserializeFmuState
            | Self::GetDirectionalDerivative
            | Self::SetRealInputDerivatives
            | Self::GetRealOutputDerivatives
            | Self::CancelStep => !matches!(state, Poisoned),
            Self::SetTime
            | Self::SetContinuousStates
            | Self::GetDerivatives
            | Self::GetEventIndicators
            | Self::GetContinuousStates
            | Self::GetNominalsOfContinuousStates
            | Self::EnterEventMode
            | Self::NewDiscreteStates
            | Self::EnterContinuousTimeMode
            | Self::CompletedIntegratorStep => false,
        }
    }

    /// Whether the call is allowed in `state` of an instance of `interface`.
    pub const fn allowed(self, interface: Interface, state: State) -> bool {
        match interface {
            Interface::CoSimulation => self.allowed_in(state),
            Interface::ModelExchange => self.allowed_in_model_exchange(state),
        }
    }

    /// The Model Exchange table (standard §3.2.3), made lenient as [`Call::allowed_in`] is:
    /// getters before initialisation; `fmi2Terminate` is refused after an error. The co-simulation
    /// calls are never allowed.
    pub const fn allowed_in_model_exchange(self, state: State) -> bool {
        use State::*;
        match self {
            Self::Instantiate | Self::FreeInstance | Self::FreeFmuState => true,
            Self::SetupExperiment | Self::EnterInitializationMode => matches!(state, Instantiated),
            Self::ExitInitializationMode => matches!(state, InitializationMode),
            Self::SetReal => matches!(
                state,
                Instantiated | InitializationMode | EventMode | ContinuousTimeMode
            ),
            // Only continuous-time Reals may change outside events.
            Self::SetInteger | Self::SetBoolean | Self::SetString => {
                matches!(state, Instantiated | InitializationMode | EventMode)
            }
            Self::Terminate => matches!(state, EventMode | ContinuousTimeMode),
            Self::SetTime | Self::EnterEventMode => matches!(state, EventMode | ContinuousTimeMode),
            Self::NewDiscreteStates | Self::EnterContinuousTimeMode => matches!(state, EventMode),
            Self::SetContinuousStates | Self::CompletedIntegratorStep => {
                matches!(state, ContinuousTimeMode)
            }
            Self::GetNominalsOfContinuousStates => !matches!(state, InitializationMode | Poisoned),
            // Both replace the data wholesale, so they also end a poisoning (as in CS).
            Self::Reset | Self::SetFmuState => true,
            Self::GetFmuState => !matches!(state, Poisoned),
            Self::SetDebugLogging
            | Self::GetReal
            | Self::GetInteger
            | Self::GetBoolean
            | Self::GetString
            | Self::SerializedFmuStateSize
            | Self::SerializeFmuState
            | Self::DeserializeFmuState
            | Self::GetDirectionalDerivative
            | Self::GetDerivatives
            | Self::GetEventIndicators
            | Self::GetContinuousStates => !matches!(state, Poisoned),
            Self::DoStep
            | Self::CancelStep
            | Self::SetRealInputDerivatives
            | Self::GetRealOutputDerivatives
            | Self::GetStatus
            | Self::GetRealStatus
            | Self::GetIntegerStatus
            | Self::GetBooleanStatus
            | Self::GetStringStatus => false,
        }
    }
}

/// What the shared guard ([`crate::fmi::handle::Guard`]) needs to know of a call, for the
/// calls of either version of the standard (this module's [`Call`], `fmi3::state::Call3`).
pub trait CallKind: Copy {
    /// The C name, as it appears in log messages.
    fn name(self) -> &'static str;
    /// Whether the version's state table allows the call in `state` of an `interface` instance.
    fn allowed(self, interface: Interface, state: State) -> bool;
    /// Whether a successful call replaces the instance data as a whole (a reset, a restored
    /// state), and so ends a poisoning.
    fn replaces_data(self) -> bool;
    /// The state an `fmiError` puts the instance in, if the version's state machine says
    /// so (FMI 3.0: Terminated, for any error in the super state FMU State Settable).
    const ERROR_STATE: Option<State>;
}

impl CallKind for Call {
    #[inline(always)]
    fn name(self) -> &'static str {
        Call::name(self)
    }
    #[inline(always)]
    fn allowed(self, interface: Interface, state: State) -> bool {
        Call::allowed(self, interface, state)
    }
    #[inline(always)]
    fn replaces_data(self) -> bool {
        matches!(self, Call::Reset | Call::SetFmuState)
    }
    /// In 2.0 a model error sets `Error` itself; a refused call changes nothing.
    const ERROR_STATE: Option<State> = None;
}

impl fmt::Display for Call {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

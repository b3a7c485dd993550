//! The FMI 3.0 state machine (FMI 3.0.2 §2.3, §3.2, §4.2): which call each state allows.
//!
//! The states are the 2.0 layer's [`State`], shared so that one instance type serves both
//! versions: `StepComplete` is 3.0's Step Mode, `Error` (a model's refusal) is left for
//! `Terminated` by the guard right after ([`Call3`]'s `ERROR_STATE`: "if any function called
//! in super state FMU State Settable returns fmi3Error, the FMU enters state Terminated").

use crate::fmi::state::{CallKind, Interface, State};
use std::fmt;

macro_rules! calls {
    ($($variant:ident => $name:literal,)*) => {
        /// An FMI 3.0 function that runs on an instance.
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub enum Call3 {
            $($variant,)*
        }

        impl Call3 {
            /// Every call, in the order of the standard's header.
            pub const ALL: &'static [Call3] = &[$(Self::$variant,)*];

            /// The C name, as it appears in log messages.
            pub const fn name(self) -> &'static str {
                match self {
                    $(Self::$variant => $name,)*
                }
            }
        }
    };
}

calls! {
    SetDebugLogging => "fmi3SetDebugLogging",
    InstantiateModelExchange => "fmi3InstantiateModelExchange",
    InstantiateCoSimulation => "fmi3InstantiateCoSimulation",
    InstantiateScheduledExecution => "fmi3InstantiateScheduledExecution",
    FreeInstance => "fmi3FreeInstance",
    EnterInitializationMode => "fmi3EnterInitializationMode",
    ExitInitializationMode => "fmi3ExitInitializationMode",
    EnterEventMode => "fmi3EnterEventMode",
    Terminate => "fmi3Terminate",
    Reset => "fmi3Reset",
    GetFloat32 => "fmi3GetFloat32",
    GetFloat64 => "fmi3GetFloat64",
    GetInt8 => "fmi3GetInt8",
    GetUInt8 => "fmi3GetUInt8",
    GetInt16 => "fmi3GetInt16",
    GetUInt16 => "fmi3GetUInt16",
    GetInt32 => "fmi3GetInt32",
    GetUInt32 => "fmi3GetUInt32",
    GetInt64 => "fmi3GetInt64",
    GetUInt64 => "fmi3GetUInt64",
    GetBoolean => "fmi3GetBoolean",
    GetString => "fmi3GetString",
    GetBinary => "fmi3GetBinary",
    GetClock => "fmi3GetClock",
    SetFloat32 => "fmi3SetFloat32",
    SetFloat64 => "fmi3SetFloat64",
    SetInt8 => "fmi3SetInt8",
    SetUInt8 => "fmi3SetUInt8",
    SetInt16 => "fmi3SetInt16",
    SetUInt16 => "fmi3SetUInt16",
    SetInt32 => "fmi3SetInt32",
    SetUInt32 => "fmi3SetUInt32",
    SetInt64 => "fmi3SetInt64",
    SetUInt64 => "fmi3SetUInt64",
    SetBoolean => "fmi3SetBoolean",
    SetString => "fmi3SetString",
    SetBinary => "fmi3SetBinary",
    SetClock => "fmi3SetClock",
    GetNumberOfVariableDependencies => "fmi3GetNumberOfVariableDependencies",
    GetVariableDependencies => "fmi3GetVariableDependencies",
    GetFmuState => "fmi3GetFMUState",
    SetFmuState => "fmi3SetFMUState",
    FreeFmuState => "fmi3FreeFMUState",
    SerializedFmuStateSize => "fmi3SerializedFMUStateSize",
    SerializeFmuState => "fmi3SerializeFMUState",
    DeserializeFmuState => "fmi3DeserializeFMUState",
    GetDirectionalDerivative => "fmi3GetDirectionalDerivative",
    GetAdjointDerivative => "fmi3GetAdjointDerivative",
    EnterConfigurationMode => "fmi3EnterConfigurationMode",
    ExitConfigurationMode => "fmi3ExitConfigurationMode",
    GetIntervalDecimal => "fmi3GetIntervalDecimal",
    GetIntervalFraction => "fmi3GetIntervalFraction",
    GetShiftDecimal => "fmi3GetShiftDecimal",
    GetShiftFraction => "fmi3GetShiftFraction",
    SetIntervalDecimal => "fmi3SetIntervalDecimal",
    SetIntervalFraction => "fmi3SetIntervalFraction",
    SetShiftDecimal => "fmi3SetShiftDecimal",
    SetShiftFraction => "fmi3SetShiftFraction",
    EvaluateDiscreteStates => "fmi3EvaluateDiscreteStates",
    UpdateDiscreteStates => "fmi3UpdateDiscreteStates",
    EnterContinuousTimeMode => "fmi3EnterContinuousTimeMode",
    CompletedIntegratorStep => "fmi3CompletedIntegratorStep",
    SetTime => "fmi3SetTime",
    SetContinuousStates => "fmi3SetContinuousStates",
    GetContinuousStateDerivatives => "fmi3GetContinuousStateDerivatives",
    GetEventIndicators => "fmi3GetEventIndicators",
    GetContinuousStates => "fmi3GetContinuousStates",
    GetNominalsOfContinuousStates => "fmi3GetNominalsOfContinuousStates",
    GetNumberOfEventIndicators => "fmi3GetNumberOfEventIndicators",
    GetNumberOfContinuousStates => "fmi3GetNumberOfContinuousStates",
    EnterStepMode => "fmi3EnterStepMode",
    GetOutputDerivatives => "fmi3GetOutputDerivatives",
    DoStep => "fmi3DoStep",
    ActivateModelPartition => "fmi3ActivateModelPartition",
}

impl Call3 {
    /// Whether the call is allowed in `state` of an instance of `interface`: the standard's
    /// tables, lenient where 2.0's are (getters before initialisation, and `fmi3Get…` after
    /// `fmi3Set…` in Step Mode answers the law on the inputs set, as 2.0 does). A call whose
    /// capability the FMU does not declare is allowed wherever the standard would allow it
    /// and refused by its body, with the reason.
    pub const fn allowed(self, interface: Interface, state: State) -> bool {
        use State::*;
        let me = matches!(interface, Interface::ModelExchange);
        match self {
            Self::InstantiateModelExchange
            | Self::InstantiateCoSimulation
            | Self::InstantiateScheduledExecution
            | Self::FreeInstance
            | Self::FreeFmuState => true,
            // Both replace the data wholesale, so they also end a poisoning (as in 2.0).
            Self::Reset | Self::SetFmuState => true,
            Self::EnterInitializationMode | Self::EnterConfigurationMode => {
                matches!(state, Instantiated)
            }
            Self::ExitInitializationMode => matches!(state, InitializationMode),
            Self::ExitConfigurationMode => matches!(state, ConfigurationMode),
            // Structural parameters only, in Configuration Mode (§2.4.7.4); the body refuses
            // any other variable.
            Self::SetUInt64 => matches!(state, ConfigurationMode),
            Self::SetFloat64 | Self::SetFloat32 => {
                if me {
                    matches!(
                        state,
                        Instantiated | InitializationMode | EventMode | ContinuousTimeMode
                    )
                } else {
                    matches!(
                        state,
                        Instantiated | InitializationMode | EventMode | StepComplete
                    )
                }
            }
            // Only continuous-time Float64s may change outside events in Model Exchange.
            Self::SetInt8
            | Self::SetUInt8
            | Self::SetInt16
            | Self::SetUInt16
            | Self::SetInt32
            | Self::SetUInt32
            | Self::SetInt64
            | Self::SetBoolean
            | Self::SetString
            | Self::SetBinary => {
                if me {
                    matches!(state, Instantiated | InitializationMode | EventMode)
                } else {
                    matches!(
                        state,
                        Instantiated | InitializationMode | EventMode | StepComplete
                    )
                }
            }
            Self::SetClock | Self::GetClock | Self::UpdateDiscreteStates => {
                matches!(state, EventMode)
            }
            Self::EvaluateDiscreteStates => matches!(state, EventMode),
            Self::SetIntervalDecimal
            | Self::SetIntervalFraction
            | Self::SetShiftDecimal
            | Self::SetShiftFraction => matches!(state, InitializationMode | EventMode),
            Self::Terminate => {
                if me {
                    matches!(state, EventMode | ContinuousTimeMode)
                } else {
                    matches!(state, EventMode | StepComplete)
                }
            }
            // Model Exchange.
            Self::EnterContinuousTimeMode => me && matches!(state, EventMode),
            Self::SetTime => me && matches!(state, EventMode | ContinuousTimeMode),
            Self::SetContinuousStates | Self::CompletedIntegratorStep => {
                me && matches!(state, ContinuousTimeMode)
            }
            Self::GetContinuousStateDerivatives
            | Self::GetEventIndicators
            | Self::GetContinuousStates
            | Self::GetNominalsOfContinuousStates
            | Self::GetNumberOfEventIndicators
            | Self::GetNumberOfContinuousStates => {
                me && !matches!(state, Poisoned | ConfigurationMode)
            }
            Self::EnterEventMode => {
                if me {
                    matches!(state, EventMode | ContinuousTimeMode)
                } else {
                    matches!(state, StepComplete)
                }
            }
            // Co-Simulation.
            Self::EnterStepMode => !me && matches!(state, EventMode),
            Self::DoStep => !me && matches!(state, StepComplete),
            Self::GetOutputDerivatives => !me && matches!(state, StepComplete | Terminated),
            // Scheduled Execution is not offered; refused by the body wherever it is called.
            Self::ActivateModelPartition => !matches!(state, Poisoned),
            Self::SetDebugLogging
            | Self::GetFloat32
            | Self::GetFloat64
            | Self::GetInt8
            | Self::GetUInt8
            | Self::GetInt16
            | Self::GetUInt16
            | Self::GetInt32
            | Self::GetUInt32
            | Self::GetInt64
            | Self::GetUInt64
            | Self::GetBoolean
            | Self::GetString
            | Self::GetBinary
            | Self::GetNumberOfVariableDependencies
            | Self::GetVariableDependencies
            | Self::GetFmuState
            | Self::SerializedFmuStateSize
            | Self::SerializeFmuState
            | Self::DeserializeFmuState
            | Self::GetDirectionalDerivative
            | Self::GetAdjointDerivative
            | Self::GetIntervalDecimal
            | Self::GetIntervalFraction
            | Self::GetShiftDecimal
            | Self::GetShiftFraction => !matches!(state, Poisoned),
        }
    }
}

impl CallKind for Call3 {
    #[inline(always)]
    fn name(self) -> &'static str {
        Call3::name(self)
    }
    #[inline(always)]
    fn allowed(self, interface: Interface, state: State) -> bool {
        Call3::allowed(self, interface, state)
    }
    #[inline(always)]
    fn replaces_data(self) -> bool {
        matches!(self, Call3::Reset | Call3::SetFmuState)
    }
    /// FMI 3.0.2 §2.3.1: an `fmi3Error` in the super state FMU State Settable (every state
    /// of an instance) leads to Terminated.
    const ERROR_STATE: Option<State> = Some(State::Terminated);
}

impl fmt::Display for Call3 {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The table that the header lists: every name once, 74 calls on an instance or making one
    /// (the header's 75 functions minus `fmi3GetVersion`).
    #[test]
    fn every_call_has_one_distinct_fmi3_name() {
        let mut names: Vec<&str> = Call3::ALL.iter().map(|c| c.name()).collect();
        assert!(names.iter().all(|n| n.starts_with("fmi3")));
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), Call3::ALL.len());
        assert_eq!(names.len(), 74);
    }

    /// A step is allowed only in Step Mode of a co-simulation instance; the clock calls only
    /// in Event Mode; the structural parameters only in Configuration Mode.
    #[test]
    fn the_mode_calls_are_allowed_in_their_mode_only() {
        let states = [
            State::Instantiated,
            State::ConfigurationMode,
            State::InitializationMode,
            State::EventMode,
            State::StepComplete,
            State::ContinuousTimeMode,
            State::Terminated,
            State::Error,
            State::Poisoned,
        ];
        for state in states {
            let cs = Interface::CoSimulation;
            let me = Interface::ModelExchange;
            assert_eq!(
                Call3::DoStep.allowed(cs, state),
                state == State::StepComplete
            );
            assert!(!Call3::DoStep.allowed(me, state));
            assert_eq!(
                Call3::SetClock.allowed(cs, state),
                state == State::EventMode
            );
            assert_eq!(
                Call3::SetUInt64.allowed(cs, state),
                state == State::ConfigurationMode
            );
            assert_eq!(
                Call3::GetFloat64.allowed(cs, state),
                state != State::Poisoned
            );
        }
    }
}

//! What a model must provide to be exported as an FMU: a variable table and a [`Model`] impl.
//!
//! The table is the single source of truth: the FFI layer reads and writes values through it
//! and `modelDescription.xml` is generated from it (start values are read from `Model::new()`).

use crate::integrator::IntegrationError;
use crate::params::ParameterError;
use serde::{de::DeserializeOwned, Serialize};
use sha2::{Digest, Sha256};
use std::fmt;

pub type ValueReference = u32;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    Input,
    Output,
    Local,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variability {
    /// Set before initialization ends, then frozen (design parameters).
    Fixed,
    /// May also change between steps.
    Tunable,
    Discrete,
    Continuous,
}

/// Writes one value into a model, refusing what the model cannot take.
pub type Setter<M, T> = fn(&mut M, T) -> Result<(), ModelError>;

/// How the FFI layer reads and writes one variable. `set: None` means read-only.
pub enum Access<M> {
    Real {
        get: fn(&M) -> f64,
        set: Option<Setter<M, f64>>,
    },
    Integer {
        get: fn(&M) -> i32,
        set: Option<Setter<M, i32>>,
    },
    Boolean {
        get: fn(&M) -> bool,
        set: Option<Setter<M, bool>>,
    },
}

/// One row of a model's variable table.
pub struct Variable<M> {
    pub name: &'static str,
    pub value_reference: ValueReference,
    pub description: &'static str,
    pub causality: Causality,
    pub variability: Variability,
    /// Unit name, as listed in [`crate::fmi::units`]; `None` for dimensionless or non-Real.
    pub unit: Option<&'static str>,
    pub access: Access<M>,
    /// For outputs: value references of the inputs it depends on directly (feedthrough).
    pub depends_on: &'static [ValueReference],
}

impl<M> Variable<M> {
    pub fn type_name(&self) -> &'static str {
        match self.access {
            Access::Real { .. } => "Real",
            Access::Integer { .. } => "Integer",
            Access::Boolean { .. } => "Boolean",
        }
    }
}

/// Why a model refused a value or a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ModelError {
    Parameter(ParameterError),
    Integration(IntegrationError),
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Parameter(e) => e.fmt(f),
            Self::Integration(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for ModelError {}

impl From<ParameterError> for ModelError {
    fn from(e: ParameterError) -> Self {
        Self::Parameter(e)
    }
}

impl From<IntegrationError> for ModelError {
    fn from(e: IntegrationError) -> Self {
        Self::Integration(e)
    }
}

/// A co-simulation model as the generic FMI layer drives it.
///
/// The whole model value (parameters, inputs, states) is the FMU state: `Clone` gives
/// `fmi2GetFMUstate`, serde gives serialisation. It must hold no pointers.
pub trait Model: Clone + Send + Sync + Serialize + DeserializeOwned + 'static {
    const MODEL_IDENTIFIER: &'static str;
    /// One-sentence description for `modelDescription.xml`.
    const DESCRIPTION: &'static str;
    /// Relative tolerance suggested in the `DefaultExperiment`, for models that integrate.
    const DEFAULT_TOLERANCE: Option<f64> = None;

    /// The variable table, sorted by value reference.
    fn variables() -> &'static [Variable<Self>];

    /// A model with every variable at its start value.
    fn new() -> Self;

    /// Called by `fmi2ExitInitializationMode`: validate all parameters together and set up
    /// the states from them. `tolerance` is the importer's relative tolerance, if defined.
    fn initialize(&mut self, start_time: f64, tolerance: Option<f64>) -> Result<(), ModelError>;

    /// Advances from `t` to `t + h` with the inputs held.
    fn do_step(&mut self, t: f64, h: f64) -> Result<(), ModelError>;

    /// Called by `fmi2SetupExperiment`: a model whose outputs depend on time takes the start
    /// time here, so that outputs read during initialization are those at `startTime`.
    fn start_at(&mut self, _start_time: f64) {}

    /// Called by the FMI layer before outputs are read; a model that derives outputs from
    /// inputs may compute them here once. Getters must stay correct without it.
    fn update_outputs(&mut self) {}

    /// Names of the values of [`Model::hidden_states`], in its order.
    const HIDDEN_STATES: &'static [&'static str] = &[];

    /// The values a step advances that no Real output shows (an integral, say). The FMI
    /// layer refuses a step whose result makes one of these, or an output, non-finite.
    fn hidden_states(&self) -> impl IntoIterator<Item = f64> {
        []
    }

    /// Whether every Real output and hidden state is finite, if the model can tell more
    /// cheaply than the FMI layer reading each output through the table (`None`: it reads
    /// them). It must answer exactly what reading them would.
    #[inline]
    fn results_finite(&self) -> Option<bool> {
        None
    }

    /// Copies into `backup` what [`Model::do_step`] may change, before each step, so that a
    /// refused step can be undone by [`Model::undo_step`]. The default copies the whole model
    /// (no allocation for models without heap data, as they must be for the hot path).
    #[inline]
    fn save_step(&self, backup: &mut Self) {
        backup.clone_from(self);
    }

    /// Puts back what [`Model::save_step`] saved.
    #[inline]
    fn undo_step(&mut self, backup: &Self) {
        self.clone_from(backup);
    }

    /// Called on a model decoded from a serialised state, before it can be restored. The
    /// bytes may be crafted (the checksum only detects accidents), so a model must refuse
    /// here any value its setters would have refused or that a later call could panic on.
    fn validate_restored(&self) -> Result<(), ModelError> {
        Ok(())
    }

    /// Body of `documentation/index.html`: what the model is, its equations.
    fn documentation() -> &'static str;
}

/// The FMU's GUID: a hash of its interface (identifier and every variable's name, value
/// reference, type, causality, variability and unit), so it changes exactly when they do.
pub fn guid<M: Model>() -> String {
    let mut hasher = Sha256::new();
    hasher.update(M::MODEL_IDENTIFIER.as_bytes());
    for v in M::variables() {
        let row = format!(
            "\n{}|{}|{}|{:?}|{:?}|{}|{:?}",
            v.name,
            v.value_reference,
            v.type_name(),
            v.causality,
            v.variability,
            v.unit.unwrap_or(""),
            v.depends_on
        );
        hasher.update(row.as_bytes());
    }
    let digest = hasher.finalize();
    let hex: String = digest.iter().take(16).map(|b| format!("{b:02x}")).collect();
    format!(
        "{{{}-{}-{}-{}-{}}}",
        &hex[0..8],
        &hex[8..12],
        &hex[12..16],
        &hex[16..20],
        &hex[20..32]
    )
}

/// One continuous state of a [`ModelExchange`] model, as the importer's solver sees it.
#[derive(Debug, Clone, Copy)]
pub struct ContinuousState {
    /// The state variable (a Real row of the table).
    pub state: ValueReference,
    /// Its time derivative (a Real row of the table, `derivative=` the state in the XML).
    pub derivative: ValueReference,
    /// Typical magnitude, for the importer's error control.
    pub nominal: f64,
    /// The states and inputs the derivative depends on directly.
    pub derivative_depends_on: &'static [ValueReference],
}

/// A model that can also be exported as FMI 2.0 Model Exchange: the importer integrates
/// `CONTINUOUS_STATES` with its own solver. Opting in is implementing this trait and
/// registering the model with [`crate::fmi::registry::ModelEntry::with_model_exchange`].
pub trait ModelExchange: Model {
    /// The state vector, in the order of `fmi2GetContinuousStates`.
    const CONTINUOUS_STATES: &'static [ContinuousState];
    /// One line per event indicator (its sign change is a state event).
    const EVENT_INDICATORS: &'static [&'static str];
    /// For outputs: the continuous states each depends on directly.
    const OUTPUT_STATE_DEPENDENCIES: &'static [(ValueReference, &'static [ValueReference])];

    /// `fmi2SetTime` (and the start time, through `initialize`).
    fn set_time(&mut self, t: f64);
    /// Writes the state vector; `x.len()` is `CONTINUOUS_STATES.len()`.
    fn continuous_states(&self, x: &mut [f64]);
    /// Takes a new state vector of that length; refuses what the model cannot take.
    fn set_continuous_states(&mut self, x: &[f64]) -> Result<(), ModelError>;
    /// Writes the derivatives at the current time, states and inputs.
    fn derivatives(&self, dx: &mut [f64]);
    /// Writes the event indicators; `z.len()` is `EVENT_INDICATORS.len()`.
    fn event_indicators(&self, z: &mut [f64]);
    /// `∂unknown/∂known` at the current point: `unknown` an output or a state derivative,
    /// `known` a state or an input, all checked by the FMI layer. Zero where there is no
    /// direct dependency.
    fn partial_derivative(&self, unknown: ValueReference, known: ValueReference) -> f64;
}

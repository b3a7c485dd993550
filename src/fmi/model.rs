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
    /// The outputs and state derivatives that depend on time itself, not only through the
    /// states, inputs and parameters (an internal reference xd(t), a disturbance d(t)): FMI 3.0
    /// lists its independent variable among their dependencies (FMI 3.0.2 §2.4.8).
    const TIME_DEPENDENT: &'static [ValueReference] = &[];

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

    /// FMI 3.0 only: the Integer parameters of the table that FMI 3.0 declares as `UInt64`
    /// structural parameters (`causality="structuralParameter"`), settable in Configuration
    /// Mode only and read through `fmi3GetUInt64`; FMI 2.0 keeps them Integer parameters.
    const STRUCTURAL_PARAMETERS: &'static [ValueReference] = &[];

    /// FMI 3.0 only: array variables, whose sizes follow structural parameters. FMI 2.0
    /// does not see them (the table's rows are its whole interface).
    fn arrays() -> &'static [ArrayVariable<Self>] {
        &[]
    }

    /// Body of `documentation/index.html`: what the model is, its equations.
    fn documentation() -> &'static str;
}

/// An FMI 3.0 array variable of `Float64` elements (FMI 3.0 §2.4.7.3).
pub struct ArrayVariable<M> {
    pub name: &'static str,
    /// Not shared with any row of the table.
    pub value_reference: ValueReference,
    pub description: &'static str,
    pub causality: Causality,
    pub variability: Variability,
    pub unit: Option<&'static str>,
    /// One structural parameter (a row of [`Model::STRUCTURAL_PARAMETERS`]) per dimension:
    /// the array's size in that dimension is its value.
    pub dimensions: &'static [ValueReference],
    /// Writes the elements in row-major order (the standard's serialisation of arrays);
    /// `values.len()` is the product of the dimensions' sizes.
    pub get: fn(&M, &mut [f64]),
    /// For outputs: the inputs the array depends on directly (feedthrough).
    pub depends_on: &'static [ValueReference],
}

/// A periodic input clock with a constant interval (FMI 3.0 §2.4.7.6: `<Clock
/// causality="input" intervalVariability="constant">`), ticking at `startTime + k·interval`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputClock {
    pub name: &'static str,
    /// Not shared with any row of the table or array.
    pub value_reference: ValueReference,
    pub description: &'static str,
    /// The interval, in seconds (`intervalDecimal`).
    pub interval: f64,
}

/// A sampled-data law whose sampling FMI 3.0 can show as a periodic input clock. Its clocked
/// FMU is a separate FMU (`CLOCKED_IDENTIFIER`; FMI 3.0.2 §4.4: an FMU with clocks has Event
/// Mode and is instantiated with `eventModeUsed = fmi3True`), built from the same table: the
/// law runs at the clock's ticks in Event Mode, whatever steps the importer takes between
/// them, and its outputs hold in Step Mode.
///
/// The FMI 3.0 layer calls the hooks in this order at a tick at `t`: `clock_ticked(t)` on
/// `fmi3SetClock(active)` in Event Mode; then any number of sets of inputs and gets of outputs
/// (the getters and [`Model::update_outputs`] answer the law at `t` on the inputs as set);
/// then `clock_update(t)` on `fmi3UpdateDiscreteStates`. Between ticks, in Step Mode, only
/// `hold(t, h)`, never across a tick (the layer refuses a step that would skip one).
pub trait Clocked: Model {
    /// The clocked FMU's `modelIdentifier`.
    const CLOCKED_IDENTIFIER: &'static str;
    /// One-sentence description of the clocked FMU for its `modelDescription.xml`.
    const CLOCKED_DESCRIPTION: &'static str;
    /// The clock.
    const CLOCK: InputClock;
    /// The table's variables the clock clocks (`clocks="…"` in the XML): in Step Mode they
    /// show the value of the last tick.
    const CLOCKED_VARIABLES: &'static [ValueReference];
    /// The other outputs (rows or arrays) that change only at the ticks, in Event Mode: the
    /// XML declares them `discrete` but not clocked, so they stay readable in Step Mode, where
    /// FMI 3.0.2 §4.2 forbids getting a clocked variable.
    const DISCRETE_VARIABLES: &'static [ValueReference] = &[];

    /// The clock ticks at `t` (`fmi3SetClock` with the clock active, in Event Mode).
    fn clock_ticked(&mut self, t: f64) -> Result<(), ModelError>;
    /// `fmi3UpdateDiscreteStates` after a tick at `t`: the sample is taken.
    fn clock_update(&mut self, t: f64) -> Result<(), ModelError>;
    /// Step Mode from `t` to `t + h`, with no tick inside: the clocked outputs hold.
    fn hold(&mut self, t: f64, h: f64) -> Result<(), ModelError>;
    /// Body of the clocked FMU's `documentation/index.html`.
    fn clocked_documentation() -> &'static str;
}

/// The FMI 3.0 `instantiationToken` of a model's plain FMU: a hash of its FMI 3.0 interface
/// (the table as [`guid`] hashes it, the structural parameters and the arrays), so it differs
/// from the 2.0 GUID and changes exactly when the 3.0 interface does.
pub fn instantiation_token<M: Model>() -> String {
    token_of::<M>(M::MODEL_IDENTIFIER, None)
}

/// The FMI 3.0 `instantiationToken` of a model's clocked FMU (its identifier and clock too).
pub fn clocked_instantiation_token<M: Clocked>() -> String {
    token_of::<M>(M::CLOCKED_IDENTIFIER, Some(&M::CLOCK))
}

fn token_of<M: Model>(identifier: &str, clock: Option<&InputClock>) -> String {
    let mut hasher = Sha256::new();
    hasher.update(b"fmi3\n");
    hasher.update(guid::<M>().as_bytes());
    hasher.update(identifier.as_bytes());
    hasher.update(format!("\n{:?}", M::STRUCTURAL_PARAMETERS).as_bytes());
    for a in M::arrays() {
        let row = format!(
            "\n{}|{}|{:?}|{:?}|{}|{:?}|{:?}",
            a.name,
            a.value_reference,
            a.causality,
            a.variability,
            a.unit.unwrap_or(""),
            a.dimensions,
            a.depends_on
        );
        hasher.update(row.as_bytes());
    }
    if let Some(clock) = clock {
        hasher.update(format!("\n{clock:?}").as_bytes());
    }
    braced_hex(&hasher.finalize())
}

/// The first 16 bytes of a digest as a braced GUID string.
fn braced_hex(digest: &[u8]) -> String {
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
    braced_hex(&hasher.finalize())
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
    /// FMI 3.0 only: the Real row each event indicator is (3.0 lists `<EventIndicator
    /// valueReference=…>`), in the order of `EVENT_INDICATORS`; one per indicator (a test of
    /// the 3.0 descriptions checks it).
    const EVENT_INDICATOR_VARIABLES: &'static [ValueReference] = &[];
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

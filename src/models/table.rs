//! Row builders for the adapters' variable tables, so each row reads as one line of the interface.

use crate::fmi::model::{Access, Causality, ModelError, ValueReference, Variability, Variable};
use crate::params::{check, Rule};
use crate::reference::{Reference, ReferenceSample};
use serde::{Deserialize, Serialize};

/// Signature of a Real setter.
pub type SetReal<M> = fn(&mut M, f64) -> Result<(), ModelError>;

/// A fixed Real parameter.
pub const fn parameter<M>(
    name: &'static str,
    value_reference: ValueReference,
    unit: Option<&'static str>,
    description: &'static str,
    get: fn(&M) -> f64,
    set: SetReal<M>,
) -> Variable<M> {
    Variable {
        name,
        value_reference,
        description,
        causality: Causality::Parameter,
        variability: Variability::Fixed,
        unit,
        access: Access::Real {
            get,
            set: Some(set),
        },
        depends_on: &[],
    }
}

/// A fixed Integer parameter.
pub const fn integer_parameter<M>(
    name: &'static str,
    value_reference: ValueReference,
    description: &'static str,
    get: fn(&M) -> i32,
    set: fn(&mut M, i32) -> Result<(), ModelError>,
) -> Variable<M> {
    Variable {
        name,
        value_reference,
        description,
        causality: Causality::Parameter,
        variability: Variability::Fixed,
        unit: None,
        access: Access::Integer {
            get,
            set: Some(set),
        },
        depends_on: &[],
    }
}

/// A fixed Boolean parameter.
pub const fn boolean_parameter<M>(
    name: &'static str,
    value_reference: ValueReference,
    description: &'static str,
    get: fn(&M) -> bool,
    set: fn(&mut M, bool) -> Result<(), ModelError>,
) -> Variable<M> {
    Variable {
        name,
        value_reference,
        description,
        causality: Causality::Parameter,
        variability: Variability::Fixed,
        unit: None,
        access: Access::Boolean {
            get,
            set: Some(set),
        },
        depends_on: &[],
    }
}

/// A continuous Real input.
pub const fn input<M>(
    name: &'static str,
    value_reference: ValueReference,
    unit: Option<&'static str>,
    description: &'static str,
    get: fn(&M) -> f64,
    set: SetReal<M>,
) -> Variable<M> {
    Variable {
        name,
        value_reference,
        description,
        causality: Causality::Input,
        variability: Variability::Continuous,
        unit,
        access: Access::Real {
            get,
            set: Some(set),
        },
        depends_on: &[],
    }
}

/// A continuous, read-only Real output that depends directly on the inputs `depends_on`.
pub const fn output<M>(
    name: &'static str,
    value_reference: ValueReference,
    unit: Option<&'static str>,
    description: &'static str,
    get: fn(&M) -> f64,
    depends_on: &'static [ValueReference],
) -> Variable<M> {
    Variable {
        name,
        value_reference,
        description,
        causality: Causality::Output,
        variability: Variability::Continuous,
        unit,
        access: Access::Real { get, set: None },
        depends_on,
    }
}

/// A continuous, read-only Real local variable (e.g. a state derivative).
pub const fn local<M>(
    name: &'static str,
    value_reference: ValueReference,
    unit: Option<&'static str>,
    description: &'static str,
    get: fn(&M) -> f64,
) -> Variable<M> {
    Variable {
        name,
        value_reference,
        description,
        causality: Causality::Local,
        variability: Variability::Continuous,
        unit,
        access: Access::Real { get, set: None },
        depends_on: &[],
    }
}

/// Stores `value` in `slot` if it passes `rule`; the error names the variable.
pub fn set_checked(
    slot: &mut f64,
    name: &'static str,
    value: f64,
    rule: Rule,
) -> Result<(), ModelError> {
    check(name, value, rule)?;
    *slot = value;
    Ok(())
}

/// The reference parameters (`ref_amplitude`, `ref_omega`, `external_reference`) and inputs
/// (`xd`, `vd`, `ad`) that both controller FMUs share.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ReferenceInputs {
    pub amplitude: f64,
    pub omega: f64,
    /// Track the inputs instead of the internal sine.
    pub external: bool,
    /// The inputs `xd`, `vd`, `ad` as last set.
    pub sample: ReferenceSample,
}

impl ReferenceInputs {
    /// The paper's reference, as [`Reference::default`] defines it, and zero inputs.
    pub fn paper() -> Self {
        let (amplitude, omega) = match Reference::default() {
            Reference::Sine { amplitude, omega } => (amplitude, omega),
            Reference::External(_) => unreachable!("the default reference is the paper's sine"),
        };
        Self {
            amplitude,
            omega,
            external: false,
            sample: ReferenceSample::default(),
        }
    }

    /// The reference these settings select.
    pub fn selected(&self) -> Reference {
        if self.external {
            Reference::External(self.sample)
        } else {
            Reference::Sine {
                amplitude: self.amplitude,
                omega: self.omega,
            }
        }
    }

    /// Stores one reference input (finite only) and returns the reference it now selects.
    pub fn set_input(
        &mut self,
        slot: fn(&mut ReferenceSample) -> &mut f64,
        name: &'static str,
        value: f64,
    ) -> Result<Reference, ModelError> {
        set_checked(slot(&mut self.sample), name, value, Rule::Finite)?;
        Ok(self.selected())
    }
}

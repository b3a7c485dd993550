//! Row builders for the adapters' variable tables, so each row reads as one line of the interface.

use crate::fmi::model::{Access, Causality, ModelError, ValueReference, Variability, Variable};
use crate::params::{check, Rule};
use crate::reference::Reference;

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

/// `(A, ω)` of the paper's reference `A·sin(ω·t)`, as [`Reference::default`] defines it.
pub fn paper_sine() -> (f64, f64) {
    match Reference::default() {
        Reference::Sine { amplitude, omega } => (amplitude, omega),
        Reference::External(_) => unreachable!("the default reference is the paper's sine"),
    }
}

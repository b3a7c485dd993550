//! Row builders for the adapters' variable tables, so each row reads as one line of the interface.

use crate::fmi::model::{Access, Causality, ModelError, ValueReference, Variability, Variable};
use crate::params::{check, Rule};
use crate::reference::{Reference, ReferenceSample};
use serde::{de::DeserializeOwned, Deserialize, Serialize};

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

/// [`set_checked`] for a parameter: `rule`, then [`Rule::Magnitude`].
pub fn set_scaled(
    slot: &mut f64,
    name: &'static str,
    value: f64,
    rule: Rule,
) -> Result<(), ModelError> {
    check(name, value, rule)?;
    set_checked(slot, name, value, Rule::Magnitude)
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

/// One evaluation of a sampled-data controller's law, as [`LawOutputs`] keeps it.
pub trait Law: Copy + Default {
    /// What the law outputs (`u`, `e`, ...) show of an evaluation: all a held step needs to
    /// keep, without what only the step itself uses (the adaptive law's basis).
    type Outputs: Copy + Serialize + DeserializeOwned;

    fn outputs(&self) -> Self::Outputs;
}

/// What a sampled-data controller's law outputs (`u`, `e`, `r`, `x_ref`) show, and the law a
/// step holds. `E` is one evaluation of the law.
///
/// - After `fmi2DoStep(t_k, h)` and until an input is set: the law at `t_k` on the inputs set
///   before that step, i.e. the `u` held over `[t_k, t_k + h]` and the `e`, `r`, `x_ref` of the
///   sample it was computed from ([`LawOutputs::held`]). This is the standard's calling sequence:
///   set `x`, `v` → `fmi2DoStep` → get `u`.
/// - Before the first step, and as soon as an input is set: the law at the FMU's current time
///   on the current inputs and estimates, computed once on demand and cached. So set `x`, `v` →
///   get `u` gives the same number as the sequence above, and the step after it holds that value.
///
/// The law is computed in place, in one slot the outputs and the step share: an adaptive
/// evaluation is a few hundred bytes, and a step should not copy it around.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(bound(
    serialize = "E::Outputs: Serialize",
    deserialize = "E::Outputs: DeserializeOwned"
))]
pub struct LawOutputs<E: Law> {
    /// The outputs of the law held over the step just taken; part of the FMU state, so a
    /// restored or deserialized state reads the same outputs.
    held: Option<E::Outputs>,
    /// The slot the law is computed in. Derived, so serde skips it: a decoded state
    /// recomputes it.
    #[serde(skip)]
    law: E,
    /// Whether `law` is the law at the current time on the current inputs.
    #[serde(skip)]
    current: bool,
    /// Whether `held` is the sample of a clock tick (clocked FMI 3.0 FMU): then it holds
    /// until the next tick, whatever inputs are set ([`LawOutputs::take_sample`]).
    clock_hold: bool,
}

impl<E: Law> LawOutputs<E> {
    /// Nothing held or computed: the outputs are the law at the current time.
    pub fn new() -> Self {
        Self {
            held: None,
            law: E::default(),
            current: false,
            clock_hold: false,
        }
    }

    /// An input, a parameter or the time changed: the outputs become the law at the current
    /// time on the current inputs again, except that a clock's sample holds until its next
    /// tick ([`LawOutputs::release`]).
    pub fn changed(&mut self) {
        if !self.clock_hold {
            self.held = None;
        }
        self.current = false;
    }

    /// A clock ticks (or the experiment restarts): the outputs become the law at the current
    /// time on the current inputs, as [`LawOutputs::changed`] makes them without a clock.
    pub fn release(&mut self) {
        self.clock_hold = false;
        self.changed();
    }

    /// The sample of a clock tick: like [`LawOutputs::step`], `take` leaves in the slot the law
    /// the outputs then show, and they hold it until [`LawOutputs::release`].
    pub fn take_sample(&mut self, take: impl FnOnce(&mut E, bool)) {
        self.step(take);
        self.clock_hold = true;
    }

    /// Takes what `other` holds and whether a clock holds it, not the slot (which is
    /// computed again when next read): what a model saves before a step and puts back after
    /// one it undoes.
    pub fn copy_hold_from(&mut self, other: &Self) {
        self.held = other.held;
        self.clock_hold = other.clock_hold;
        self.current = false;
    }

    /// Computes the law again in the slot, for a clocked law to adapt over the interval after
    /// its sample (the held outputs do not keep what the adaptation needs).
    pub fn recompute(&mut self, evaluate_into: impl FnOnce(&mut E)) -> &E {
        evaluate_into(&mut self.law);
        self.current = false;
        &self.law
    }

    /// Stores a measured input of the law (finite only); a refused value changes nothing,
    /// an accepted one ends the hold.
    pub fn set_input(
        &mut self,
        slot: &mut f64,
        name: &'static str,
        value: f64,
    ) -> Result<(), ModelError> {
        set_checked(slot, name, value, Rule::Finite)?;
        self.changed();
        Ok(())
    }

    /// One signal of what the outputs show now; `evaluate` is the law at the current time.
    pub fn read(&self, signal: fn(&E::Outputs) -> f64, evaluate: impl FnOnce() -> E) -> f64 {
        match &self.held {
            Some(held) => signal(held),
            None if self.current => signal(&self.law.outputs()),
            None => signal(&evaluate().outputs()),
        }
    }

    /// Computes the current law once, in place, for several outputs read in one call.
    pub fn compute(&mut self, evaluate_into: impl FnOnce(&mut E)) {
        if self.held.is_none() && !self.current {
            evaluate_into(&mut self.law);
            self.current = true;
        }
    }

    /// A step from the current time: `step` gets the slot and whether it holds the current
    /// law already (read since the last change), leaves in it the law the step holds and
    /// advances the controller; the outputs then show that law until an input is set.
    pub fn step(&mut self, step: impl FnOnce(&mut E, bool)) {
        step(&mut self.law, self.current && self.held.is_none());
        self.held = Some(self.law.outputs());
        self.current = false;
    }

    /// The outputs held over the step just taken, if any.
    pub fn held(&self) -> Option<&E::Outputs> {
        self.held.as_ref()
    }
}

impl<E: Law> Default for LawOutputs<E> {
    fn default() -> Self {
        Self::new()
    }
}

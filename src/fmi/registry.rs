//! The models one binary exports, found by the GUID the importer passes to `fmi2Instantiate`.

use crate::fmi::error::FmiError;
use crate::fmi::exchange::ExchangeInstance;
use crate::fmi::handle::Guarded;
use crate::fmi::instance::Instance;
use crate::fmi::model::{
    guid, Access, Causality, Model, ModelExchange, ValueReference, Variability,
};
use crate::fmi::state::Interface;

/// Makes an instance of one model for one interface.
pub type Instantiate = fn() -> Result<Box<dyn Guarded>, FmiError>;

/// One variable as the model description declares it, for tools and tests that drive any
/// model of a registry through the C functions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VariableSummary {
    pub name: &'static str,
    pub value_reference: ValueReference,
    /// `"Real"`, `"Integer"` or `"Boolean"`.
    pub type_name: &'static str,
    pub causality: Causality,
    pub variability: Variability,
    /// Whether the variable has a setter.
    pub settable: bool,
}

/// One exportable model: how to recognise it and how to make an instance of it.
pub struct ModelEntry {
    pub identifier: &'static str,
    pub guid: fn() -> String,
    /// Its variable table, as [`VariableSummary`] rows.
    pub variables: fn() -> Vec<VariableSummary>,
    /// Its number of continuous states and of event indicators, if it offers Model Exchange.
    pub model_exchange_sizes: Option<(usize, usize)>,
    pub instantiate: fn() -> Result<Box<dyn Guarded>, FmiError>,
    /// `Some` for a model that also offers Model Exchange.
    pub instantiate_model_exchange: Option<Instantiate>,
}

impl ModelEntry {
    pub const fn of<M: Model>() -> Self {
        Self {
            identifier: M::MODEL_IDENTIFIER,
            guid: guid::<M>,
            variables: summary::<M>,
            model_exchange_sizes: None,
            instantiate: instantiate::<M>,
            instantiate_model_exchange: None,
        }
    }

    /// A model offering both interfaces; its co-simulation instances also answer
    /// directional derivatives.
    pub const fn with_model_exchange<M: ModelExchange>() -> Self {
        Self {
            identifier: M::MODEL_IDENTIFIER,
            guid: guid::<M>,
            variables: summary::<M>,
            model_exchange_sizes: Some((M::CONTINUOUS_STATES.len(), M::EVENT_INDICATORS.len())),
            instantiate: instantiate_exchange::<M, false>,
            instantiate_model_exchange: Some(instantiate_exchange::<M, true>),
        }
    }
}

fn instantiate_exchange<M: ModelExchange, const ME: bool>() -> Result<Box<dyn Guarded>, FmiError> {
    let interface = if ME {
        Interface::ModelExchange
    } else {
        Interface::CoSimulation
    };
    Ok(Box::new(ExchangeInstance::<M>::new(interface)?))
}

fn summary<M: Model>() -> Vec<VariableSummary> {
    M::variables()
        .iter()
        .map(|v| VariableSummary {
            name: v.name,
            value_reference: v.value_reference,
            type_name: v.type_name(),
            causality: v.causality,
            variability: v.variability,
            settable: match v.access {
                Access::Real { set, .. } => set.is_some(),
                Access::Integer { set, .. } => set.is_some(),
                Access::Boolean { set, .. } => set.is_some(),
            },
        })
        .collect()
}

fn instantiate<M: Model>() -> Result<Box<dyn Guarded>, FmiError> {
    Ok(Box::new(Instance::<M>::new()?))
}

/// The entry whose GUID is `guid`, or an error that lists the ones there are.
pub fn find<'r>(registry: &'r [ModelEntry], guid: &str) -> Result<&'r ModelEntry, FmiError> {
    registry
        .iter()
        .find(|entry| (entry.guid)() == guid)
        .ok_or_else(|| FmiError::UnknownModel {
            guid: guid.to_owned(),
            known: if registry.is_empty() {
                "none".to_owned()
            } else {
                registry
                    .iter()
                    .map(|entry| format!("{} {}", entry.identifier, (entry.guid)()))
                    .collect::<Vec<_>>()
                    .join(", ")
            },
        })
}

//! The models one binary exports, found by the GUID the importer passes to `fmi2Instantiate`.

use crate::fmi::error::FmiError;
use crate::fmi::exchange::ExchangeInstance;
use crate::fmi::handle::Guarded;
use crate::fmi::instance::Instance;
use crate::fmi::model::{
    clocked_instantiation_token, guid, instantiation_token, Access, Causality, Clocked, Model,
    ModelExchange, ValueReference, Variability,
};
use crate::fmi::state::Interface;
use crate::fmi3::instance::{ClockHooks, Component3, Instance3, Options};

/// Makes an instance of one model for one interface.
pub type Instantiate = fn() -> Result<Box<dyn Guarded>, FmiError>;

/// Makes an FMI 3.0 instance of one model, as `fmi3Instantiate…` asked for it.
pub type Instantiate3 = fn(Options) -> Result<Box<dyn Component3>, FmiError>;

/// The clocked FMI 3.0 FMU of a sampled-data model ([`Clocked`]): a separate FMU, with its
/// own identifier and token, from the same table.
#[derive(Clone, Copy)]
pub struct ClockedEntry {
    pub identifier: &'static str,
    pub instantiation_token: fn() -> String,
    pub instantiate: Instantiate3,
}

impl ClockedEntry {
    pub const fn of<M: Clocked>() -> Self {
        Self {
            identifier: M::CLOCKED_IDENTIFIER,
            instantiation_token: clocked_instantiation_token::<M>,
            instantiate: instantiate_clocked::<M>,
        }
    }
}

/// Which FMI 3.0 FMU of an entry a token names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flavour {
    Plain,
    Clocked,
}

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
    /// FMI 3.0: the plain FMU's `instantiationToken`.
    pub instantiation_token: fn() -> String,
    /// FMI 3.0: an instance of the plain FMU (Model Exchange only for a model that offers it).
    pub instantiate3: Instantiate3,
    /// FMI 3.0: the clocked FMU, for a sampled-data model.
    pub clocked: Option<ClockedEntry>,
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
            instantiation_token: instantiation_token::<M>,
            instantiate3: instantiate3::<M>,
            clocked: None,
        }
    }

    /// The entry with its clocked FMI 3.0 FMU too.
    pub const fn with_clock<M: Clocked>(self) -> Self {
        Self {
            clocked: Some(ClockedEntry::of::<M>()),
            ..self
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
            instantiation_token: instantiation_token::<M>,
            instantiate3: instantiate3_exchange::<M>,
            clocked: None,
        }
    }
}

/// The key of an FMI 3.0 instance's snapshots: its token and interface, so that no 2.0
/// state, nor one of the other interface or FMU, restores into it.
fn snapshot_key(token: &str, interface: Interface) -> String {
    format!("{token} (FMI 3.0 {interface:?})")
}

fn instantiate3<M: Model>(options: Options) -> Result<Box<dyn Component3>, FmiError> {
    co_simulation3::<M>(
        M::MODEL_IDENTIFIER,
        instantiation_token::<M>(),
        options,
        None,
    )
}

/// A co-simulation-only FMI 3.0 instance of `M` (a plain or a clocked FMU).
fn co_simulation3<M: Model>(
    identifier: &'static str,
    token: String,
    options: Options,
    clock: Option<ClockHooks<M>>,
) -> Result<Box<dyn Component3>, FmiError> {
    if options.interface != Interface::CoSimulation {
        return Err(FmiError::InterfaceNotOffered {
            identifier,
            interface: "Model Exchange",
        });
    }
    let inner = Instance::<M>::new()?.with_snapshot_key(snapshot_key(&token, options.interface));
    Ok(Box::new(Instance3::new(inner, identifier, options, clock)?))
}

fn instantiate3_exchange<M: ModelExchange>(
    options: Options,
) -> Result<Box<dyn Component3>, FmiError> {
    let key = snapshot_key(&instantiation_token::<M>(), options.interface);
    let inner = ExchangeInstance::<M>::new(options.interface)?.with_snapshot_key(key);
    Ok(Box::new(Instance3::new(
        inner,
        M::MODEL_IDENTIFIER,
        options,
        None,
    )?))
}

fn instantiate_clocked<M: Clocked>(options: Options) -> Result<Box<dyn Component3>, FmiError> {
    let token = clocked_instantiation_token::<M>();
    let clock = Some(ClockHooks::<M>::of());
    co_simulation3::<M>(M::CLOCKED_IDENTIFIER, token, options, clock)
}

/// The entry and FMU whose FMI 3.0 `instantiationToken` is `token`, or an error that lists
/// the ones there are.
pub fn find3<'r>(
    registry: &'r [ModelEntry],
    token: &str,
) -> Result<(&'r ModelEntry, Flavour), FmiError> {
    for entry in registry {
        if (entry.instantiation_token)() == token {
            return Ok((entry, Flavour::Plain));
        }
        if entry
            .clocked
            .is_some_and(|c| (c.instantiation_token)() == token)
        {
            return Ok((entry, Flavour::Clocked));
        }
    }
    let mut known = Vec::new();
    for entry in registry {
        known.push(format!(
            "{} {}",
            entry.identifier,
            (entry.instantiation_token)()
        ));
        if let Some(clocked) = entry.clocked {
            known.push(format!(
                "{} {}",
                clocked.identifier,
                (clocked.instantiation_token)()
            ));
        }
    }
    Err(FmiError::UnknownToken {
        token: token.to_owned(),
        known: if known.is_empty() {
            "none".to_owned()
        } else {
            known.join(", ")
        },
    })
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

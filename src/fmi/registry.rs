//! The models one binary exports, found by the GUID the importer passes to `fmi2Instantiate`.

use crate::fmi::error::FmiError;
use crate::fmi::instance::{Component, Instance};
use crate::fmi::model::{guid, Model};

/// One exportable model: how to recognise it and how to make an instance of it.
pub struct ModelEntry {
    pub identifier: &'static str,
    pub guid: fn() -> String,
    pub instantiate: fn() -> Result<Box<dyn Component>, FmiError>,
}

impl ModelEntry {
    pub const fn of<M: Model>() -> Self {
        Self {
            identifier: M::MODEL_IDENTIFIER,
            guid: guid::<M>,
            instantiate: instantiate::<M>,
        }
    }
}

fn instantiate<M: Model>() -> Result<Box<dyn Component>, FmiError> {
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

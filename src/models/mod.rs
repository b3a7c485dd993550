//! The three FMUs: thin adapters from the plain-Rust models to [`crate::fmi::model::Model`].

pub mod adaptive;
pub mod pid;
pub mod plant;
mod table;

use crate::fmi::registry::ModelEntry;

/// Every model this binary exports; `fmi2Instantiate` picks one by GUID.
pub static REGISTRY: &[ModelEntry] = &[
    ModelEntry::with_model_exchange::<plant::PlantFmu>(),
    ModelEntry::of::<adaptive::AdaptiveFmu>(),
    ModelEntry::of::<pid::PidFmu>(),
];

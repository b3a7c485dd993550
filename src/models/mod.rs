//! The FMUs: thin adapters from the plain-Rust models to [`crate::fmi::model::Model`].

pub mod adaptive;
mod clocked;
pub mod pid;
pub mod plant;
pub mod servo_loop;
mod table;

use crate::fmi::registry::ModelEntry;

/// Every model this binary exports; `fmi2Instantiate` picks one by GUID.
pub static REGISTRY: &[ModelEntry] = &[
    ModelEntry::with_model_exchange::<plant::PlantFmu>(),
    ModelEntry::of::<adaptive::AdaptiveFmu>().with_clock::<adaptive::AdaptiveFmu>(),
    ModelEntry::of::<pid::PidFmu>().with_clock::<pid::PidFmu>(),
    ModelEntry::of::<servo_loop::LoopFmu>(),
];

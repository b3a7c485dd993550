//! The three FMUs: thin adapters from the plain-Rust models to [`crate::fmi::model::Model`].

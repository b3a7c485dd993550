//! The generic FMI 2.0 co-simulation layer. It knows nothing of physics: models plug in
//! through [`model::Model`] and a variable table.

pub mod model;
pub mod types;
pub mod units;

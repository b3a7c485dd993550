//! The generic FMI 3.0 layer, beside the 2.0 one ([`crate::fmi`]) and sharing what is common:
//! the variable table and its cells, the guard and its panic boundary, the decoding of C
//! arrays, the logging text, the snapshots and their validation, the registry. Only the
//! state table ([`state::Call3`]), the C types and the calls 3.0 adds are its own.
//!
//! | FMI 3.0 | how it is served |
//! |---|---|
//! | `fmi3InstantiateCoSimulation` / `…ModelExchange` | the registry's entry whose `instantiationToken` matches (the plain FMU's, or the clocked FMU's) |
//! | `fmi3Get/SetFloat64`, `Int32`, `Boolean` | the 2.0 instance's table (`Real`, `Integer`, `Boolean` rows); Booleans as bytes |
//! | `fmi3Get/SetUInt64` | the table's Integer rows that [`crate::fmi::model::Model::STRUCTURAL_PARAMETERS`] names (set in Configuration Mode only) |
//! | arrays (`fmi3GetFloat64` of an array's reference) | [`crate::fmi::model::Model::arrays`], sized by its structural parameters |
//! | `fmi3GetFloat64` of [`TIME_VALUE_REFERENCE`] | the instance's time (the `independent` variable) |
//! | Event Mode, `fmi3SetClock`, `fmi3UpdateDiscreteStates` | a clocked FMU's [`crate::fmi::model::Clocked`] hooks |
//! | every other function of the header | exported; refused with `fmi3Error` and the reason where the capability is not declared |

pub mod description;
pub mod exports;
pub mod instance;
pub mod state;
pub mod types;

use crate::fmi::model::ValueReference;

/// The value reference of `time`, the one `causality="independent"` variable of every FMI
/// 3.0 model description (value references 0–56 are the tables' own).
pub const TIME_VALUE_REFERENCE: ValueReference = 1000;

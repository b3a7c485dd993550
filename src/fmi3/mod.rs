//! The generic FMI 3.0 layer, beside the 2.0 one in [`crate::fmi`] (whose variable tables,
//! snapshots, logging text and registry it shares).

pub mod description;

/// The value reference of the one `independent` variable, `time` (FMI 3.0 requires exactly one;
/// the tables' references 0–56 are taken).
pub const TIME_VALUE_REFERENCE: u32 = 1000;

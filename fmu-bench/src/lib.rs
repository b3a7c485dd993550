//! Benchmarks of hdd-servo-fmu (issue 8): where the cost of a communication step goes.
//!
//! `cargo xtask bench` packages the FMUs, runs the two bench targets of this crate and
//! prints one summary table. `benches/cost.rs` (criterion) times the controller step, the
//! plant's `fmi2DoStep` and the whole loop through the C ABI; `benches/accuracy.rs` puts our
//! integrator side by side with other stiff solvers on the same ODE. This library holds what
//! both share: the C ABI driver, the workload, the other solvers and the result files.

pub mod cabi;
pub mod cvode;
#[cfg(feature = "diffsol")]
pub mod diffsol_solver;
pub mod results;
pub mod rounds;
pub mod solvers;
pub mod workload;

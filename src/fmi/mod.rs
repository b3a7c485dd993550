//! The generic FMI 2.0 co-simulation layer. It knows nothing of physics: models plug in
//! through [`model::Model`] and a variable table. A model that implements
//! [`model::ModelExchange`] as well is also offered as Model Exchange ([`exchange`]).
//!
//! # The call flow of one `fmi2DoStep`
//!
//! | layer | what happens |
//! |---|---|
//! | C importer | `fmi2DoStep(c, t, h, noSetFMUStatePriorToCurrentPoint)` |
//! | [`exports::fmi2DoStep`] | `c` (NULL → `fmi2Error`) becomes a [`handle::Handle`] |
//! | [`handle::Guarded::do_step_guarded`] | one dynamic call into code compiled for the model: [`handle::Guard`] refuses the call after a panic or outside `StepComplete` ([`state::Call::allowed_in`]), traces it under `logCalls`, runs the step inside `catch_unwind` (`fmi2GetReal` and `fmi2SetReal` likewise; every other call goes through [`handle::Handle::call`], the same guard around a `dyn Component`) |
//! | [`instance::Component::do_step`] on [`instance::Instance<M>`] | checks `h > 0` and finite, `t` against the instance's time, `t + h` against the stop time |
//! | [`model::Model::do_step`] | the model adapter (`crate::models`) holds its inputs and advances |
//! | physics | e.g. `Plant::advance`: the Rosenbrock integrator to `t + h` |
//!
//! On the way back, the Real outputs and hidden states must be finite
//! ([`model::Model::results_finite`]); if one is not, the model is put back as it was before
//! the step ([`model::Model::undo_step`]) and the call returns `fmi2Discard`. Otherwise
//! `Ok` sets the instance's time to `t + h` and returns `fmi2OK`; an
//! error becomes an [`error::FmiError`], is logged once through [`logging::Logger::report`]
//! as `"fmi2DoStep: <reason>"` and mapped to its `fmi2Status` by [`error::FmiError::status`];
//! a model error also puts the instance in the `Error` state, a panic poisons it
//! (`fmi2Error`; only `fmi2Reset`, `fmi2SetFMUstate` or `fmi2FreeInstance` may follow).
//! Nothing on the successful path allocates (log messages are formatted into a stack buffer);
//! `tests/ffi_alloc.rs` counts it.

pub mod description;
pub mod error;
pub mod exchange;
pub mod exports;
pub mod handle;
pub mod instance;
pub mod layout;
pub mod logging;
pub mod model;
pub mod registry;
pub mod snapshot;
pub mod state;
pub mod types;
pub mod units;

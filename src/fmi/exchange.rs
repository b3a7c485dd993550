//! Instances of models that also offer FMI 2.0 Model Exchange ([`ModelExchange`]).
//!
//! [`ExchangeInstance`] wraps an [`Instance`] and adds what the opt-in trait allows: the
//! Model Exchange modes and calls, and the analytic directional derivative, which a
//! co-simulation instance of the same model answers too. Everything else is the wrapped
//! instance's, so such a model's co-simulation behaves exactly as any other model's.

use crate::fmi::error::FmiError;
use crate::fmi::instance::{Component, Instance, Lifecycle};
use crate::fmi::model::{Causality, ModelError, ModelExchange, ValueReference};
use crate::fmi::snapshot::Snapshot;
use crate::fmi::state::{Interface, State};
use crate::fmi::types::fmi2Boolean;
use crate::params::{check, Rule};

/// An instance of `M` for `interface`.
pub struct ExchangeInstance<M: ModelExchange> {
    interface: Interface,
    inner: Instance<M>,
}

impl<M: ModelExchange> ExchangeInstance<M> {
    pub fn new(interface: Interface) -> Result<Self, FmiError> {
        let mut inner = Instance::<M>::new()?;
        if interface == Interface::ModelExchange {
            // A co-simulation state restored into a Model Exchange instance (or the other
            // way round) would land in a mode the other state table does not know.
            let key = format!("{} (Model Exchange)", crate::fmi::model::guid::<M>());
            inner = inner.with_snapshot_key(key);
        }
        Ok(Self { interface, inner })
    }

    /// Snapshots of this instance carry `key` (FMI 3.0 instances: a key of their own, so
    /// that no 2.0 state restores into them, nor theirs into a 2.0 instance).
    pub(crate) fn with_snapshot_key(mut self, key: String) -> Self {
        self.inner = self.inner.with_snapshot_key(key);
        self
    }

    pub(crate) fn inner(&self) -> &Instance<M> {
        &self.inner
    }

    pub(crate) fn inner_mut(&mut self) -> &mut Instance<M> {
        &mut self.inner
    }

    fn is_state(vr: ValueReference) -> bool {
        M::CONTINUOUS_STATES.iter().any(|s| s.state == vr)
    }

    fn is_derivative(vr: ValueReference) -> bool {
        M::CONTINUOUS_STATES.iter().any(|s| s.derivative == vr)
    }

    /// Checks that `vr` may be an unknown (`known == false`) or a known of the Jacobian:
    /// outputs and, in Model Exchange, state derivatives as unknowns; inputs and, in Model
    /// Exchange, states as knowns.
    fn check_operand(&self, vr: ValueReference, known: bool) -> Result<(), FmiError> {
        let row = self.inner.row(vr)?;
        let exchange = self.interface == Interface::ModelExchange;
        let (fits, role, expected) = if known {
            (
                row.causality == Causality::Input || (exchange && Self::is_state(vr)),
                "known",
                if exchange {
                    "an input or a continuous state"
                } else {
                    "an input"
                },
            )
        } else {
            (
                row.causality == Causality::Output || (exchange && Self::is_derivative(vr)),
                "unknown",
                if exchange {
                    "an output or a state derivative"
                } else {
                    "an output"
                },
            )
        };
        if fits {
            Ok(())
        } else {
            Err(FmiError::NotInJacobian {
                vr,
                name: row.name,
                role,
                expected,
            })
        }
    }

    fn states(argument: &'static str, given: usize) -> Result<(), FmiError> {
        check_length(argument, given, M::CONTINUOUS_STATES.len())
    }

    /// `fmi2Discard` naming the first non-finite value of `values` (of the variables `vr`):
    /// finite states the importer set can still lie where the model overflows. The values
    /// are then all NaN, so that nothing in the caller's array passes for a result.
    fn evaluable(
        &self,
        what: &'static str,
        vr: impl IntoIterator<Item = ValueReference>,
        values: &mut [f64],
    ) -> Result<(), FmiError> {
        let found = vr
            .into_iter()
            .zip(values.iter())
            .find(|(_, v)| !v.is_finite())
            .map(|(vr, &value)| (vr, value));
        match found {
            None => Ok(()),
            Some((vr, value)) => {
                values.fill(f64::NAN);
                Err(FmiError::NotEvaluable {
                    what,
                    name: self.inner.row(vr).map_or("?", |row| row.name),
                    value,
                })
            }
        }
    }

    /// In Model Exchange the states are the importer's, so a non-finite value is the
    /// standard's "outside of the model's domain": `fmi2Discard`, as for derivatives.
    fn in_domain(&self, error: FmiError) -> FmiError {
        match error {
            FmiError::NonFinite { what, name, value }
                if self.interface == Interface::ModelExchange =>
            {
                FmiError::NotEvaluable { what, name, value }
            }
            other => other,
        }
    }
}

impl<M: ModelExchange> Lifecycle for ExchangeInstance<M> {
    #[inline(always)]
    fn state(&self) -> State {
        self.inner.state()
    }

    fn force_state(&mut self, state: State) {
        self.inner.force_state(state);
    }
}

impl<M: ModelExchange> Component for ExchangeInstance<M> {
    fn time(&self) -> f64 {
        self.inner.time()
    }

    fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<(), FmiError> {
        self.inner
            .setup_experiment(tolerance, start_time, stop_time)?;
        self.inner.model_mut().set_time(start_time);
        Ok(())
    }

    fn enter_initialization_mode(&mut self) -> Result<(), FmiError> {
        self.inner.enter_initialization_mode()
    }

    /// Model Exchange continues in Event Mode, as the standard has it.
    fn exit_initialization_mode(&mut self) -> Result<(), FmiError> {
        self.inner.exit_initialization_mode()?;
        if self.interface == Interface::ModelExchange {
            self.inner.set_state(State::EventMode);
        }
        Ok(())
    }

    fn terminate(&mut self) -> Result<(), FmiError> {
        if matches!(
            self.inner.state(),
            State::EventMode | State::ContinuousTimeMode
        ) {
            self.inner.set_state(State::Terminated);
            return Ok(());
        }
        self.inner.terminate()
    }

    fn reset(&mut self) -> Result<(), FmiError> {
        self.inner.reset()
    }

    /// The wrapped instance refuses a non-finite value; in Model Exchange as a `fmi2Discard`.
    #[inline(always)]
    fn get_real(&mut self, vr: &[ValueReference], value: &mut [f64]) -> Result<(), FmiError> {
        self.inner
            .get_real(vr, value)
            .map_err(|error| self.in_domain(error))
    }

    fn get_integer(&mut self, vr: &[ValueReference], value: &mut [i32]) -> Result<(), FmiError> {
        self.inner.get_integer(vr, value)
    }

    fn get_boolean(
        &mut self,
        vr: &[ValueReference],
        value: &mut [fmi2Boolean],
    ) -> Result<(), FmiError> {
        self.inner.get_boolean(vr, value)
    }

    #[inline(always)]
    fn set_real(&mut self, vr: &[ValueReference], value: &[f64]) -> Result<(), FmiError> {
        self.inner.set_real(vr, value)
    }

    fn set_integer(&mut self, vr: &[ValueReference], value: &[i32]) -> Result<(), FmiError> {
        self.inner.set_integer(vr, value)
    }

    fn set_boolean(
        &mut self,
        vr: &[ValueReference],
        value: &[fmi2Boolean],
    ) -> Result<(), FmiError> {
        self.inner.set_boolean(vr, value)
    }

    fn string_access(&self, vr: &[ValueReference]) -> Result<(), FmiError> {
        self.inner.string_access(vr)
    }

    #[inline(always)]
    fn do_step(&mut self, t: f64, h: f64) -> Result<(), FmiError> {
        self.inner.do_step(t, h)
    }

    fn snapshot(&self) -> Snapshot {
        self.inner.snapshot()
    }

    fn restore(&mut self, snapshot: &Snapshot) -> Result<(), FmiError> {
        self.inner.restore(snapshot)
    }

    fn serialize(&self, snapshot: &Snapshot) -> Result<Vec<u8>, FmiError> {
        self.inner.serialize(snapshot)
    }

    fn deserialize(&self, bytes: &[u8]) -> Result<Snapshot, FmiError> {
        self.inner.deserialize(bytes)
    }

    fn interface(&self) -> Interface {
        self.interface
    }

    /// Every reference is checked before anything is written.
    fn directional_derivative(
        &mut self,
        unknowns: &[ValueReference],
        knowns: &[ValueReference],
        dv_known: &[f64],
        dv_unknown: &mut [f64],
    ) -> Result<(), FmiError> {
        for &vr in unknowns {
            self.check_operand(vr, false)?;
        }
        for (&vr, &seed) in knowns.iter().zip(dv_known) {
            self.check_operand(vr, true)?;
            if !seed.is_finite() {
                return Err(FmiError::InvalidArgument {
                    argument: "dvKnown",
                    value: seed,
                    rule: "finite",
                });
            }
        }
        let model = self.inner.model();
        for (&unknown, out) in unknowns.iter().zip(dv_unknown.iter_mut()) {
            *out = knowns
                .iter()
                .zip(dv_known)
                .map(|(&known, &seed)| model.partial_derivative(unknown, known) * seed)
                .sum();
        }
        // A huge seed or a state where the Jacobian overflows.
        self.evaluable(
            "directional derivative of",
            unknowns.iter().copied(),
            dv_unknown,
        )
    }

    fn set_time(&mut self, t: f64) -> Result<(), FmiError> {
        if !t.is_finite() {
            return Err(FmiError::InvalidArgument {
                argument: "time",
                value: t,
                rule: "finite",
            });
        }
        self.inner.set_time(t);
        self.inner.model_mut().set_time(t);
        Ok(())
    }

    /// A non-finite state is refused and leaves the instance in Error: the importer's
    /// solver has diverged.
    fn set_continuous_states(&mut self, x: &[f64]) -> Result<(), FmiError> {
        Self::states("x", x.len())?;
        let refused = M::CONTINUOUS_STATES
            .iter()
            .zip(x)
            .find_map(|(state, &value)| {
                let name = self.inner.row(state.state).map_or("x", |row| row.name);
                check(name, value, Rule::Finite).err()
            });
        if let Some(error) = refused {
            return Err(self.inner.model_failed(ModelError::Parameter(error)));
        }
        match self.inner.model_mut().set_continuous_states(x) {
            Ok(()) => Ok(()),
            Err(error) => Err(self.inner.model_failed(error)),
        }
    }

    fn get_continuous_states(&mut self, x: &mut [f64]) -> Result<(), FmiError> {
        Self::states("x", x.len())?;
        self.inner.model().continuous_states(x);
        self.evaluable("state", M::CONTINUOUS_STATES.iter().map(|s| s.state), x)
    }

    fn get_derivatives(&mut self, dx: &mut [f64]) -> Result<(), FmiError> {
        Self::states("derivatives", dx.len())?;
        self.inner.model().derivatives(dx);
        self.evaluable(
            "derivative",
            M::CONTINUOUS_STATES.iter().map(|s| s.derivative),
            dx,
        )
    }

    fn get_event_indicators(&mut self, z: &mut [f64]) -> Result<(), FmiError> {
        check_length("eventIndicators", z.len(), M::EVENT_INDICATORS.len())?;
        self.inner.model().event_indicators(z);
        match z.iter().position(|v| !v.is_finite()) {
            None => Ok(()),
            Some(at) => {
                let value = z[at];
                z.fill(f64::NAN);
                Err(FmiError::NotEvaluable {
                    what: "event indicator",
                    name: M::EVENT_INDICATORS[at],
                    value,
                })
            }
        }
    }

    fn get_nominals(&mut self, nominal: &mut [f64]) -> Result<(), FmiError> {
        Self::states("x_nominal", nominal.len())?;
        for (out, state) in nominal.iter_mut().zip(M::CONTINUOUS_STATES) {
            *out = state.nominal;
        }
        self.evaluable(
            "nominal of",
            M::CONTINUOUS_STATES.iter().map(|s| s.state),
            nominal,
        )
    }

    fn enter_event_mode(&mut self) -> Result<(), FmiError> {
        self.inner.set_state(State::EventMode);
        Ok(())
    }

    fn enter_continuous_time_mode(&mut self) -> Result<(), FmiError> {
        self.inner.set_state(State::ContinuousTimeMode);
        Ok(())
    }
}

/// An array whose length must be `expected` (a model's number of states, of event
/// indicators, of the other array of a call).
pub(crate) fn check_length(
    argument: &'static str,
    given: usize,
    expected: usize,
) -> Result<(), FmiError> {
    if given == expected {
        Ok(())
    } else {
        Err(FmiError::ArrayLength {
            argument,
            given,
            expected,
        })
    }
}

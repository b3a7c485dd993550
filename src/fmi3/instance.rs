//! One FMI 3.0 instance: a 2.0 instance (its table, cells, checks and snapshots) with what
//! 3.0 adds around it: the Float64/Int32/UInt64/Boolean views of the table, arrays, the
//! `time` variable, Configuration Mode, Event Mode in Co-Simulation and a clocked model's
//! periodic input clock. [`Component3`] is its object-safe face for the exports.

use crate::fmi::error::{ClockRefusal, FmiError, NotSettable};
use crate::fmi::exchange::ExchangeInstance;
use crate::fmi::handle::{Guard, Handle};
use crate::fmi::instance::{Component, Instance, Lifecycle};
use crate::fmi::logging::Logger;
use crate::fmi::model::{
    ArrayVariable, Clocked, InputClock, Model, ModelError, ModelExchange, ValueReference,
};
use crate::fmi::state::{Interface, State};
use crate::fmi3::types::fmi3IntervalUnchanged;
use crate::fmi3::TIME_VALUE_REFERENCE;
use std::marker::PhantomData;

/// Relative tolerance for matching a time to a clock tick (as the 2.0 layer matches a
/// communication point to the instance's time).
const TICK_TOLERANCE: f64 = 1e-9;

/// What the FMI 3.0 exports call, for any model.
pub trait Component3: Lifecycle {
    /// The 2.0 face of the same instance, for what both versions do alike (reset, FMU
    /// states, Int32 and directional derivatives, Model Exchange).
    fn shared(&mut self) -> &mut dyn Component;
    fn shared_ref(&self) -> &dyn Component;
    /// `fmi3EnterInitializationMode`: the experiment's set-up and the mode change at once.
    fn enter_initialization_mode(
        &mut self,
        tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<(), FmiError>;
    /// Model Exchange and Co-Simulation with Event Mode continue in Event Mode, plain
    /// Co-Simulation in Step Mode (FMI 3.0.2 §2.3.4).
    fn exit_initialization_mode(&mut self) -> Result<(), FmiError>;
    fn enter_configuration_mode(&mut self) -> Result<(), FmiError>;
    fn exit_configuration_mode(&mut self) -> Result<(), FmiError>;
    fn enter_event_mode(&mut self) -> Result<(), FmiError>;
    fn enter_step_mode(&mut self) -> Result<(), FmiError>;
    /// `fmi3UpdateDiscreteStates`: the next time event, if there is one (the clock's tick).
    fn update_discrete_states(&mut self) -> Result<Option<f64>, FmiError>;
    fn reset(&mut self) -> Result<(), FmiError>;
    /// After `fmi3SetFMUState`: the clock's bookkeeping follows the restored time and mode.
    fn restored(&mut self);
    /// `values.len()` may exceed `vr.len()` by the elements of arrays.
    fn get_float64(&mut self, vr: &[ValueReference], values: &mut [f64]) -> Result<(), FmiError>;
    fn set_float64(&mut self, vr: &[ValueReference], values: &[f64]) -> Result<(), FmiError>;
    fn get_int32(&mut self, vr: &[ValueReference], values: &mut [i32]) -> Result<(), FmiError>;
    fn set_int32(&mut self, vr: &[ValueReference], values: &[i32]) -> Result<(), FmiError>;
    fn get_uint64(&mut self, vr: &[ValueReference], values: &mut [u64]) -> Result<(), FmiError>;
    fn set_uint64(&mut self, vr: &[ValueReference], values: &[u64]) -> Result<(), FmiError>;
    fn get_boolean(&mut self, vr: &[ValueReference], values: &mut [u8]) -> Result<(), FmiError>;
    fn set_boolean(&mut self, vr: &[ValueReference], values: &[u8]) -> Result<(), FmiError>;
    /// A get or set of a type no variable has (`type_name`): empty is fine, any reference
    /// is refused as unknown or of another type.
    fn no_variables_of(
        &self,
        vr: &[ValueReference],
        type_name: &'static str,
    ) -> Result<(), FmiError>;
    fn set_clock(&mut self, vr: &[ValueReference], values: &[u8]) -> Result<(), FmiError>;
    fn get_clock(&mut self, vr: &[ValueReference], values: &mut [u8]) -> Result<(), FmiError>;
    /// `fmi3GetIntervalDecimal`: the constant interval and `fmi3IntervalUnchanged`.
    fn get_interval(
        &self,
        vr: &[ValueReference],
        intervals: &mut [f64],
        qualifiers: &mut [i32],
    ) -> Result<(), FmiError>;
    /// `fmi3GetShiftDecimal`: 0 (the first tick is at the start time).
    fn get_shift(&self, vr: &[ValueReference], shifts: &mut [f64]) -> Result<(), FmiError>;
    /// `Ok(true)`: the step returned early, at a clock tick, before `t + h` (`earlyReturn`);
    /// the instance's time is `lastSuccessfulTime` either way.
    fn do_step(&mut self, t: f64, h: f64) -> Result<bool, FmiError>;
    /// The sizes Model Exchange reports (`fmi3GetNumberOf…`): states and event indicators.
    fn model_exchange_sizes(&self) -> (usize, usize);
}

/// A clocked model's clock and hooks (from its [`Clocked`] impl).
pub struct ClockHooks<M> {
    pub clock: InputClock,
    pub clocked_variables: &'static [ValueReference],
    pub ticked: fn(&mut M, f64) -> Result<(), ModelError>,
    pub update: fn(&mut M, f64) -> Result<(), ModelError>,
    pub hold: HoldHook<M>,
}

/// [`Clocked::hold`]: Step Mode between ticks.
pub type HoldHook<M> = fn(&mut M, f64, f64) -> Result<(), ModelError>;

impl<M: Clocked> ClockHooks<M> {
    pub fn of() -> Self {
        Self {
            clock: M::CLOCK,
            clocked_variables: M::CLOCKED_VARIABLES,
            ticked: M::clock_ticked,
            update: M::clock_update,
            hold: M::hold,
        }
    }
}

/// Where the clock is: how many ticks have been handled, and whether it is active now.
#[derive(Debug, Clone, Copy, Default)]
struct ClockState {
    handled: u64,
    active: bool,
}

/// The 2.0 instance kinds an FMI 3.0 instance wraps, as the wrapper reaches their model.
pub trait Inner<M: Model>: Component {
    fn instance(&self) -> &Instance<M>;
    fn instance_mut(&mut self) -> &mut Instance<M>;
    /// The numbers of continuous states and event indicators (zero for co-simulation only).
    fn sizes(&self) -> (usize, usize) {
        (0, 0)
    }
}

impl<M: Model> Inner<M> for Instance<M> {
    fn instance(&self) -> &Instance<M> {
        self
    }
    fn instance_mut(&mut self) -> &mut Instance<M> {
        self
    }
}

impl<M: ModelExchange> Inner<M> for ExchangeInstance<M> {
    fn instance(&self) -> &Instance<M> {
        self.inner()
    }
    fn instance_mut(&mut self) -> &mut Instance<M> {
        self.inner_mut()
    }
    fn sizes(&self) -> (usize, usize) {
        (M::CONTINUOUS_STATES.len(), M::EVENT_INDICATORS.len())
    }
}

/// An FMI 3.0 instance of model `M` around its 2.0 instance `C`.
pub struct Instance3<M: Model, C: Inner<M>> {
    inner: C,
    identifier: &'static str,
    interface: Interface,
    event_mode_used: bool,
    early_return_allowed: bool,
    clock: Option<ClockHooks<M>>,
    ticks: ClockState,
    /// A clocked instance was set in Step Mode since its last `fmi3DoStep`: a get must wait.
    set_in_step: bool,
    model: PhantomData<M>,
}

/// How an FMI 3.0 instance was asked for (`fmi3InstantiateCoSimulation`'s flags).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Options {
    pub interface: Interface,
    pub event_mode_used: bool,
    pub early_return_allowed: bool,
}

impl<M: Model, C: Inner<M>> Instance3<M, C> {
    /// Refuses Event Mode for an FMU without it, and its absence for a clocked one.
    pub fn new(
        inner: C,
        identifier: &'static str,
        options: Options,
        clock: Option<ClockHooks<M>>,
    ) -> Result<Self, FmiError> {
        let co_simulation = options.interface == Interface::CoSimulation;
        if co_simulation && clock.is_some() && !options.event_mode_used {
            return Err(FmiError::EventModeRequired { identifier });
        }
        if co_simulation && clock.is_none() && options.event_mode_used {
            return Err(FmiError::NoEventMode { identifier });
        }
        Ok(Self {
            inner,
            identifier,
            interface: options.interface,
            event_mode_used: co_simulation && options.event_mode_used,
            early_return_allowed: options.early_return_allowed,
            clock,
            ticks: ClockState::default(),
            set_in_step: false,
            model: PhantomData,
        })
    }

    /// FMI 3.0.2 §4.2 forbids a get after a set in Step Mode with no `fmi3DoStep` between.
    /// The clocked FMUs enforce it: their law runs in Event Mode, so a get in Step Mode could
    /// only answer outputs the inputs just set have not reached. The plain FMUs keep 2.0's
    /// Set-then-Get (the law on the inputs as set), which the engines that run the 3.0 SSP
    /// (ecos, fmucontainer) rely on.
    #[inline(always)]
    fn enforces_get_after_set(&self) -> bool {
        self.clock.is_some()
            && self.interface == Interface::CoSimulation
            && self.inner.state() == State::StepComplete
    }

    #[inline(always)]
    fn note_set(&mut self) {
        if self.enforces_get_after_set() {
            self.set_in_step = true;
        }
    }

    #[inline(always)]
    fn check_get(&self) -> Result<(), FmiError> {
        if self.set_in_step && self.enforces_get_after_set() {
            return Err(FmiError::GetAfterSet);
        }
        Ok(())
    }

    fn instance(&self) -> &Instance<M> {
        self.inner.instance()
    }

    /// The time of tick `k`: the start time plus `k` intervals, multiplied, not summed.
    fn tick_time(&self, interval: f64, k: u64) -> f64 {
        self.instance().start_time() + k as f64 * interval
    }

    fn slack(t: f64) -> f64 {
        TICK_TOLERANCE * t.abs().max(1.0)
    }

    /// The next tick not handled yet and the hook that holds the outputs until it, if the
    /// model has a clock.
    fn pending_tick(&self) -> Option<(f64, HoldHook<M>)> {
        let clock = self.clock.as_ref()?;
        Some((
            self.tick_time(clock.clock.interval, self.ticks.handled),
            clock.hold,
        ))
    }

    fn array(vr: ValueReference) -> Option<&'static ArrayVariable<M>> {
        M::arrays().iter().find(|a| a.value_reference == vr)
    }

    fn is_structural(vr: ValueReference) -> bool {
        M::STRUCTURAL_PARAMETERS.contains(&vr)
    }

    /// The number of elements of `array`: the product of its structural parameters.
    fn array_len(&mut self, array: &ArrayVariable<M>) -> Result<usize, FmiError> {
        let mut len = 1usize;
        for &dimension in array.dimensions {
            let mut size = [0];
            self.inner.get_integer(&[dimension], &mut size)?;
            len = len.saturating_mul(usize::try_from(size[0]).unwrap_or(0));
        }
        Ok(len)
    }

    /// `fmi3GetFloat64` one reference at a time: `time`, arrays and scalars.
    #[cold]
    #[inline(never)]
    fn get_float64_general(
        &mut self,
        vr: &[ValueReference],
        values: &mut [f64],
    ) -> Result<(), FmiError> {
        let mut at = 0;
        let given = values.len();
        let too_short = |needed: usize| FmiError::ArrayLength {
            argument: "values",
            given,
            expected: needed,
        };
        for &r in vr {
            if r == TIME_VALUE_REFERENCE {
                *values.get_mut(at).ok_or(too_short(at + 1))? = self.inner.time();
                at += 1;
            } else if let Some(array) = Self::array(r) {
                let len = self.array_len(array)?;
                let slot = values.get_mut(at..at + len).ok_or(too_short(at + len))?;
                self.inner.instance_mut().model_mut().update_outputs();
                (array.get)(self.instance().model(), slot);
                if let Some(&value) = slot.iter().find(|v| !v.is_finite()) {
                    values.fill(f64::NAN);
                    return Err(FmiError::NonFinite {
                        what: "array",
                        name: array.name,
                        value,
                    });
                }
                at += len;
            } else {
                let slot = values.get_mut(at..at + 1).ok_or(too_short(at + 1))?;
                self.inner.get_real(&[r], slot).map_err(names3)?;
                at += 1;
            }
        }
        if at == values.len() {
            Ok(())
        } else {
            Err(FmiError::ArrayLength {
                argument: "values",
                given: values.len(),
                expected: at,
            })
        }
    }

    /// A refusal of a structural parameter through an Int32 call: it is a UInt64 in 3.0.
    fn check_not_structural(&self, vr: &[ValueReference]) -> Result<(), FmiError> {
        match vr.iter().find(|&&r| Self::is_structural(r)) {
            None => Ok(()),
            Some(&r) => Err(FmiError::WrongType {
                vr: r,
                name: self.instance().row(r).map_or("?", |row| row.name),
                expected: "Int32",
                actual: "UInt64",
            }),
        }
    }

    /// Every reference of a UInt64 call must be a structural parameter.
    fn check_structural(&self, vr: &[ValueReference]) -> Result<(), FmiError> {
        for &r in vr {
            if !Self::is_structural(r) {
                let row = self.variable_row(r)?;
                return Err(FmiError::WrongType {
                    vr: r,
                    name: row.0,
                    expected: "UInt64",
                    actual: row.1,
                });
            }
        }
        Ok(())
    }

    /// The name and FMI 3.0 type of any variable of the FMU: a table row, an array, `time`
    /// or the clock.
    fn variable_row(&self, vr: ValueReference) -> Result<(&'static str, &'static str), FmiError> {
        if vr == TIME_VALUE_REFERENCE {
            return Ok(("time", "Float64"));
        }
        if let Some(array) = Self::array(vr) {
            return Ok((array.name, "Float64"));
        }
        if let Some(clock) = self
            .clock
            .as_ref()
            .filter(|c| c.clock.value_reference == vr)
        {
            return Ok((clock.clock.name, "Clock"));
        }
        let row = self.instance().row(vr)?;
        let type_name = match row.type_name() {
            "Real" => "Float64",
            "Integer" if Self::is_structural(vr) => "UInt64",
            "Integer" => "Int32",
            other => other,
        };
        Ok((row.name, type_name))
    }

    /// The clock, if `vr` is all its references.
    fn clock_of(&self, vr: &[ValueReference]) -> Result<Option<&ClockHooks<M>>, FmiError> {
        for &r in vr {
            let (name, type_name) = self.variable_row(r)?;
            if type_name != "Clock" {
                return Err(FmiError::WrongType {
                    vr: r,
                    name,
                    expected: "Clock",
                    actual: type_name,
                });
            }
        }
        Ok(if vr.is_empty() {
            None
        } else {
            self.clock.as_ref()
        })
    }

    fn model_failed(&mut self, error: ModelError) -> FmiError {
        self.inner.instance_mut().model_failed(error)
    }

    /// A clocked step: the outputs hold, up to the next tick at most.
    fn hold_step(
        &mut self,
        t: f64,
        h: f64,
        tick: f64,
        hold: HoldHook<M>,
    ) -> Result<bool, FmiError> {
        let slack = Self::slack(tick);
        if t >= tick - slack {
            return Err(FmiError::Clock(ClockRefusal::TickPending { tick }));
        }
        let end = t + h;
        let early = end > tick + slack;
        if early && !self.early_return_allowed {
            return Err(FmiError::Clock(ClockRefusal::StepSkipsTick {
                t,
                end,
                tick,
            }));
        }
        // An early return stops at the tick, which the importer then handles in Event Mode.
        let h = if early { tick - t } else { h };
        self.inner.instance_mut().do_step_with(t, h, hold)?;
        Ok(early)
    }
}

/// The 2.0 type names of a refusal in 3.0's words.
#[cold]
#[inline(never)]
fn names3(error: FmiError) -> FmiError {
    let word = |name: &'static str| match name {
        "Real" => "Float64",
        "Integer" => "Int32",
        other => other,
    };
    match error {
        FmiError::WrongType {
            vr,
            name,
            expected,
            actual,
        } => FmiError::WrongType {
            vr,
            name,
            expected: word(expected),
            actual: word(actual),
        },
        other => other,
    }
}

impl<M: Model, C: Inner<M>> Lifecycle for Instance3<M, C> {
    #[inline(always)]
    fn state(&self) -> State {
        self.inner.state()
    }

    fn force_state(&mut self, state: State) {
        self.inner.force_state(state);
    }
}

impl<M: Model, C: Inner<M>> Component3 for Instance3<M, C> {
    fn shared(&mut self) -> &mut dyn Component {
        &mut self.inner
    }

    fn shared_ref(&self) -> &dyn Component {
        &self.inner
    }

    fn enter_initialization_mode(
        &mut self,
        tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<(), FmiError> {
        self.inner
            .setup_experiment(tolerance, start_time, stop_time)?;
        self.inner.enter_initialization_mode()
    }

    fn exit_initialization_mode(&mut self) -> Result<(), FmiError> {
        self.inner.exit_initialization_mode()?;
        self.ticks = ClockState::default();
        if self.event_mode_used {
            self.inner.force_state(State::EventMode);
        }
        Ok(())
    }

    fn enter_configuration_mode(&mut self) -> Result<(), FmiError> {
        if M::STRUCTURAL_PARAMETERS.is_empty() {
            return Err(FmiError::Unsupported {
                why: "the FMU has no structural parameters, so no Configuration Mode (FMI 3.0.2 §2.3.3)",
            });
        }
        self.inner.force_state(State::ConfigurationMode);
        Ok(())
    }

    fn exit_configuration_mode(&mut self) -> Result<(), FmiError> {
        self.inner.force_state(State::Instantiated);
        Ok(())
    }

    fn enter_event_mode(&mut self) -> Result<(), FmiError> {
        if self.interface == Interface::ModelExchange {
            return self.inner.enter_event_mode();
        }
        if !self.event_mode_used {
            return Err(FmiError::NoEventMode {
                identifier: self.identifier,
            });
        }
        self.inner.force_state(State::EventMode);
        self.set_in_step = false;
        Ok(())
    }

    fn enter_step_mode(&mut self) -> Result<(), FmiError> {
        if self.ticks.active {
            // A clock set active must be taken by fmi3UpdateDiscreteStates first.
            return Err(FmiError::Clock(ClockRefusal::TickPending {
                tick: self.inner.time(),
            }));
        }
        self.inner.force_state(State::StepComplete);
        Ok(())
    }

    fn update_discrete_states(&mut self) -> Result<Option<f64>, FmiError> {
        let Some(clock) = &self.clock else {
            return Ok(None);
        };
        let (update, interval) = (clock.update, clock.clock.interval);
        if self.ticks.active {
            let t = self.inner.time();
            if let Err(error) = update(self.inner.instance_mut().model_mut(), t) {
                return Err(self.model_failed(error));
            }
            self.ticks.handled += 1;
            self.ticks.active = false;
        }
        Ok(Some(self.tick_time(interval, self.ticks.handled)))
    }

    fn reset(&mut self) -> Result<(), FmiError> {
        self.ticks = ClockState::default();
        self.set_in_step = false;
        self.inner.reset()
    }

    /// A tick at the restored time counts as handled unless the state was taken in Event
    /// Mode (where it may still be set); the clock is inactive.
    fn restored(&mut self) {
        self.set_in_step = false;
        let Some(clock) = &self.clock else {
            return;
        };
        let interval = clock.clock.interval;
        let elapsed = (self.inner.time() - self.instance().start_time()) / interval;
        let nearest = elapsed.round().max(0.0);
        let on_tick = (self.inner.time() - self.tick_time(interval, nearest as u64)).abs()
            <= Self::slack(self.inner.time());
        let handled = match self.inner.state() {
            State::Instantiated | State::InitializationMode | State::ConfigurationMode => 0.0,
            State::EventMode if on_tick => nearest,
            _ if on_tick => nearest + 1.0,
            _ => elapsed.ceil().max(0.0),
        };
        self.ticks = ClockState {
            handled: handled as u64,
            active: false,
        };
    }

    /// One value per reference (as a master's every step asks) goes straight to the 2.0
    /// instance's table; `time` and arrays are read one reference at a time.
    #[inline(always)]
    fn get_float64(&mut self, vr: &[ValueReference], values: &mut [f64]) -> Result<(), FmiError> {
        self.check_get()?;
        if vr.len() == values.len() {
            match self.inner.get_real(vr, values) {
                Ok(()) => return Ok(()),
                Err(FmiError::UnknownValueReference { .. }) => {}
                Err(error) => return Err(names3(error)),
            }
        }
        self.get_float64_general(vr, values)
    }

    #[inline(always)]
    fn set_float64(&mut self, vr: &[ValueReference], values: &[f64]) -> Result<(), FmiError> {
        self.note_set();
        if vr.len() != values.len() {
            return Err(nvalues(values.len(), vr.len()));
        }
        self.inner
            .set_real(vr, values)
            .map_err(|error| match error {
                FmiError::UnknownValueReference { vr } => match self.variable_row(vr) {
                    Ok((name, _)) => FmiError::NotSettable {
                        name,
                        why: NotSettable::ReadOnly,
                    },
                    Err(error) => error,
                },
                other => names3(other),
            })
    }

    fn get_int32(&mut self, vr: &[ValueReference], values: &mut [i32]) -> Result<(), FmiError> {
        self.check_get()?;
        if vr.len() != values.len() {
            return Err(nvalues(values.len(), vr.len()));
        }
        self.check_not_structural(vr)?;
        self.inner.get_integer(vr, values).map_err(names3)
    }

    fn set_int32(&mut self, vr: &[ValueReference], values: &[i32]) -> Result<(), FmiError> {
        self.note_set();
        if vr.len() != values.len() {
            return Err(nvalues(values.len(), vr.len()));
        }
        self.check_not_structural(vr)?;
        self.inner.set_integer(vr, values).map_err(names3)
    }

    fn get_uint64(&mut self, vr: &[ValueReference], values: &mut [u64]) -> Result<(), FmiError> {
        self.check_get()?;
        if vr.len() != values.len() {
            return Err(nvalues(values.len(), vr.len()));
        }
        self.check_structural(vr)?;
        for (&r, out) in vr.iter().zip(values) {
            let mut value = [0];
            self.inner.get_integer(&[r], &mut value)?;
            *out = u64::try_from(value[0]).unwrap_or(0);
        }
        Ok(())
    }

    /// Every reference and value is checked before the first is written.
    fn set_uint64(&mut self, vr: &[ValueReference], values: &[u64]) -> Result<(), FmiError> {
        self.note_set();
        if vr.len() != values.len() {
            return Err(nvalues(values.len(), vr.len()));
        }
        self.check_structural(vr)?;
        if let Some(&value) = values.iter().find(|&&v| i32::try_from(v).is_err()) {
            return Err(FmiError::InvalidArgument {
                argument: "values",
                value: value as f64,
                rule: "at most 2147483647",
            });
        }
        for (&r, &value) in vr.iter().zip(values) {
            // In range: checked above.
            self.inner
                .set_integer(&[r], &[value as i32])
                .map_err(names3)?;
        }
        Ok(())
    }

    fn get_boolean(&mut self, vr: &[ValueReference], values: &mut [u8]) -> Result<(), FmiError> {
        self.check_get()?;
        if vr.len() != values.len() {
            return Err(nvalues(values.len(), vr.len()));
        }
        self.inner
            .instance_mut()
            .get_boolean_bytes(vr, values)
            .map_err(names3)
    }

    fn set_boolean(&mut self, vr: &[ValueReference], values: &[u8]) -> Result<(), FmiError> {
        self.note_set();
        if vr.len() != values.len() {
            return Err(nvalues(values.len(), vr.len()));
        }
        self.inner
            .instance_mut()
            .set_boolean_bytes(vr, values)
            .map_err(names3)
    }

    fn no_variables_of(
        &self,
        vr: &[ValueReference],
        type_name: &'static str,
    ) -> Result<(), FmiError> {
        match vr.first() {
            None => Ok(()),
            Some(&r) => {
                let (name, actual) = self.variable_row(r)?;
                Err(FmiError::WrongType {
                    vr: r,
                    name,
                    expected: type_name,
                    actual,
                })
            }
        }
    }

    /// Active: only at the next tick (the instance's time). Inactive: only while it is not
    /// active (`canBeDeactivated="false"`).
    fn set_clock(&mut self, vr: &[ValueReference], values: &[u8]) -> Result<(), FmiError> {
        let Some(clock) = self.clock_of(vr)? else {
            return Ok(());
        };
        let ticked = clock.ticked;
        let tick = self.tick_time(clock.clock.interval, self.ticks.handled);
        let time = self.inner.time();
        for &value in values.iter().take(vr.len()) {
            if value == 0 {
                if self.ticks.active {
                    return Err(FmiError::Clock(ClockRefusal::CannotDeactivate));
                }
                continue;
            }
            if self.ticks.active {
                continue;
            }
            if (time - tick).abs() > Self::slack(tick) {
                return Err(FmiError::Clock(ClockRefusal::OffTick { time, tick }));
            }
            if let Err(error) = ticked(self.inner.instance_mut().model_mut(), time) {
                return Err(self.model_failed(error));
            }
            self.ticks.active = true;
        }
        Ok(())
    }

    fn get_clock(&mut self, vr: &[ValueReference], values: &mut [u8]) -> Result<(), FmiError> {
        self.clock_of(vr)?;
        values.fill(u8::from(self.ticks.active));
        Ok(())
    }

    fn get_interval(
        &self,
        vr: &[ValueReference],
        intervals: &mut [f64],
        qualifiers: &mut [i32],
    ) -> Result<(), FmiError> {
        if let Some(clock) = self.clock_of(vr)? {
            intervals.fill(clock.clock.interval);
            qualifiers.fill(fmi3IntervalUnchanged);
        }
        Ok(())
    }

    fn get_shift(&self, vr: &[ValueReference], shifts: &mut [f64]) -> Result<(), FmiError> {
        self.clock_of(vr)?;
        shifts.fill(0.0);
        Ok(())
    }

    #[inline(always)]
    fn do_step(&mut self, t: f64, h: f64) -> Result<bool, FmiError> {
        self.set_in_step = false;
        if let Some((tick, hold)) = self.pending_tick() {
            return self.hold_step(t, h, tick, hold);
        }
        self.inner.do_step(t, h)?;
        Ok(false)
    }

    fn model_exchange_sizes(&self) -> (usize, usize) {
        self.inner.sizes()
    }
}

/// `nValues` is not the number of values the references need.
#[cold]
#[inline(never)]
fn nvalues(given: usize, expected: usize) -> FmiError {
    FmiError::ArrayLength {
        argument: "values",
        given,
        expected,
    }
}

/// What an `fmi3Instance` points to: the instance behind [`Component3`] and the guard of
/// its calls (the one of the 2.0 layer, with 3.0's state table).
pub type Handle3 = Handle<dyn Component3>;

impl Handle3 {
    pub fn new(logger: Logger, interface: Interface, component: Box<dyn Component3>) -> Box<Self> {
        Self::with_guard(Guard::new(logger, interface), component)
    }
}

//! One FMU instance: the state machine's data, the model, and get/set driven by the
//! model's variable table. [`Component`] is its object-safe face for the C exports.

use crate::fmi::error::{FmiError, NotSettable};
use crate::fmi::model::{
    guid, Access, Causality, Model, ModelError, Setter, ValueReference, Variability, Variable,
};
use crate::fmi::snapshot::{self, BuildTag, Snapshot, SnapshotError};
use crate::fmi::state::{Interface, State};
use crate::fmi::types::{fmi2Boolean, fmi2False, fmi2True};
use serde::{Deserialize, Serialize};

/// Relative tolerance for matching a communication point to the instance's time.
const TIME_TOLERANCE: f64 = 1e-9;

/// What the guard of a call needs of an instance, in either version of the standard.
pub trait Lifecycle {
    fn state(&self) -> State;
    /// Puts the instance in `state` without any other change: the guard's move to the
    /// state machine's error state (FMI 3.0: Terminated after an `fmi3Error`).
    fn force_state(&mut self, state: State);
}

/// What the exported functions call, for any model.
pub trait Component: Lifecycle {
    /// The end of the last successful step (the start time before the first).
    fn time(&self) -> f64;
    fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<(), FmiError>;
    fn enter_initialization_mode(&mut self) -> Result<(), FmiError>;
    fn exit_initialization_mode(&mut self) -> Result<(), FmiError>;
    fn terminate(&mut self) -> Result<(), FmiError>;
    /// Back to the state right after instantiation.
    fn reset(&mut self) -> Result<(), FmiError>;
    fn get_real(&mut self, vr: &[ValueReference], value: &mut [f64]) -> Result<(), FmiError>;
    fn get_integer(&mut self, vr: &[ValueReference], value: &mut [i32]) -> Result<(), FmiError>;
    fn get_boolean(
        &mut self,
        vr: &[ValueReference],
        value: &mut [fmi2Boolean],
    ) -> Result<(), FmiError>;
    fn set_real(&mut self, vr: &[ValueReference], value: &[f64]) -> Result<(), FmiError>;
    fn set_integer(&mut self, vr: &[ValueReference], value: &[i32]) -> Result<(), FmiError>;
    fn set_boolean(&mut self, vr: &[ValueReference], value: &[fmi2Boolean])
        -> Result<(), FmiError>;
    /// Refuses the first of `vr` (there are no String variables); empty is fine.
    fn string_access(&self, vr: &[ValueReference]) -> Result<(), FmiError>;
    fn do_step(&mut self, t: f64, h: f64) -> Result<(), FmiError>;
    fn snapshot(&self) -> Snapshot;
    fn restore(&mut self, snapshot: &Snapshot) -> Result<(), FmiError>;
    fn serialize(&self, snapshot: &Snapshot) -> Result<Vec<u8>, FmiError>;
    /// A snapshot from bytes; the instance itself is not touched.
    fn deserialize(&self, bytes: &[u8]) -> Result<Snapshot, FmiError>;

    // Model Exchange and directional derivatives: only a model that opts in
    // ([`crate::fmi::exchange`]) overrides these; the state table keeps the Model Exchange
    // calls away from a co-simulation instance, so the defaults only answer directly.

    /// The interface the instance was created for.
    fn interface(&self) -> Interface {
        Interface::CoSimulation
    }
    /// `fmi2GetDirectionalDerivative`: `dv_unknown = J·dv_known`, `J` the Jacobian of the
    /// `unknowns` with respect to the `knowns`.
    fn directional_derivative(
        &mut self,
        _unknowns: &[ValueReference],
        _knowns: &[ValueReference],
        _dv_known: &[f64],
        _dv_unknown: &mut [f64],
    ) -> Result<(), FmiError> {
        Err(FmiError::Unsupported {
            why: "the FMU provides no directional derivatives",
        })
    }
    fn set_time(&mut self, _t: f64) -> Result<(), FmiError> {
        Err(NOT_MODEL_EXCHANGE)
    }
    fn set_continuous_states(&mut self, _x: &[f64]) -> Result<(), FmiError> {
        Err(NOT_MODEL_EXCHANGE)
    }
    fn get_continuous_states(&mut self, _x: &mut [f64]) -> Result<(), FmiError> {
        Err(NOT_MODEL_EXCHANGE)
    }
    fn get_derivatives(&mut self, _dx: &mut [f64]) -> Result<(), FmiError> {
        Err(NOT_MODEL_EXCHANGE)
    }
    fn get_event_indicators(&mut self, _z: &mut [f64]) -> Result<(), FmiError> {
        Err(NOT_MODEL_EXCHANGE)
    }
    fn get_nominals(&mut self, _nominal: &mut [f64]) -> Result<(), FmiError> {
        Err(NOT_MODEL_EXCHANGE)
    }
    fn enter_event_mode(&mut self) -> Result<(), FmiError> {
        Err(NOT_MODEL_EXCHANGE)
    }
    fn enter_continuous_time_mode(&mut self) -> Result<(), FmiError> {
        Err(NOT_MODEL_EXCHANGE)
    }
}

const NOT_MODEL_EXCHANGE: FmiError = FmiError::Unsupported {
    why: "the instance is not a Model Exchange instance",
};

/// Everything an FMU state saves: the life-cycle data and the whole model.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct InstanceData<M> {
    state: State,
    time: f64,
    start_time: f64,
    stop_time: Option<f64>,
    tolerance: Option<f64>,
    model: M,
}

/// An instance of model `M`.
pub struct Instance<M: Model> {
    guid: String,
    /// `(value reference, row of M::variables())`, sorted for binary search.
    index: Box<[(ValueReference, usize)]>,
    /// The rows as get and set of each type use them, built from `M::variables()`.
    cells: Cells<M>,
    /// The Real outputs, whose values a step must leave finite.
    outputs: Box<[Output<M>]>,
    /// What the last step may have changed, as it was before it ([`Model::save_step`]).
    before_step: M,
    /// The data right after instantiation, for `fmi2Reset`.
    pristine: InstanceData<M>,
    current: InstanceData<M>,
}

impl<M: Model> Instance<M> {
    pub fn new() -> Result<Self, FmiError> {
        let mut index: Vec<(ValueReference, usize)> = M::variables()
            .iter()
            .enumerate()
            .map(|(row, v)| (v.value_reference, row))
            .collect();
        index.sort_unstable();
        if let Some(pair) = index.windows(2).find(|pair| pair[0].0 == pair[1].0) {
            return Err(FmiError::DuplicateValueReference { vr: pair[0].0 });
        }
        let pristine = InstanceData {
            state: State::Instantiated,
            time: 0.0,
            start_time: 0.0,
            stop_time: None,
            tolerance: None,
            model: M::new(),
        };
        let outputs = M::variables()
            .iter()
            .filter(|v| v.causality == Causality::Output)
            .filter_map(|v| match v.access {
                Access::Real { get, .. } => Some(Output { name: v.name, get }),
                _ => None,
            })
            .collect();
        Ok(Self {
            guid: guid::<M>(),
            index: index.into_boxed_slice(),
            cells: Cells::new(),
            outputs,
            before_step: pristine.model.clone(),
            current: pristine.clone(),
            pristine,
        })
    }

    /// Whether every Real output and hidden state of the model is finite: one
    /// multiplication and addition per value (`v·0` is ±0 for a finite `v`, NaN otherwise)
    /// and one test for all of them.
    #[inline(always)]
    fn results_finite(&self) -> bool {
        let model = &self.current.model;
        match model.results_finite() {
            Some(finite) => finite,
            None => self.results_finite_by_table(),
        }
    }

    /// [`Instance::results_finite`] through the variable table.
    #[inline(always)]
    fn results_finite_by_table(&self) -> bool {
        let model = &self.current.model;
        let mut probe = 0.0;
        for output in self.outputs.iter() {
            probe += (output.get)(model) * 0.0;
        }
        for value in model.hidden_states() {
            probe += value * 0.0;
        }
        probe == 0.0
    }

    /// The first Real output or hidden state that is not finite, with its value.
    #[cold]
    #[inline(never)]
    fn first_non_finite_result(&self) -> (&'static str, f64) {
        let model = &self.current.model;
        let outputs = self
            .outputs
            .iter()
            .map(|output| (output.name, (output.get)(model)));
        let hidden = M::HIDDEN_STATES.iter().copied().zip(model.hidden_states());
        outputs
            .chain(hidden)
            .find(|(_, value)| !value.is_finite())
            .unwrap_or(("(unnamed hidden state)", f64::NAN))
    }

    /// A step whose result is not finite: undone, the instance where it was before it.
    #[cold]
    #[inline(never)]
    fn refuse_step(&mut self, end: f64) -> FmiError {
        let (name, value) = self.first_non_finite_result();
        self.current.model.undo_step(&self.before_step);
        FmiError::StepNotFinite {
            name,
            value,
            time: self.current.time,
            end,
        }
    }

    /// A read that would hand out a non-finite value: the caller's array is filled with
    /// NaN, so that nothing in it can pass for a result, and the first one is named.
    #[cold]
    #[inline(never)]
    fn refuse_read(&self, vr: &[ValueReference], value: &mut [f64]) -> FmiError {
        let error = match vr.iter().zip(value.iter()).find(|(_, v)| !v.is_finite()) {
            Some((&r, &v)) => FmiError::NonFinite {
                what: "variable",
                name: self.variable(r).map_or("?", |row| row.name),
                value: v,
            },
            None => FmiError::NonFinite {
                what: "variable",
                name: "?",
                value: f64::NAN,
            },
        };
        value.fill(f64::NAN);
        error
    }

    /// The row of `vr`. Inlined: every get and set looks up each of its references here.
    #[inline]
    fn variable(&self, vr: ValueReference) -> Result<&'static Variable<M>, FmiError> {
        // Tables number their variables in row order, so row `vr` is tried first; value
        // references are unique (checked in `new`), so a match there is the variable.
        let variables = M::variables();
        match usize::try_from(vr).ok().and_then(|row| variables.get(row)) {
            Some(variable) if variable.value_reference == vr => Ok(variable),
            _ => self.search(vr),
        }
    }

    /// The row of a `vr` that is not at row `vr`, by binary search, or its refusal.
    #[inline(never)]
    fn search(&self, vr: ValueReference) -> Result<&'static Variable<M>, FmiError> {
        Ok(&M::variables()[self.search_row(vr)?])
    }

    /// The row number of `vr` by binary search, or its refusal.
    fn search_row(&self, vr: ValueReference) -> Result<usize, FmiError> {
        match self.index.binary_search_by_key(&vr, |&(v, _)| v) {
            Ok(at) => Ok(self.index[at].1),
            Err(_) => Err(unknown(vr)),
        }
    }

    /// The `T` cell of `vr`, found as [`Instance::variable`] finds its row.
    #[inline]
    fn cell<T: Value<M>>(&self, vr: ValueReference) -> Result<&Cell<M, T>, FmiError> {
        let cells = T::cells(&self.cells);
        match usize::try_from(vr).ok().and_then(|row| cells.get(row)) {
            Some(cell) if cell.value_reference == vr => Ok(cell),
            _ => self.search_cell(vr),
        }
    }

    #[inline(never)]
    fn search_cell<T: Value<M>>(&self, vr: ValueReference) -> Result<&Cell<M, T>, FmiError> {
        Ok(&T::cells(&self.cells)[self.search_row(vr)?])
    }

    #[inline]
    fn read<T: Value<M>>(&self, vr: ValueReference) -> Result<T, FmiError> {
        match self.cell::<T>(vr)?.get {
            Some(get) => Ok(get(&self.current.model)),
            None => Err(self.wrong_type::<T>(vr)),
        }
    }

    #[cold]
    #[inline(never)]
    fn wrong_type<T: Value<M>>(&self, vr: ValueReference) -> FmiError {
        match self.variable(vr) {
            Ok(variable) => wrong_type::<M, T>(variable),
            Err(error) => error,
        }
    }

    /// The setter of `vr`, if it may be set now. The checks are one test of the cell on
    /// the way in; why a refused variable is refused is worked out only then, out of line.
    #[inline]
    fn writer<T: Value<M>>(&self, vr: ValueReference) -> Result<Setter<M, T>, FmiError> {
        let cell = self.cell::<T>(vr)?;
        match cell.set {
            Some(set) if cell.settable & Settable::now(self.current.state) != 0 => Ok(set),
            _ => Err(self.refusal::<T>(vr)),
        }
    }

    #[cold]
    #[inline(never)]
    fn refusal<T: Value<M>>(&self, vr: ValueReference) -> FmiError {
        match self.variable(vr) {
            Ok(variable) => refusal::<M, T>(variable, self.current.state),
            Err(error) => error,
        }
    }

    /// Checks every value reference before the first value is written, so a bad reference
    /// changes nothing; a value the model refuses stops the call there. `value[i]` is
    /// written as `convert(value[i])`.
    #[inline(always)]
    fn write<S: Copy, T: Value<M>>(
        &mut self,
        vr: &[ValueReference],
        value: &[S],
        convert: impl Fn(S) -> T,
    ) -> Result<(), FmiError> {
        // One value, as most of a master's per-step calls set: nothing to check ahead.
        if let ([r], [v]) = (vr, value) {
            let set = self.writer::<T>(*r)?;
            return Ok(set(&mut self.current.model, convert(*v))?);
        }
        // Two, as a controller's measured inputs: both setters kept in registers, so the
        // values are written without looking the references up again.
        if let ([r0, r1], [v0, v1]) = (vr, value) {
            let (set0, set1) = (self.writer::<T>(*r0)?, self.writer::<T>(*r1)?);
            set0(&mut self.current.model, convert(*v0))?;
            return Ok(set1(&mut self.current.model, convert(*v1))?);
        }
        for &r in vr {
            self.writer::<T>(r)?;
        }
        // A setter changes the model only, not the state the checks depend on, so the
        // lookups below succeed as they did above; looking up again is a few instructions.
        for (&r, &v) in vr.iter().zip(value) {
            let set = self.writer::<T>(r)?;
            set(&mut self.current.model, convert(v))?;
        }
        Ok(())
    }

    /// Lets the model compute its outputs once for a read of `vr`; nothing to read, no work.
    fn update_outputs(&mut self, vr: &[ValueReference]) {
        if !vr.is_empty() {
            self.current.model.update_outputs();
        }
    }

    /// The tag of this build's instance data, taken from the pristine data that every
    /// instance of the build has alike.
    fn build_tag(&self) -> Result<BuildTag, FmiError> {
        Ok(BuildTag::of(&self.pristine)?)
    }

    fn fail(&mut self, error: ModelError) -> FmiError {
        self.current.state = State::Error;
        FmiError::Model(error)
    }
}

/// What [`crate::fmi::exchange`] needs of an instance beyond [`Component`].
impl<M: Model> Instance<M> {
    /// Snapshots of this instance carry `key` instead of the GUID, so that states of
    /// another interface of the same model are refused.
    pub(crate) fn with_snapshot_key(mut self, key: String) -> Self {
        self.guid = key;
        self
    }

    pub(crate) fn set_state(&mut self, state: State) {
        self.current.state = state;
    }

    pub(crate) fn set_time(&mut self, t: f64) {
        self.current.time = t;
    }

    /// The start time (`fmi2SetupExperiment`'s, or `fmi3EnterInitializationMode`'s).
    pub(crate) fn start_time(&self) -> f64 {
        self.current.start_time
    }

    /// Writes `value` through the Boolean setters, each byte non-zero as true (FMI 3.0's
    /// `fmi3Boolean` is one byte), with the checks of [`Component::set_boolean`].
    pub(crate) fn set_boolean_bytes(
        &mut self,
        vr: &[ValueReference],
        value: &[u8],
    ) -> Result<(), FmiError> {
        self.write(vr, value, |b| b != 0)
    }

    /// Reads Booleans as bytes (1 true, 0 false).
    pub(crate) fn get_boolean_bytes(
        &mut self,
        vr: &[ValueReference],
        value: &mut [u8],
    ) -> Result<(), FmiError> {
        self.update_outputs(vr);
        for (&r, out) in vr.iter().zip(value) {
            *out = u8::from(self.read::<bool>(r)?);
        }
        Ok(())
    }

    pub(crate) fn model(&self) -> &M {
        &self.current.model
    }

    pub(crate) fn model_mut(&mut self) -> &mut M {
        &mut self.current.model
    }

    /// The Error state for a refusal of the model.
    pub(crate) fn model_failed(&mut self, error: ModelError) -> FmiError {
        self.fail(error)
    }

    /// The table row of `vr`.
    pub(crate) fn row(&self, vr: ValueReference) -> Result<&'static Variable<M>, FmiError> {
        self.variable(vr)
    }
}

impl<M: Model> Lifecycle for Instance<M> {
    #[inline(always)]
    fn state(&self) -> State {
        self.current.state
    }

    fn force_state(&mut self, state: State) {
        self.current.state = state;
    }
}

impl<M: Model> Component for Instance<M> {
    fn time(&self) -> f64 {
        self.current.time
    }

    fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<(), FmiError> {
        let invalid = |argument, value, rule| FmiError::InvalidArgument {
            argument,
            value,
            rule,
        };
        if let Some(tol) = tolerance.filter(|tol| !(tol.is_finite() && *tol > 0.0)) {
            return Err(invalid("tolerance", tol, "a positive finite number"));
        }
        if !start_time.is_finite() {
            return Err(invalid("startTime", start_time, "finite"));
        }
        if let Some(stop) = stop_time.filter(|stop| !(stop.is_finite() && *stop >= start_time)) {
            return Err(invalid("stopTime", stop, "finite and >= startTime"));
        }
        let data = &mut self.current;
        data.tolerance = tolerance;
        data.start_time = start_time;
        data.stop_time = stop_time;
        data.time = start_time;
        data.model.start_at(start_time);
        Ok(())
    }

    fn enter_initialization_mode(&mut self) -> Result<(), FmiError> {
        self.current.state = State::InitializationMode;
        Ok(())
    }

    /// The parameters are checked together by the model; then every Real output must be
    /// finite, so that an importer learns of parameters that overflow at set-up.
    fn exit_initialization_mode(&mut self) -> Result<(), FmiError> {
        let data = &mut self.current;
        if let Err(e) = data.model.initialize(data.start_time, data.tolerance) {
            return Err(self.fail(e));
        }
        if !self.results_finite() {
            let (name, value) = self.first_non_finite_result();
            self.current.state = State::Error;
            return Err(FmiError::NonFinite {
                what: "at the end of initialization, output",
                name,
                value,
            });
        }
        self.current.state = State::StepComplete;
        Ok(())
    }

    fn terminate(&mut self) -> Result<(), FmiError> {
        if self.current.state == State::StepComplete {
            self.current.state = State::Terminated;
        }
        Ok(())
    }

    fn reset(&mut self) -> Result<(), FmiError> {
        self.current.clone_from(&self.pristine);
        Ok(())
    }

    /// Every value is tested for finiteness once: a multiply-add per value, one test per call.
    #[inline(always)]
    fn get_real(&mut self, vr: &[ValueReference], value: &mut [f64]) -> Result<(), FmiError> {
        self.update_outputs(vr);
        let mut probe = 0.0;
        for (&r, out) in vr.iter().zip(value.iter_mut()) {
            let v = self.read(r)?;
            probe += v * 0.0;
            *out = v;
        }
        if probe == 0.0 {
            Ok(())
        } else {
            Err(self.refuse_read(vr, value))
        }
    }

    fn get_integer(&mut self, vr: &[ValueReference], value: &mut [i32]) -> Result<(), FmiError> {
        self.update_outputs(vr);
        for (&r, out) in vr.iter().zip(value) {
            *out = self.read(r)?;
        }
        Ok(())
    }

    fn get_boolean(
        &mut self,
        vr: &[ValueReference],
        value: &mut [fmi2Boolean],
    ) -> Result<(), FmiError> {
        self.update_outputs(vr);
        for (&r, out) in vr.iter().zip(value) {
            *out = if self.read(r)? { fmi2True } else { fmi2False };
        }
        Ok(())
    }

    #[inline(always)]
    fn set_real(&mut self, vr: &[ValueReference], value: &[f64]) -> Result<(), FmiError> {
        self.write(vr, value, |v| v)
    }

    fn set_integer(&mut self, vr: &[ValueReference], value: &[i32]) -> Result<(), FmiError> {
        self.write(vr, value, |v| v)
    }

    fn set_boolean(
        &mut self,
        vr: &[ValueReference],
        value: &[fmi2Boolean],
    ) -> Result<(), FmiError> {
        // C code commonly passes any non-zero int as true.
        self.write(vr, value, |b| b != fmi2False)
    }

    fn string_access(&self, vr: &[ValueReference]) -> Result<(), FmiError> {
        match vr.first() {
            None => Ok(()),
            Some(&r) => {
                let variable = self.variable(r)?;
                Err(FmiError::WrongType {
                    vr: r,
                    name: variable.name,
                    expected: "String",
                    actual: variable.type_name(),
                })
            }
        }
    }

    #[inline(always)]
    fn do_step(&mut self, t: f64, h: f64) -> Result<(), FmiError> {
        self.do_step_with(t, h, M::do_step)
    }

    fn snapshot(&self) -> Snapshot {
        Snapshot::new(&self.guid, self.current.clone())
    }

    fn restore(&mut self, snapshot: &Snapshot) -> Result<(), FmiError> {
        let data = snapshot.data::<InstanceData<M>>(&self.guid)?;
        self.current.clone_from(data);
        Ok(())
    }

    fn serialize(&self, snapshot: &Snapshot) -> Result<Vec<u8>, FmiError> {
        let data = snapshot.data::<InstanceData<M>>(&self.guid)?;
        snapshot::check_finite(data)?;
        Ok(snapshot::encode(&self.guid, self.build_tag()?, data)?)
    }

    fn deserialize(&self, bytes: &[u8]) -> Result<Snapshot, FmiError> {
        let data: InstanceData<M> = snapshot::decode(&self.guid, self.build_tag()?, bytes)?;
        // Only decoded data needs this: a snapshot made by `snapshot()` held valid values.
        data.model
            .validate_restored()
            .map_err(SnapshotError::Refused)?;
        // What the model does not check itself: no number anywhere in it is non-finite.
        snapshot::check_finite(&data)?;
        Ok(Snapshot::new(&self.guid, data))
    }
}

impl<M: Model> Instance<M> {
    /// `fmi2DoStep`'s checks, undo and finiteness boundary around `step` (the model's
    /// [`Model::do_step`], or in an FMI 3.0 clocked instance its `hold`).
    #[inline(always)]
    pub(crate) fn do_step_with(
        &mut self,
        t: f64,
        h: f64,
        step: impl FnOnce(&mut M, f64, f64) -> Result<(), ModelError>,
    ) -> Result<(), FmiError> {
        // Positive and finite; NaN fails both comparisons. (Written so, it is two
        // comparisons; `h.is_finite() && h > 0.0` compiles to an integer test of the
        // float's class three times as long.)
        if !(h > 0.0 && h <= f64::MAX) {
            return Err(FmiError::InvalidStep { h });
        }
        let data = &mut self.current;
        let slack = TIME_TOLERANCE * data.time.abs().max(1.0);
        // One comparison that a NaN or infinite `t` fails too (the difference is NaN or
        // infinite then), instead of a separate test of the float's class.
        let on_time = (t - data.time).abs() <= slack;
        if !on_time {
            return Err(FmiError::TimeMismatch {
                expected: data.time,
                got: t,
            });
        }
        // The master's time plus h, so that the two clocks never drift apart.
        let end = t + h;
        if let Some(stop) = data.stop_time {
            if end > stop + TIME_TOLERANCE * stop.abs().max(1.0) {
                return Err(FmiError::PastStopTime { end, stop });
            }
        }
        data.model.save_step(&mut self.before_step);
        match step(&mut self.current.model, t, h) {
            Ok(()) if self.results_finite() => {
                self.current.time = end;
                Ok(())
            }
            Ok(()) => Err(self.refuse_step(end)),
            Err(e) => {
                self.current.model.undo_step(&self.before_step);
                Err(self.fail(e))
            }
        }
    }
}

/// A Rust value type of one [`Access`] variant.
trait Value<M>: Copy {
    const TYPE_NAME: &'static str;
    /// The cells of this type.
    fn cells(cells: &Cells<M>) -> &[Cell<M, Self>];
    fn getter(access: &Access<M>) -> Option<fn(&M) -> Self>;
    /// `None`: another type; `Some(None)`: this type, read-only.
    fn setter(access: &Access<M>) -> Option<Option<Setter<M, Self>>>;
}

impl<M> Value<M> for f64 {
    fn cells(cells: &Cells<M>) -> &[Cell<M, Self>] {
        &cells.real
    }
    const TYPE_NAME: &'static str = "Real";
    fn getter(access: &Access<M>) -> Option<fn(&M) -> Self> {
        match access {
            Access::Real { get, .. } => Some(*get),
            _ => None,
        }
    }
    fn setter(access: &Access<M>) -> Option<Option<Setter<M, Self>>> {
        match access {
            Access::Real { set, .. } => Some(*set),
            _ => None,
        }
    }
}

impl<M> Value<M> for i32 {
    fn cells(cells: &Cells<M>) -> &[Cell<M, Self>] {
        &cells.integer
    }
    const TYPE_NAME: &'static str = "Integer";
    fn getter(access: &Access<M>) -> Option<fn(&M) -> Self> {
        match access {
            Access::Integer { get, .. } => Some(*get),
            _ => None,
        }
    }
    fn setter(access: &Access<M>) -> Option<Option<Setter<M, Self>>> {
        match access {
            Access::Integer { set, .. } => Some(*set),
            _ => None,
        }
    }
}

impl<M> Value<M> for bool {
    fn cells(cells: &Cells<M>) -> &[Cell<M, Self>] {
        &cells.boolean
    }
    const TYPE_NAME: &'static str = "Boolean";
    fn getter(access: &Access<M>) -> Option<fn(&M) -> Self> {
        match access {
            Access::Boolean { get, .. } => Some(*get),
            _ => None,
        }
    }
    fn setter(access: &Access<M>) -> Option<Option<Setter<M, Self>>> {
        match access {
            Access::Boolean { set, .. } => Some(*set),
            _ => None,
        }
    }
}

/// A Real output, as the check after a step reads it.
struct Output<M> {
    name: &'static str,
    get: fn(&M) -> f64,
}

/// One row of the variable table as a get or set of values of type `T` needs it: its
/// reference, its accessors if it is a `T` variable, and in which states it may be set, so
/// that the hot path makes one test where the table would take several.
struct Cell<M, T> {
    value_reference: ValueReference,
    get: Option<fn(&M) -> T>,
    set: Option<Setter<M, T>>,
    /// [`Settable`] bits; 0 if the row is not a settable `T`.
    settable: u8,
}

/// When a variable may be set, as bits of [`Cell::settable`], from [`settable`].
struct Settable;

impl Settable {
    /// In every state that allows set calls.
    const ALWAYS: u8 = 1;
    /// Until initialization ends.
    const EARLY: u8 = 2;

    /// The bits a variable settable in `state` has one of.
    #[inline(always)]
    fn now(state: State) -> u8 {
        if early(state) {
            Self::EARLY
        } else {
            Self::ALWAYS
        }
    }

    fn of<M>(variable: &Variable<M>) -> u8 {
        let mut bits = 0;
        if settable(variable, State::StepComplete) {
            bits |= Self::ALWAYS | Self::EARLY;
        } else if settable(variable, State::Instantiated) {
            bits |= Self::EARLY;
        }
        bits
    }
}

/// The cells of every type, row for row as `M::variables()`.
struct Cells<M> {
    real: Box<[Cell<M, f64>]>,
    integer: Box<[Cell<M, i32>]>,
    boolean: Box<[Cell<M, bool>]>,
}

impl<M: Model> Cells<M> {
    fn new() -> Self {
        Self {
            real: Self::of_type(),
            integer: Self::of_type(),
            boolean: Self::of_type(),
        }
    }

    fn of_type<T: Value<M>>() -> Box<[Cell<M, T>]> {
        M::variables()
            .iter()
            .map(|variable| {
                let set = T::setter(&variable.access).flatten();
                Cell {
                    value_reference: variable.value_reference,
                    get: T::getter(&variable.access),
                    set,
                    settable: if set.is_some() {
                        Settable::of(variable)
                    } else {
                        0
                    },
                }
            })
            .collect()
    }
}

#[cold]
#[inline(never)]
fn wrong_type<M, T: Value<M>>(variable: &Variable<M>) -> FmiError {
    FmiError::WrongType {
        vr: variable.value_reference,
        name: variable.name,
        expected: T::TYPE_NAME,
        actual: variable.type_name(),
    }
}

#[cold]
#[inline(never)]
fn unknown(vr: ValueReference) -> FmiError {
    FmiError::UnknownValueReference { vr }
}

/// Whether a variable with a setter may be set in `state`: inputs and parameters, fixed
/// parameters only until initialization ends.
#[inline]
fn settable<M>(variable: &Variable<M>, state: State) -> bool {
    match variable.causality {
        Causality::Input => true,
        Causality::Parameter => variable.variability != Variability::Fixed || early(state),
        Causality::Output | Causality::Local => false,
    }
}

/// Whether initialization has not ended yet in `state` (FMI 3.0's Configuration Mode comes
/// before it too).
#[inline(always)]
fn early(state: State) -> bool {
    matches!(
        state,
        State::Instantiated | State::InitializationMode | State::ConfigurationMode
    )
}

/// Why `variable` may not be set as a `T` in `state`, in the order the checks are reported:
/// type, causality, fixed after initialization, read-only.
#[cold]
#[inline(never)]
fn refusal<M, T: Value<M>>(variable: &Variable<M>, state: State) -> FmiError {
    let Some(setter) = T::setter(&variable.access) else {
        return wrong_type::<M, T>(variable);
    };
    let why = match variable.causality {
        Causality::Output | Causality::Local => NotSettable::Causality(variable.causality),
        _ if !settable(variable, state) => NotSettable::FixedAfterInitialization,
        _ => {
            debug_assert!(
                setter.is_none(),
                "a settable variable with a setter is refused"
            );
            NotSettable::ReadOnly
        }
    };
    FmiError::NotSettable {
        name: variable.name,
        why,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::adaptive::AdaptiveFmu;

    fn vr(name: &str) -> ValueReference {
        AdaptiveFmu::variables()
            .iter()
            .find(|v| v.name == name)
            .map(|v| v.value_reference)
            .expect("a variable of the table")
    }

    fn inputs(instance: &mut Instance<AdaptiveFmu>) -> [f64; 3] {
        let mut out = [0.0; 3];
        instance
            .get_real(&[vr("x"), vr("v"), vr("xd")], &mut out)
            .expect("inputs read");
        out
    }

    /// A set of one, two or more values with one bad reference among them writes none.
    #[test]
    fn a_refused_reference_in_a_set_of_any_length_writes_nothing() {
        let mut instance = Instance::<AdaptiveFmu>::new().expect("an instance");
        let before = inputs(&mut instance);
        let (x, v, xd, u) = (vr("x"), vr("v"), vr("xd"), vr("u"));
        let calls: [&[ValueReference]; 6] = [
            &[9999],
            &[x, 9999],
            &[x, u],
            &[u, v],
            &[x, v, 9999],
            &[x, xd, u],
        ];
        for refs in calls {
            let values = vec![0.5; refs.len()];
            assert!(
                instance.set_real(refs, &values).is_err(),
                "{refs:?} refused"
            );
            assert_eq!(inputs(&mut instance), before, "{refs:?} wrote nothing");
        }
        instance
            .set_real(&[x, v], &[0.25, -0.5])
            .expect("two inputs set");
        instance
            .set_real(&[x, v, xd], &[1.0, 2.0, 3.0])
            .expect("three inputs set");
        assert_eq!(inputs(&mut instance), [1.0, 2.0, 3.0]);
    }

    /// A communication point that is NaN, infinite or off the instance's time is refused
    /// and leaves the time as it was.
    #[test]
    fn a_step_from_a_point_off_the_instance_time_is_refused() {
        let mut instance = Instance::<AdaptiveFmu>::new().expect("an instance");
        instance.enter_initialization_mode().expect("init");
        instance.exit_initialization_mode().expect("initialized");
        instance.do_step(0.0, 1e-3).expect("a step");
        for t in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 2e-3, 0.0] {
            assert!(
                matches!(
                    instance.do_step(t, 1e-3),
                    Err(FmiError::TimeMismatch { .. })
                ),
                "t = {t}"
            );
            assert_eq!(instance.time(), 1e-3, "t = {t}");
        }
        instance
            .do_step(1e-3 + 1e-13, 1e-3)
            .expect("within the tolerance");
    }

    /// The adaptive model's own answer to "are the results finite" is the table's, for
    /// steps that overflow in every output and for those that do not.
    #[test]
    fn the_adaptive_model_tells_finite_results_as_the_table_does() {
        let mut overflowed = 0;
        for gain in [1.0, 1e30, 1e49] {
            for x in [0.5, 1e100, 1e154, 1e200, 1e300, -1e308] {
                let mut instance = Instance::<AdaptiveFmu>::new().expect("an instance");
                instance.enter_initialization_mode().expect("init");
                for name in ["gamma", "k_sigma", "k_m"] {
                    instance.set_real(&[vr(name)], &[gain]).expect("a gain");
                }
                instance.exit_initialization_mode().expect("initialized");
                instance
                    .set_real(&[vr("x"), vr("v")], &[x, x])
                    .expect("inputs");
                let end = instance.time() + 1e-3;
                instance
                    .current
                    .model
                    .do_step(instance.time(), 1e-3)
                    .expect("a step");
                instance.current.time = end;
                let table = instance.results_finite_by_table();
                assert_eq!(
                    instance.current.model.results_finite(),
                    Some(table),
                    "gain {gain}, x = {x}"
                );
                overflowed += usize::from(!table);
            }
        }
        assert!(
            overflowed > 0 && overflowed < 18,
            "both cases seen: {overflowed}"
        );
    }

    /// The loop FMU's own answer is the table's too (outputs and the PID's integral), with
    /// either law, after a step, on an external reference near and far enough to overflow
    /// the law (the plant's integrator refuses a step long before its state overflows).
    #[test]
    fn the_loop_model_tells_finite_results_as_the_table_does() {
        use crate::models::servo_loop::LoopFmu;
        let vr = |name: &str| {
            LoopFmu::variables()
                .iter()
                .find(|v| v.name == name)
                .map(|v| v.value_reference)
                .expect("a variable of the loop's table")
        };
        let mut overflowed = 0;
        for law in [0, 1] {
            for xd in [0.1, 1e300, 1e308, -1e308] {
                let mut instance = Instance::<LoopFmu>::new().expect("an instance");
                instance
                    .set_integer(&[vr("controller")], &[law])
                    .expect("a law");
                instance
                    .set_boolean(&[vr("external_reference")], &[fmi2True])
                    .expect("an external reference");
                instance.enter_initialization_mode().expect("init");
                instance.exit_initialization_mode().expect("initialized");
                let end = instance.time() + 1e-3;
                instance
                    .current
                    .model
                    .do_step(instance.time(), 1e-3)
                    .expect("a step");
                instance.current.time = end;
                instance.set_real(&[vr("xd")], &[xd]).expect("x_d");
                let table = instance.results_finite_by_table();
                assert_eq!(
                    instance.current.model.results_finite(),
                    Some(table),
                    "law {law}, x_d {xd}"
                );
                overflowed += usize::from(!table);
            }
        }
        assert!(
            overflowed > 0 && overflowed < 8,
            "both cases seen: {overflowed}"
        );
    }

    /// A fixed parameter may be set before initialization ends, not after.
    #[test]
    fn a_fixed_parameter_is_refused_after_initialization_whatever_the_call_length() {
        let fixed = AdaptiveFmu::variables()
            .iter()
            .find(|v| {
                v.variability == Variability::Fixed && matches!(v.access, Access::Real { .. })
            })
            .expect("a fixed Real parameter");
        let mut instance = Instance::<AdaptiveFmu>::new().expect("an instance");
        let mut start = [0.0];
        instance
            .get_real(&[fixed.value_reference], &mut start)
            .expect("read");
        instance
            .set_real(&[fixed.value_reference], &start)
            .expect("settable before initialization");
        instance.enter_initialization_mode().expect("init");
        instance.exit_initialization_mode().expect("initialized");
        for refs in [
            vec![fixed.value_reference],
            vec![vr("x"), fixed.value_reference],
            vec![vr("x"), vr("v"), fixed.value_reference],
        ] {
            let error = instance
                .set_real(&refs, &vec![start[0]; refs.len()])
                .expect_err("fixed after initialization");
            assert!(
                matches!(
                    error,
                    FmiError::NotSettable {
                        why: NotSettable::FixedAfterInitialization,
                        ..
                    }
                ),
                "{error:?}"
            );
        }
        let mut integer = [0];
        assert!(matches!(
            instance.get_integer(&[vr("x")], &mut integer),
            Err(FmiError::WrongType { .. })
        ));
    }
}

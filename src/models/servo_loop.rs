//! `HddServoLoop`: the paper's closed loop (SPEC §5, §7), plant, sampler and controller, as one
//! co-simulation FMU over [`SampledLoop`], the native loop of [`crate::closed_loop`].
//!
//! Its parameters are those of the three FMUs it is made of, taken from their variable tables
//! as they are (a parameter both controllers have, e.g. `u_max`, is one row that sets both),
//! with `controller` (which law closes the loop) and `sample_period`. `fmi2DoStep(t, h)`
//! advances the loop by `h / sample_period` whole sampling periods with the inputs `d_ext`, `xd`,
//! `vd`, `ad` held, sampling at the absolute instants `t_0 + k·T_s`; a step that is no whole
//! number of periods is refused. The outputs are the loop's signals at the FMU's current time.

use super::adaptive::AdaptiveFmu;
use super::pid::PidFmu;
use super::plant::PlantFmu;
use super::table::{input, integer_parameter, output, parameter, set_checked};
use crate::closed_loop::{ControllerConfig, LoopConfig, LoopInputs, LoopSignals, SampledLoop};
use crate::fmi::description::STEP_SIZE;
use crate::fmi::model::{
    Access, Causality, Model, ModelError, Setter, ValueReference, Variability, Variable,
};
use crate::params::{check, whole_periods, ParameterError, Rule};
use crate::reference::ReferenceSample;
use serde::{Deserialize, Serialize};
use std::sync::LazyLock;

/// The most sampling periods one `fmi2DoStep` runs (1000 s at the default 1e-4 s, about 2 s
/// of computing): a longer step is refused rather than left to the loop's time budget.
const MAX_PERIODS_PER_STEP: u64 = 10_000_000;

/// Which law closes the loop; the parameter `controller` as an Integer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
enum Law {
    Adaptive = 0,
    Pid = 1,
}

/// What the loop is built from: the three parts' parameters as set, the law, the period, and
/// the start time and inputs.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Settings {
    plant: PlantFmu,
    adaptive: AdaptiveFmu,
    pid: PidFmu,
    law: Law,
    period: f64,
    start: f64,
    inputs: LoopInputs,
}

impl Settings {
    fn config(&self) -> LoopConfig {
        let (plant, initial_state) = self.plant.settings();
        let (adaptive, adaptive_reference, initial_estimates) = self.adaptive.settings();
        let (pid, pid_reference) = self.pid.settings();
        let (controller, reference) = match self.law {
            Law::Adaptive => (ControllerConfig::Adaptive(adaptive), adaptive_reference),
            Law::Pid => (ControllerConfig::Pid(pid), pid_reference),
        };
        LoopConfig {
            plant,
            initial_state,
            reference,
            initial_estimates,
            step: self.period,
            ..LoopConfig::paper(controller)
        }
    }

    fn build(&self) -> Result<SampledLoop, ParameterError> {
        let mut running = SampledLoop::new(&self.config(), self.start)?;
        running.set_inputs(self.inputs);
        Ok(running)
    }
}

/// The loop FMU: its settings and the loop they make.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LoopFmu {
    settings: Settings,
    /// Rebuilt whenever the settings make a valid loop, so that outputs before initialization
    /// show the loop as configured (a combination refused only at initialization, such as
    /// `fc > fs` while setting them one by one, keeps the last valid one until then).
    running: SampledLoop,
}

impl LoopFmu {
    /// Applies a change to the settings only if every part accepts it.
    fn set(
        &mut self,
        change: impl FnOnce(&mut Settings) -> Result<(), ModelError>,
    ) -> Result<(), ModelError> {
        let mut next = self.settings.clone();
        change(&mut next)?;
        if let Ok(running) = next.build() {
            self.running = running;
        }
        self.settings = next;
        Ok(())
    }

    fn set_input(
        &mut self,
        slot: fn(&mut LoopInputs) -> &mut f64,
        name: &'static str,
        value: f64,
    ) -> Result<(), ModelError> {
        set_checked(slot(&mut self.settings.inputs), name, value, Rule::Finite)?;
        self.running.set_inputs(self.settings.inputs);
        Ok(())
    }

    fn set_law(&mut self, value: i32) -> Result<(), ModelError> {
        let law = match value {
            0 => Law::Adaptive,
            1 => Law::Pid,
            _ => {
                return Err(ParameterError {
                    name: "controller",
                    value: f64::from(value),
                    rule: Rule::Within(0.0, 1.0),
                }
                .into())
            }
        };
        self.set(|s| {
            s.law = law;
            Ok(())
        })
    }

    fn signals(&self) -> LoopSignals {
        self.running.signals()
    }

    /// A forwarded parameter's value, from the first part that has it.
    fn forwarded<T: Value>(&self, slot: usize) -> T {
        TABLE.forwarded[slot][0]
            .and_then(|target| target.read(&self.settings))
            .unwrap_or_default()
    }

    /// Sets a forwarded parameter on every part that has it, or on none.
    fn set_forwarded<T: Value>(&mut self, slot: usize, value: T) -> Result<(), ModelError> {
        self.set(|s| {
            TABLE.forwarded[slot]
                .iter()
                .flatten()
                .try_for_each(|target| target.write(s, value))
        })
    }
}

// --- the variable table -----------------------------------------------------------------------

const D_EXT: ValueReference = 0;
const XD: ValueReference = 1;
const VD: ValueReference = 2;
const AD: ValueReference = 3;

/// The loop's own rows; the parts' parameters follow them, numbered on from here.
fn own_rows() -> Vec<Variable<LoopFmu>> {
    fn reference(s: &mut LoopInputs) -> &mut ReferenceSample {
        &mut s.reference
    }
    vec![
        input(
            "d_ext",
            D_EXT,
            Some("N"),
            "External disturbance force added to d(t) (eq. 1), held over each sampling period",
            |s| s.settings.inputs.d_ext,
            |s, v| s.set_input(|i| &mut i.d_ext, "d_ext", v),
        ),
        input(
            "xd",
            XD,
            Some("m"),
            "Desired position xd, used when external_reference = true (eq. 8); sampled at each sampling instant",
            |s| s.settings.inputs.reference.position,
            |s, v| s.set_input(|i| &mut reference(i).position, "xd", v),
        ),
        input(
            "vd",
            VD,
            Some("m/s"),
            "Desired velocity dxd/dt, used when external_reference = true (eq. 8, 9)",
            |s| s.settings.inputs.reference.velocity,
            |s, v| s.set_input(|i| &mut reference(i).velocity, "vd", v),
        ),
        input(
            "ad",
            AD,
            Some("m/s2"),
            "Desired acceleration d2xd/dt2, used when external_reference = true (eq. 10)",
            |s| s.settings.inputs.reference.acceleration,
            |s, v| s.set_input(|i| &mut reference(i).acceleration, "ad", v),
        ),
        output(
            "x",
            4,
            Some("m"),
            "Actuator position x (eq. 1) at the current time",
            |s| s.signals().sample.x,
            &[],
        ),
        output(
            "v",
            5,
            Some("m/s"),
            "Actuator velocity dx/dt (eq. 1) at the current time",
            |s| s.signals().velocity,
            &[],
        ),
        output(
            "friction",
            6,
            Some("N"),
            "LuGre friction force h = sigma0*z + sigma1*dz/dt + sigma2*dx/dt (eq. 3) at the current time",
            |s| s.signals().friction,
            &[],
        ),
        output(
            "z",
            7,
            Some("m"),
            "Average bristle deflection z of the LuGre model (eq. 4) at the current time",
            |s| s.signals().sample.z,
            &[],
        ),
        output(
            "u",
            8,
            Some("N"),
            "Control force u of the law at the current time on the state there (eq. 15 or the PID): the u held over the sampling period that starts there",
            |s| s.signals().sample.u,
            &[XD, VD, AD],
        ),
        output(
            "e",
            9,
            Some("m"),
            "Tracking error e = x - xd (eq. 8) at the current time",
            |s| s.signals().sample.e,
            &[XD],
        ),
        output(
            "r",
            10,
            Some("m/s"),
            "Filtered tracking error r = de/dt + lambda*e (eq. 8) at the current time; 0 with the PID",
            |s| s.signals().filtered_error,
            &[XD, VD],
        ),
        output(
            "x_ref",
            11,
            Some("m"),
            "Desired position xd at the current time: ref_amplitude*sin(ref_omega*t), or the input xd",
            |s| s.signals().sample.xd,
            &[XD],
        ),
        output(
            "W_norm",
            12,
            Some("N"),
            "Euclidean norm of the RBF network weights W_hat (eq. 21, paper Fig. 3) at the current time; 0 with the PID",
            |s| s.signals().sample.w_norm,
            &[],
        ),
        output(
            "sigma_hat",
            13,
            Some("N.s/m"),
            "Estimate sigma_hat (eq. 18, paper Fig. 4) at the current time; 0 with the PID",
            |s| s.signals().sample.sigma_hat,
            &[],
        ),
        output(
            "m_hat",
            14,
            Some("kg"),
            "Estimate m_hat (eq. 19, paper Fig. 4) at the current time; 0 with the PID",
            |s| s.signals().sample.m_hat,
            &[],
        ),
        output(
            "phi_hat",
            15,
            Some("N"),
            "Estimate phi_hat (eq. 20, paper Fig. 4) at the current time; 0 with the PID",
            |s| s.signals().sample.phi_hat,
            &[],
        ),
        integer_parameter(
            "controller",
            16,
            "Which law closes the loop: 0 = the adaptive RBFNN law (eq. 15, 18-21, the paper's), 1 = the PID baseline",
            |s| s.settings.law as i32,
            LoopFmu::set_law,
        ),
        parameter(
            "sample_period",
            17,
            Some("s"),
            "Sampling period T_s of the controller: the law is evaluated at t0 + k*T_s and its u held in between; every communication step must be a whole number of periods; must be > 0",
            |s| s.settings.period,
            |s, v| {
                check("sample_period", v, Rule::Positive)?;
                s.set(|s| {
                    s.period = v;
                    Ok(())
                })
            },
        ),
    ]
}

/// A value type of a forwarded parameter, read and written through a part's table row.
trait Value: Copy + Default {
    fn read<M>(access: &Access<M>, model: &M) -> Option<Self>;
    fn write<M>(access: &Access<M>, model: &mut M, value: Self) -> Option<Result<(), ModelError>>;
}

macro_rules! value {
    ($type:ty, $variant:ident) => {
        impl Value for $type {
            fn read<M>(access: &Access<M>, model: &M) -> Option<Self> {
                match access {
                    Access::$variant { get, .. } => Some(get(model)),
                    _ => None,
                }
            }

            fn write<M>(
                access: &Access<M>,
                model: &mut M,
                value: Self,
            ) -> Option<Result<(), ModelError>> {
                match access {
                    Access::$variant { set: Some(set), .. } => Some(set(model, value)),
                    _ => None,
                }
            }
        }
    };
}

value!(f64, Real);
value!(i32, Integer);
value!(bool, Boolean);

/// One part's row that a loop parameter forwards to.
#[derive(Clone, Copy)]
enum Target {
    Plant(&'static Variable<PlantFmu>),
    Adaptive(&'static Variable<AdaptiveFmu>),
    Pid(&'static Variable<PidFmu>),
}

impl Target {
    fn name(&self) -> &'static str {
        self.with(|v| v.name, |v| v.name, |v| v.name)
    }

    fn causality(&self) -> Causality {
        self.with(|v| v.causality, |v| v.causality, |v| v.causality)
    }

    /// `(type, unit)`, which rows of the same name must share.
    fn kind(&self) -> (&'static str, Option<&'static str>) {
        self.with(
            |v| (v.type_name(), v.unit),
            |v| (v.type_name(), v.unit),
            |v| (v.type_name(), v.unit),
        )
    }

    fn with<R>(
        &self,
        plant: impl FnOnce(&'static Variable<PlantFmu>) -> R,
        adaptive: impl FnOnce(&'static Variable<AdaptiveFmu>) -> R,
        pid: impl FnOnce(&'static Variable<PidFmu>) -> R,
    ) -> R {
        match *self {
            Self::Plant(v) => plant(v),
            Self::Adaptive(v) => adaptive(v),
            Self::Pid(v) => pid(v),
        }
    }

    fn read<T: Value>(&self, s: &Settings) -> Option<T> {
        match *self {
            Self::Plant(v) => T::read(&v.access, &s.plant),
            Self::Adaptive(v) => T::read(&v.access, &s.adaptive),
            Self::Pid(v) => T::read(&v.access, &s.pid),
        }
    }

    /// The part's setter; a row of another type (never built, see [`table`]) writes nothing.
    fn write<T: Value>(&self, s: &mut Settings, value: T) -> Result<(), ModelError> {
        let written = match *self {
            Self::Plant(v) => T::write(&v.access, &mut s.plant, value),
            Self::Adaptive(v) => T::write(&v.access, &mut s.adaptive, value),
            Self::Pid(v) => T::write(&v.access, &mut s.pid, value),
        };
        written.unwrap_or(Ok(()))
    }

    /// The loop's row for this parameter, with the accessors of `slot`.
    fn row(&self, value_reference: ValueReference, slot: usize) -> Variable<LoopFmu> {
        let (type_name, unit) = self.kind();
        let access = match type_name {
            "Real" => Access::Real {
                get: REAL.get[slot],
                set: Some(REAL.set[slot]),
            },
            "Integer" => Access::Integer {
                get: INTEGER.get[slot],
                set: Some(INTEGER.set[slot]),
            },
            _ => Access::Boolean {
                get: BOOLEAN.get[slot],
                set: Some(BOOLEAN.set[slot]),
            },
        };
        Variable {
            name: self.name(),
            value_reference,
            description: self.with(|v| v.description, |v| v.description, |v| v.description),
            causality: Causality::Parameter,
            variability: self.with(|v| v.variability, |v| v.variability, |v| v.variability),
            unit,
            access,
            depends_on: &[],
        }
    }
}

/// The parts a loop parameter can be shared by (one row of each part's table at most).
const PARTS: usize = 3;
/// Room for the loop's own rows and the forwarded ones.
const ROWS: usize = 32 + SLOTS;

/// The table lives inline in its static, not on the heap: a library that is unloaded (dlclose)
/// never frees a static, and memory checkers would count a heap table as lost.
struct Table {
    /// The first `len` are the loop's rows; the rest are never shown.
    rows: [Variable<LoopFmu>; ROWS],
    len: usize,
    /// Row `own + i` forwards to the parts' rows `forwarded[i]`.
    forwarded: [[Option<Target>; PARTS]; SLOTS],
}

/// Built once from the parts' tables, never changed.
static TABLE: LazyLock<Table> = LazyLock::new(table);

/// A row no one sees, for the table's unused room.
fn unused_row() -> Variable<LoopFmu> {
    Variable {
        name: "",
        value_reference: ValueReference::MAX,
        description: "",
        causality: Causality::Local,
        variability: Variability::Continuous,
        unit: None,
        access: Access::Real {
            get: |_| 0.0,
            set: None,
        },
        depends_on: &[],
    }
}

/// The loop's rows, then every parameter of the plant, the adaptive controller and the PID in
/// their tables' order; a name a later part shares with an earlier one is one row for both.
fn table() -> Table {
    let mut rows = own_rows();
    let own = rows.len();
    let mut forwarded = [[None; PARTS]; SLOTS];
    let parts = PlantFmu::variables()
        .iter()
        .map(Target::Plant)
        .chain(AdaptiveFmu::variables().iter().map(Target::Adaptive))
        .chain(PidFmu::variables().iter().map(Target::Pid));
    for target in parts.filter(|t| t.causality() == Causality::Parameter) {
        let name = target.name();
        match rows.iter().position(|row| row.name == name) {
            Some(i) if i >= own => {
                let shared = &mut forwarded[i - own];
                // Rows of one name must be one quantity; a clash is a table error, found by
                // the tests that build this table.
                assert_eq!(
                    shared[0].map(|t: Target| t.kind()),
                    Some(target.kind()),
                    "parameter `{name}` has another type or unit in another part"
                );
                let free = shared.iter().position(Option::is_none);
                shared[free.expect("a name at most once per part")] = Some(target);
            }
            Some(_) => panic!("a part's parameter `{name}` clashes with a loop variable"),
            None => {
                let slot = rows.len() - own;
                assert!(
                    slot < SLOTS,
                    "more than {SLOTS} forwarded parameters: add slots"
                );
                rows.push(target.row(rows.len() as ValueReference, slot));
                forwarded[slot][0] = Some(target);
            }
        }
    }
    let len = rows.len();
    let mut rows = rows.into_iter();
    Table {
        rows: std::array::from_fn(|_| rows.next().unwrap_or_else(unused_row)),
        len,
        forwarded,
    }
}

/// The accessors of each forwarded parameter's slot, per type: a row holds plain fn pointers,
/// so each slot has its own, a closure over its number.
struct Slots<T: 'static> {
    get: [fn(&LoopFmu) -> T; SLOTS],
    set: [Setter<LoopFmu, T>; SLOTS],
}

macro_rules! slots {
    ($($slot:literal)*) => {
        /// How many part parameters the loop can forward.
        const SLOTS: usize = [$($slot),*].len();
        static REAL: Slots<f64> = Slots {
            get: [$(|s| s.forwarded($slot)),*],
            set: [$(|s, v| s.set_forwarded($slot, v)),*],
        };
        static INTEGER: Slots<i32> = Slots {
            get: [$(|s| s.forwarded($slot)),*],
            set: [$(|s, v| s.set_forwarded($slot, v)),*],
        };
        static BOOLEAN: Slots<bool> = Slots {
            get: [$(|s| s.forwarded($slot)),*],
            set: [$(|s, v| s.set_forwarded($slot, v)),*],
        };
    };
}

slots!(
    0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20 21 22 23 24 25 26 27 28 29 30 31
    32 33 34 35 36 37 38 39 40 41 42 43 44 45 46 47 48 49 50 51 52 53 54 55 56 57 58 59 60 61 62 63
);

impl Model for LoopFmu {
    const MODEL_IDENTIFIER: &'static str = "HddServoLoop";
    const DESCRIPTION: &'static str =
        "The paper's sampled-data hard-disk-drive servo loop in one FMU: the LuGre VCM plant closed by the adaptive RBFNN controller or the PID";
    /// `u`, `e`, `r` and `x_ref` see time through the internal reference xd = A*sin(omega*t).
    const TIME_DEPENDENT: &'static [ValueReference] = &[8, 9, 10, 11];

    fn variables() -> &'static [Variable<Self>] {
        &TABLE.rows[..TABLE.len]
    }

    fn new() -> Self {
        let settings = Settings {
            plant: PlantFmu::new(),
            adaptive: AdaptiveFmu::new(),
            pid: PidFmu::new(),
            law: Law::Adaptive,
            period: STEP_SIZE,
            start: 0.0,
            inputs: LoopInputs::default(),
        };
        // The parts' start values are the paper's (their own tests check them valid), so
        // this cannot fail for any input an importer gives.
        let running = settings.build().expect("the paper's loop is valid");
        Self { settings, running }
    }

    /// Builds the loop from the settings at `start_time`; refuses what the parts refuse.
    /// The plant runs at its default tolerances, as in the native loop.
    fn initialize(&mut self, start_time: f64, _tolerance: Option<f64>) -> Result<(), ModelError> {
        check("startTime", start_time, Rule::Finite)?;
        self.settings.start = start_time;
        self.running = self.settings.build()?;
        Ok(())
    }

    fn start_at(&mut self, start_time: f64) {
        self.settings.start = start_time;
        if let Ok(running) = self.settings.build() {
            self.running = running;
        }
    }

    /// `h / T_s` sampling periods from the current instant, with the inputs held.
    fn do_step(&mut self, _t: f64, h: f64) -> Result<(), ModelError> {
        check("communicationStepSize", h, Rule::Positive)?;
        let period = self.running.period();
        let refused = |rule| ParameterError {
            name: "communicationStepSize",
            value: h,
            rule,
        };
        let periods = whole_periods(h, period).ok_or(refused(Rule::WholePeriods(period)))?;
        if periods > MAX_PERIODS_PER_STEP {
            let longest = MAX_PERIODS_PER_STEP as f64 * period;
            return Err(refused(Rule::Within(period, longest)).into());
        }
        self.running.advance(periods)?;
        // The law at the new instant, which the outputs show and the next period holds: the
        // step check below and the importer's reads then take it from the slot.
        self.running.evaluate();
        Ok(())
    }

    const HIDDEN_STATES: &'static [&'static str] = &["integral of e"];

    fn hidden_states(&self) -> impl IntoIterator<Item = f64> {
        [self.running.pid_integral()]
    }

    /// Every output is a field of the loop's signals: one `signals()` for all twelve, where
    /// the table would build them once per output.
    #[inline]
    fn results_finite(&self) -> Option<bool> {
        let LoopSignals {
            sample: s,
            velocity,
            friction,
            filtered_error,
        } = self.running.signals();
        let values = [
            s.x,
            s.xd,
            s.e,
            s.u,
            s.w_norm,
            s.sigma_hat,
            s.m_hat,
            s.phi_hat,
            s.z,
            velocity,
            friction,
            filtered_error,
            self.running.pid_integral(),
        ];
        Some(values.iter().fold(0.0, |probe, v| probe + v * 0.0) == 0.0)
    }

    /// Only the running loop's progress: the default copy of the whole model (both
    /// controllers' settings and the loop with its law's slot) cost 15 000 instructions a step.
    #[inline]
    fn save_step(&self, backup: &mut Self) {
        backup.running.copy_progress_from(&self.running);
    }

    #[inline]
    fn undo_step(&mut self, backup: &Self) {
        self.running.copy_progress_from(&backup.running);
    }

    fn update_outputs(&mut self) {
        self.running.evaluate();
    }

    fn validate_restored(&self) -> Result<(), ModelError> {
        let Settings {
            plant,
            adaptive,
            pid,
            period,
            start,
            inputs,
            ..
        } = &self.settings;
        plant.validate_restored()?;
        adaptive.validate_restored()?;
        pid.validate_restored()?;
        check("sample_period", *period, Rule::Positive)?;
        check("startTime", *start, Rule::Finite)?;
        inputs.validate()?;
        self.running.validate()?;
        Ok(())
    }

    fn documentation() -> &'static str {
        DOCUMENTATION
    }
}

const DOCUMENTATION: &str = r#"<h1>HddServoLoop</h1>
<p>The closed loop of "Robust Adaptive Control of Hard Disk Drives with Hysteresis Friction
Nonlinearity in Mobile Applications": the voice-coil actuator with LuGre pivot friction
(<code>HddPlant</code>), sampled every <code>sample_period</code> by the adaptive RBF
neural-network law (<code>HddAdaptiveController</code>) or the PID baseline
(<code>HddPidController</code>), in one co-simulation FMU. It is the project's native loop, so
any importer gets the paper's sampled-data loop exactly, whatever schedule it runs.</p>
<h2>Parameters</h2>
<p><code>controller</code>: 0 = the adaptive law (default), 1 = the PID.
<code>sample_period</code>: T_s (default 1e-4 s). Every parameter of the three FMUs, under its
name there; one that both controllers have (<code>u_max</code>, <code>ref_amplitude</code>,
<code>ref_omega</code>, <code>external_reference</code>) sets both.</p>
<h2>Co-simulation</h2>
<p>At each sampling instant t0 + k&middot;T_s the law is evaluated on the plant's state there
and its <code>u</code> held over the period, while the estimates (or the PID's integral) and
the plant advance to the next instant. <code>fmi2DoStep(t, h)</code> runs h/T_s periods with
the inputs <code>d_ext</code>, <code>xd</code>, <code>vd</code>, <code>ad</code> held; a step
that is not a whole number of periods (to a relative 1e-9), or longer than 10<sup>7</sup>
periods, is refused with fmi2Error and a message naming the period (the instance is then in the
Error state: <code>fmi2Reset</code> or <code>fmi2SetFMUstate</code> go on). The outputs are the loop at the FMU's current time: the plant's state and friction,
and the law there (<code>u</code> is the force held over the period that starts there), with
the estimates (0 with the PID, as is <code>r</code>). Setting <code>xd</code>, <code>vd</code>,
<code>ad</code> changes <code>u</code>, <code>e</code>, <code>r</code>, <code>x_ref</code> at
once when <code>external_reference</code> is true.</p>
"#;

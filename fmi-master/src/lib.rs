//! A small FMI 2.0 and FMI 3.0 co-simulation master: the paper's closed loop (SPEC §5) run
//! through the packaged FMUs, as any importer would run them.
//!
//! The FMUs are unpacked ([`unpack`]), their `modelDescription.xml` read ([`description`]) and
//! their binaries loaded through the C ABI ([`importer`], one generic path over both
//! standards); variables are found by name in the descriptions. What to run is plain data
//! ([`experiment::Experiment`]), run by any [`experiment::LoopRunner`]: [`FmuLoop`] (the FMI 2.0
//! FMUs) and [`fmi3_loop::Fmu3Loop`] (the FMI 3.0 ones, plain or clocked in Event Mode) here,
//! [`experiment::NativeLoop`] the plain-Rust loop; all record through
//! [`hdd_servo_fmu::closed_loop::Recorder`]. Per communication point `t_k = k·h` the loop
//! follows one schedule (a [`Sequence`], or [`fmi3_loop::Schedule3`]'s Event Mode for the
//! clocked 3.0 controllers); the default, [`Sequence::GaussSeidel`], is the standard's calling
//! sequence (plant outputs → controller inputs → controller `DoStep(t_k, h)` → controller `u`
//! → plant input → plant `DoStep(t_k, h)`) and runs the native loop exactly.

pub mod description;
pub mod experiment;
pub mod fmi3_loop;
pub mod importer;
pub mod overrides;

use description::{ModelDescription, VariableType};
use experiment::{Experiment, LoopRunner, RunKind};
use hdd_servo_fmu::closed_loop::{LoopResult, Recorder, Sample};
use hdd_servo_fmu::fmi::description::model_description_xml;
use hdd_servo_fmu::fmi::model::Model;
use hdd_servo_fmu::models::{adaptive::AdaptiveFmu, pid::PidFmu, plant::PlantFmu};
use importer::{Fmi2, Fmi3, Fmu, ImportError, Instance, Standard, ValueReference};
use overrides::Override;
use std::fmt;
use std::fs::{self, File};
use std::path::{Path, PathBuf};

/// Why an `.fmu` archive could not be unpacked.
#[derive(Debug)]
pub enum UnpackError {
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    Zip {
        path: PathBuf,
        source: zip::result::ZipError,
    },
}

impl fmt::Display for UnpackError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io { path, source } => write!(f, "{}: {source}", path.display()),
            Self::Zip { path, source } => write!(f, "{}: {source}", path.display()),
        }
    }
}

impl std::error::Error for UnpackError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Io { source, .. } => Some(source),
            Self::Zip { source, .. } => Some(source),
        }
    }
}

/// Extracts the archive `fmu` into `dest`, replacing whatever was there.
pub fn unpack(fmu: &Path, dest: &Path) -> Result<(), UnpackError> {
    let io = |path: &Path| {
        let path = path.to_owned();
        move |source| UnpackError::Io { path, source }
    };
    if dest.exists() {
        fs::remove_dir_all(dest).map_err(io(dest))?;
    }
    let zip_error = |source| UnpackError::Zip {
        path: fmu.to_path_buf(),
        source,
    };
    let file = File::open(fmu).map_err(io(fmu))?;
    let mut archive = zip::ZipArchive::new(file).map_err(zip_error)?;
    archive.extract(dest).map_err(zip_error)
}

/// Loads an FMU given as an unpacked folder, or as an `.fmu` archive that is first unpacked
/// into `unpack_root/<file stem>/`.
pub fn load<V: Standard>(fmu: &Path, unpack_root: &Path) -> Result<Fmu<V>, MasterError> {
    if fmu.is_dir() {
        return Ok(Fmu::load(fmu)?);
    }
    let stem = fmu.file_stem().unwrap_or(fmu.as_os_str());
    let dir = unpack_root.join(stem);
    unpack(fmu, &dir).map_err(MasterError::Unpack)?;
    Ok(Fmu::load(&dir)?)
}

/// Why the FMU loop could not be set up or run.
#[derive(Debug)]
pub enum MasterError {
    Unpack(UnpackError),
    Import(ImportError),
    /// A `--param` name that is no variable of any of the FMUs.
    UnknownParameter {
        name: String,
        known: Vec<String>,
    },
    /// A `--param` name that is a variable but not a parameter.
    NotAParameter {
        name: String,
        model: String,
        causality: String,
    },
    /// An Integer parameter given a value that is not a whole `i32`.
    NotAnInteger {
        name: String,
        value: f64,
    },
    /// A Boolean parameter given something other than 0 or 1.
    NotABoolean {
        name: String,
        value: f64,
    },
    /// A parameter of a type `--param` cannot set (String, Enumeration, …).
    Unsupported {
        name: String,
        variable_type: VariableType,
    },
    /// A controller to be driven in Event Mode whose description has no clock or no
    /// `hasEventMode="true"`.
    NoClock {
        model: String,
    },
    /// A communication step other than the clocked controller's clock interval: its law runs
    /// at the ticks only, so the native loop at that step cannot be reproduced.
    StepIsNotTheClockInterval {
        step: f64,
        interval: f64,
    },
}

impl fmt::Display for MasterError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Unpack(e) => write!(f, "cannot unpack the FMUs: {e}"),
            Self::Import(e) => e.fmt(f),
            Self::UnknownParameter { name, known } => write!(
                f,
                "unknown parameter `{name}`; the FMUs' parameters: {}",
                known.join(", ")
            ),
            Self::NotAParameter {
                name,
                model,
                causality,
            } => write!(f, "`{name}` is an {causality} of {model}, not a parameter"),
            Self::NotAnInteger { name, value } => {
                write!(f, "parameter `{name}` is an Integer: {value} is not one")
            }
            Self::NotABoolean { name, value } => {
                write!(
                    f,
                    "parameter `{name}` is a Boolean: give 0 or 1, not {value}"
                )
            }
            Self::Unsupported {
                name,
                variable_type,
            } => write!(
                f,
                "parameter `{name}` is a {variable_type}: not settable here"
            ),
            Self::NoClock { model } => write!(
                f,
                "{model} has no input clock with an interval and Event Mode to drive"
            ),
            Self::StepIsNotTheClockInterval { step, interval } => write!(
                f,
                "the communication step {step} s is not the clocked controllers' clock \
                 interval {interval} s (run the plain FMI 3.0 controllers for other steps)"
            ),
        }
    }
}

impl std::error::Error for MasterError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Unpack(e) => Some(e),
            Self::Import(e) => Some(e),
            _ => None,
        }
    }
}

impl From<ImportError> for MasterError {
    fn from(e: ImportError) -> Self {
        Self::Import(e)
    }
}

/// A start value with the type its description gives it.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Start {
    Real(f64),
    Integer(i32),
    /// FMI 3.0's `UInt64` (the structural parameter `rbf_nodes`).
    UInt64(u64),
    Boolean(bool),
}

/// A whole number in `[min, max]`, or `None`.
fn whole(value: f64, min: f64, max: f64) -> Option<f64> {
    (value.fract() == 0.0 && value >= min && value <= max).then_some(value)
}

/// Converts `value` to the variable's type.
fn start(name: &str, variable_type: VariableType, value: f64) -> Result<Start, MasterError> {
    let not_an_integer = || MasterError::NotAnInteger {
        name: name.to_owned(),
        value,
    };
    match variable_type {
        VariableType::Real | VariableType::Float64 => Ok(Start::Real(value)),
        // Whole and in range, so the conversions are exact.
        VariableType::Integer | VariableType::Int32 => {
            whole(value, f64::from(i32::MIN), f64::from(i32::MAX))
                .map(|v| Start::Integer(v as i32))
                .ok_or_else(not_an_integer)
        }
        // 2^53: beyond it not every whole f64 is a distinct u64 the user meant.
        VariableType::UInt64 => whole(value, 0.0, 9_007_199_254_740_992.0)
            .map(|v| Start::UInt64(v as u64))
            .ok_or_else(not_an_integer),
        VariableType::Boolean if value == 0.0 || value == 1.0 => Ok(Start::Boolean(value == 1.0)),
        VariableType::Boolean => Err(MasterError::NotABoolean {
            name: name.to_owned(),
            value,
        }),
        _ => Err(MasterError::Unsupported {
            name: name.to_owned(),
            variable_type,
        }),
    }
}

/// A start value to set, where its variable is.
#[derive(Debug, Clone, PartialEq)]
struct StartValue {
    name: String,
    vr: ValueReference,
    value: Start,
    /// A 3.0 structural parameter: set in Configuration Mode.
    structural: bool,
}

/// What the loop needs of a standard beyond [`Standard`]: how an instance is made and given
/// its start values.
pub(crate) trait Master: Standard {
    /// The type of the loop's `Real`/`Float64` ports.
    const FLOAT: VariableType;

    /// A co-simulation instance of `fmu`, through Event Mode if `event_mode` (3.0 only).
    fn instance<'a>(
        fmu: &'a Fmu<Self>,
        name: &str,
        event_mode: bool,
    ) -> Result<Instance<'a, Self>, ImportError>;

    /// Sets a UInt64 start value, which only 3.0 has.
    fn set_uint64(
        instance: &mut Instance<'_, Self>,
        start: &StartValue,
        value: u64,
    ) -> Result<(), MasterError>;

    /// Sets `starts` on a freshly made instance.
    fn apply(instance: &mut Instance<'_, Self>, starts: &[StartValue]) -> Result<(), MasterError>;
}

/// Sets one start value.
fn set_start<V: Master>(
    instance: &mut Instance<'_, V>,
    start: &StartValue,
) -> Result<(), MasterError> {
    match start.value {
        Start::Real(v) => instance.set_real(&[start.vr], &[v])?,
        Start::Integer(v) => instance.set_integer(start.vr, v)?,
        Start::Boolean(v) => instance.set_boolean(start.vr, v)?,
        Start::UInt64(v) => V::set_uint64(instance, start, v)?,
    }
    Ok(())
}

impl Master for Fmi2 {
    const FLOAT: VariableType = VariableType::Real;

    fn instance<'a>(
        fmu: &'a Fmu<Fmi2>,
        name: &str,
        event_mode: bool,
    ) -> Result<Instance<'a, Fmi2>, ImportError> {
        debug_assert!(!event_mode, "2.0 co-simulation has no Event Mode");
        fmu.instantiate(name)
    }

    /// A 2.0 description has no UInt64 variable for a start value to come from.
    fn set_uint64(
        _instance: &mut Instance<'_, Fmi2>,
        start: &StartValue,
        _value: u64,
    ) -> Result<(), MasterError> {
        Err(MasterError::Unsupported {
            name: start.name.clone(),
            variable_type: VariableType::UInt64,
        })
    }

    fn apply(instance: &mut Instance<'_, Fmi2>, starts: &[StartValue]) -> Result<(), MasterError> {
        starts.iter().try_for_each(|s| set_start(instance, s))
    }
}

impl Master for Fmi3 {
    const FLOAT: VariableType = VariableType::Float64;

    fn instance<'a>(
        fmu: &'a Fmu<Fmi3>,
        name: &str,
        event_mode: bool,
    ) -> Result<Instance<'a, Fmi3>, ImportError> {
        fmu.instantiate(name, event_mode)
    }

    fn set_uint64(
        instance: &mut Instance<'_, Fmi3>,
        start: &StartValue,
        value: u64,
    ) -> Result<(), MasterError> {
        Ok(instance.set_uint64(start.vr, value)?)
    }

    /// The structural parameters in Configuration Mode (FMI 3.0.2 §2.4.7.4), then the others
    /// in Instantiated, each in the order given.
    fn apply(instance: &mut Instance<'_, Fmi3>, starts: &[StartValue]) -> Result<(), MasterError> {
        let (structural, others): (Vec<&StartValue>, Vec<&StartValue>) =
            starts.iter().partition(|s| s.structural);
        if !structural.is_empty() {
            instance.enter_configuration_mode()?;
            structural.iter().try_for_each(|s| set_start(instance, s))?;
            instance.exit_configuration_mode()?;
        }
        others.iter().try_for_each(|s| set_start(instance, s))
    }
}

/// The order in which the master moves values between the FMUs and steps them at each
/// communication point `t_k`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Sequence {
    /// The standard's calling sequence, controller first: get the plant's `x`, `v` → set them
    /// on the controller → controller `DoStep(t_k, h)` → get `u` (the value held over
    /// `[t_k, t_k + h]`) → set it on the plant → plant `DoStep(t_k, h)`. Exact.
    #[default]
    GaussSeidel,
    /// Get the plant's `x`, `v` → set them on the controller → get `u` right away (the
    /// controller's direct feedthrough; a get after a set without a step, outside the
    /// standard's sequence) → set `u` on the plant → step both. Equal to the native loop to
    /// rounding: the law runs at the FMU's clock `t_(k−1) + h`, not `k·h`.
    SetThenGet,
    /// Both FMUs step in parallel on each other's outputs of the previous point: the plant
    /// gets the `u` the controller computed at `t_{k−1}`, a one-step delay.
    Jacobi,
}

impl Sequence {
    pub const ALL: [Self; 3] = [Self::GaussSeidel, Self::SetThenGet, Self::Jacobi];

    pub fn name(self) -> &'static str {
        match self {
            Self::GaussSeidel => "gauss-seidel",
            Self::SetThenGet => "set-then-get",
            Self::Jacobi => "jacobi",
        }
    }
}

/// The value references one run uses, found by name once before the loop.
pub(crate) struct Ports {
    /// Plant outputs `x`, `v`, `z`.
    plant_out: [ValueReference; 3],
    /// Plant input `u`.
    plant_u: [ValueReference; 1],
    /// Controller inputs `x`, `v`.
    controller_in: [ValueReference; 2],
    /// Controller outputs `u`, `e`, `x_ref`.
    controller_out: [ValueReference; 3],
    /// `W_norm`, `sigma_hat`, `m_hat`, `phi_hat`: the adaptive controller's only.
    estimates: Option<[ValueReference; 4]>,
}

/// The value references of the Real (3.0: Float64) variables `names` of `fmu`.
fn reals<V: Master, const N: usize>(
    fmu: &Fmu<V>,
    names: [&str; N],
) -> Result<[ValueReference; N], ImportError> {
    let mut vr = [0; N];
    for (slot, name) in vr.iter_mut().zip(names) {
        *slot = fmu.value_reference(name, V::FLOAT)?;
    }
    Ok(vr)
}

impl Ports {
    fn find<V: Master>(
        plant: &Fmu<V>,
        controller: &Fmu<V>,
        kind: RunKind,
    ) -> Result<Self, ImportError> {
        Ok(Self {
            plant_out: reals(plant, ["x", "v", "z"])?,
            plant_u: reals(plant, ["u"])?,
            controller_in: reals(controller, ["x", "v"])?,
            controller_out: reals(controller, ["u", "e", "x_ref"])?,
            estimates: match kind {
                RunKind::Adaptive { .. } => Some(reals(
                    controller,
                    ["W_norm", "sigma_hat", "m_hat", "phi_hat"],
                )?),
                RunKind::Pid { .. } => None,
            },
        })
    }

    /// The controller's estimates (zero for the PID).
    fn estimates<V: Standard>(
        &self,
        controller: &mut Instance<'_, V>,
    ) -> Result<[f64; 4], ImportError> {
        match &self.estimates {
            Some(vr) => controller.get_real(vr),
            None => Ok([0.0; 4]),
        }
    }
}

/// The plant and controller instances of one run, initialized and ready to step at 0.
pub(crate) struct Pair<'a, V: Standard> {
    pub plant: Instance<'a, V>,
    pub controller: Instance<'a, V>,
    pub ports: Ports,
}

/// What the controller gave at a communication point `t_k`: the sample the loop records.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Controls {
    /// The force the plant is given over `[t_k, t_k + h]`.
    pub u: f64,
    pub e: f64,
    pub x_ref: f64,
    /// `W_norm`, `sigma_hat`, `m_hat`, `phi_hat` at `t_k`.
    pub estimates: [f64; 4],
}

/// One way of running the two FMUs through a communication step, for the standard `V`.
pub(crate) trait Schedule<V: Standard> {
    /// At `t_k` with the plant's `x`, `v`: what the controller gives (`last`: `t_k` is the
    /// end, after which nothing is stepped).
    fn sample(
        &self,
        pair: &mut Pair<'_, V>,
        t: f64,
        h: f64,
        x_v: [f64; 2],
        last: bool,
    ) -> Result<Controls, ImportError>;

    /// From `t_k` to `t_k + h`, the plant given `u`.
    fn cross(&self, pair: &mut Pair<'_, V>, t: f64, h: f64, u: f64) -> Result<(), ImportError>;
}

/// The plain sequences work the same through both standards' calls.
impl<V: Standard> Schedule<V> for Sequence {
    fn sample(
        &self,
        pair: &mut Pair<'_, V>,
        t: f64,
        h: f64,
        x_v: [f64; 2],
        last: bool,
    ) -> Result<Controls, ImportError> {
        let Pair {
            controller, ports, ..
        } = pair;
        // Read before any input is set: the estimates at t_k (adapted up to t_k by the last
        // step), and the u the controller holds from t_{k−1} (Jacobi's input).
        let estimates = ports.estimates(controller)?;
        let [u, e, x_ref] = match self {
            Sequence::GaussSeidel => {
                controller.set_real(&ports.controller_in, &x_v)?;
                controller.do_step(t, h)?;
                controller.get_real(&ports.controller_out)?
            }
            Sequence::SetThenGet => {
                controller.set_real(&ports.controller_in, &x_v)?;
                let out = controller.get_real(&ports.controller_out)?;
                if !last {
                    controller.do_step(t, h)?;
                }
                out
            }
            Sequence::Jacobi => {
                let [delayed] = controller.get_real(&[ports.controller_out[0]])?;
                controller.set_real(&ports.controller_in, &x_v)?;
                controller.do_step(t, h)?;
                // The sample at t_k the controller computed; its u reaches the plant
                // only over the next step.
                let [_, e, x_ref] = controller.get_real(&ports.controller_out)?;
                [delayed, e, x_ref]
            }
        };
        Ok(Controls {
            u,
            e,
            x_ref,
            estimates,
        })
    }

    /// The controller has stepped in [`Schedule::sample`]: the plant follows.
    fn cross(&self, pair: &mut Pair<'_, V>, t: f64, h: f64, u: f64) -> Result<(), ImportError> {
        pair.plant.set_real(&pair.ports.plant_u, &[u])?;
        pair.plant.do_step(t, h)
    }
}

/// The plant and the two controllers of one standard, loaded once and shared by every run
/// (instances are per run).
pub(crate) struct Fmus<V: Standard> {
    plant: Fmu<V>,
    adaptive: Fmu<V>,
    pid: Fmu<V>,
    /// The controllers are driven through Event Mode (the clocked 3.0 FMUs).
    event_mode: bool,
}

impl<V: Master> Fmus<V> {
    /// Unpacks `<fmus>/<id>.fmu` into `<unpack_root>/<id>/` for the plant and the controllers
    /// `adaptive`, `pid`, and loads them.
    fn open(
        fmus: &Path,
        unpack_root: &Path,
        [adaptive, pid]: [&str; 2],
        event_mode: bool,
    ) -> Result<Self, MasterError> {
        let load = |identifier: &str| load(&fmus.join(format!("{identifier}.fmu")), unpack_root);
        Ok(Self {
            plant: load(PlantFmu::MODEL_IDENTIFIER)?,
            adaptive: load(adaptive)?,
            pid: load(pid)?,
            event_mode,
        })
    }

    fn controller(&self, kind: RunKind) -> &Fmu<V> {
        match kind {
            RunKind::Adaptive { .. } => &self.adaptive,
            RunKind::Pid { .. } => &self.pid,
        }
    }

    /// Every parameter name of the three FMUs, each once, in the files' order.
    pub fn parameter_names(&self) -> Vec<String> {
        parameter_names([&self.plant, &self.adaptive, &self.pid].map(Fmu::description))
    }

    /// The start values of `fmu`: `own` (what the run's kind sets on its controller), then the
    /// `--param` values this FMU has as parameters (a parameter of another FMU only is skipped).
    fn start_values(
        &self,
        fmu: &Fmu<V>,
        own: &[(&str, f64)],
        parameters: &[Override],
    ) -> Result<Vec<StartValue>, MasterError> {
        let all = [&self.plant, &self.adaptive, &self.pid].map(Fmu::description);
        let is_parameter =
            |d: &ModelDescription, name: &str| d.variable(name).is_some_and(|v| v.is_parameter());
        let given = parameters.iter().map(|p| (p.name.as_str(), p.value));
        let mut values = Vec::new();
        for (name, value) in own.iter().copied().chain(given) {
            let own = fmu.description().variable(name);
            if let Some(v) = own.filter(|v| v.is_parameter()) {
                values.push(StartValue {
                    name: name.to_owned(),
                    vr: v.value_reference,
                    value: start(name, v.variable_type, value)?,
                    structural: v.is_structural(),
                });
            } else if all.iter().any(|d| is_parameter(d, name)) {
                continue;
            } else if let Some((d, v)) = all.iter().find_map(|d| d.variable(name).map(|v| (d, v))) {
                return Err(MasterError::NotAParameter {
                    name: name.to_owned(),
                    model: d.model_identifier.clone(),
                    causality: v.causality.clone(),
                });
            } else {
                return Err(MasterError::UnknownParameter {
                    name: name.to_owned(),
                    known: self.parameter_names(),
                });
            }
        }
        Ok(values)
    }

    /// Instantiates, applies the start values and initializes the plant for `[0, stop]` and
    /// the controller for `[0, stop + h]`: the controller's `DoStep(t_n, h)` at the last
    /// point `t_n = stop` computes the final sample's `u`, `e`, `x_ref` (the plant takes no
    /// step there).
    fn set_up(
        &self,
        experiment: &Experiment,
        stop: f64,
        h: f64,
    ) -> Result<Pair<'_, V>, MasterError> {
        let controller_fmu = self.controller(experiment.kind);
        let parameters = &experiment.parameters;
        let plant_starts = self.start_values(&self.plant, &[], parameters)?;
        let controller_starts =
            self.start_values(controller_fmu, &kind_starts(experiment.kind), parameters)?;
        let ports = Ports::find(&self.plant, controller_fmu, experiment.kind)?;
        let label = experiment.kind.label();
        let name = |fmu: &Fmu<V>| format!("{label}/{}", fmu.description().model_identifier);
        let mut plant = V::instance(&self.plant, &name(&self.plant), false)?;
        let mut controller = V::instance(controller_fmu, &name(controller_fmu), self.event_mode)?;
        V::apply(&mut plant, &plant_starts)?;
        V::apply(&mut controller, &controller_starts)?;
        plant.enter_initialization_mode(0.0, stop)?;
        controller.enter_initialization_mode(0.0, stop + h)?;
        plant.exit_initialization_mode()?;
        controller.exit_initialization_mode()?;
        Ok(Pair {
            plant,
            controller,
            ports,
        })
    }

    /// Sets the run up as far as initialization, so bad start values surface before any run.
    fn check(&self, experiment: &Experiment) -> Result<(), MasterError> {
        let timing = experiment.base_config();
        self.set_up(
            experiment,
            timing.step_count() as f64 * timing.step,
            timing.step,
        )
        .map(drop)
    }

    /// Samples at `t = k·h`, `k = 0…n`, as [`hdd_servo_fmu::closed_loop::run`] does: the
    /// plant's state at `t_k`, the controller's estimates at `t_k` and the law it computed from
    /// that sample (`e`, `x_ref`); `u` is the force the plant is given over `[t_k, t_k + h]`.
    fn run(
        &self,
        schedule: &impl Schedule<V>,
        experiment: &Experiment,
        progress: &mut dyn FnMut(f64),
    ) -> Result<LoopResult, MasterError> {
        let timing = experiment.base_config();
        let n = timing.step_count();
        let h = timing.step;
        // The last step ends at n·h, which `t_end` is rounded to.
        let mut pair = self.set_up(experiment, n as f64 * h, h)?;
        let mut recorder = Recorder::new(timing.record_stride(), n + 1);
        let report_every = (n / 100).max(1);
        for k in 0..=n {
            let t = k as f64 * h;
            // After the last step only the sample is taken: the plant is not stepped.
            let last = k == n;
            let [x, v, z] = pair.plant.get_real(&pair.ports.plant_out)?;
            let c = schedule.sample(&mut pair, t, h, [x, v], last)?;
            let [w_norm, sigma_hat, m_hat, phi_hat] = c.estimates;
            recorder.push(Sample {
                t,
                x,
                xd: c.x_ref,
                e: c.e,
                u: c.u,
                w_norm,
                sigma_hat,
                m_hat,
                phi_hat,
                z,
            });
            if !last {
                schedule.cross(&mut pair, t, h, c.u)?;
            }
            if k % report_every == 0 {
                progress(k as f64 / n as f64);
            }
        }
        pair.controller.terminate()?;
        pair.plant.terminate()?;
        progress(1.0);
        let (metrics, trace) = recorder.finish();
        Ok(LoopResult { metrics, trace })
    }
}

/// The three FMI 2.0 FMUs under one [`Sequence`].
pub struct FmuLoop {
    fmus: Fmus<Fmi2>,
    sequence: Sequence,
}

impl FmuLoop {
    /// Unpacks `<fmus>/<id>.fmu` into `<unpack_root>/<id>/` for each FMU and loads it.
    pub fn open(fmus: &Path, unpack_root: &Path) -> Result<Self, MasterError> {
        let controllers = [AdaptiveFmu::MODEL_IDENTIFIER, PidFmu::MODEL_IDENTIFIER];
        Ok(Self {
            fmus: Fmus::open(fmus, unpack_root, controllers, false)?,
            sequence: Sequence::default(),
        })
    }

    /// The same FMUs, run with `sequence` from now on.
    pub fn with_sequence(mut self, sequence: Sequence) -> Self {
        self.set_sequence(sequence);
        self
    }

    pub fn set_sequence(&mut self, sequence: Sequence) {
        self.sequence = sequence;
    }

    /// Every parameter name of the three FMUs, each once, in the files' order.
    pub fn parameter_names(&self) -> Vec<String> {
        self.fmus.parameter_names()
    }
}

/// The start values a run's kind sets on its controller: `lambda`, or `kp = ki = kd`.
fn kind_starts(kind: RunKind) -> Vec<(&'static str, f64)> {
    match kind {
        RunKind::Adaptive { lambda } => vec![("lambda", lambda)],
        RunKind::Pid { gain } => vec![("kp", gain), ("ki", gain), ("kd", gain)],
    }
}

/// Every parameter name of `descriptions`, each once, in order.
fn parameter_names<'a>(
    descriptions: impl IntoIterator<Item = &'a ModelDescription>,
) -> Vec<String> {
    let mut names: Vec<String> = Vec::new();
    for d in descriptions {
        for name in d.parameters() {
            if !names.iter().any(|n| n == name) {
                names.push(name.to_owned());
            }
        }
    }
    names
}

/// The FMUs' parameter names as this workspace generates their descriptions (for `--help`,
/// before anything is packaged).
pub fn generated_parameter_names() -> Vec<String> {
    let descriptions: Vec<ModelDescription> = [
        model_description_xml::<PlantFmu>(),
        model_description_xml::<AdaptiveFmu>(),
        model_description_xml::<PidFmu>(),
    ]
    .iter()
    .filter_map(|xml| ModelDescription::parse(xml).ok())
    .collect();
    parameter_names(&descriptions)
}

impl LoopRunner for FmuLoop {
    type Error = MasterError;

    fn through(&self) -> &'static str {
        "fmu"
    }

    fn check(&self, experiment: &Experiment) -> Result<(), MasterError> {
        self.fmus.check(experiment)
    }

    fn run(
        &self,
        experiment: &Experiment,
        progress: &mut dyn FnMut(f64),
    ) -> Result<LoopResult, MasterError> {
        self.fmus.run(&self.sequence, experiment, progress)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    //! The FMU loop against the native one, on the packaged FMUs: `HDD_FMU_DIR`, or the
    //! workspace's `target/fmu/`. `cargo xtask test` packages them before `cargo test`; by hand,
    //! run `cargo xtask package-fmu` first. Each test unpacks them into its own folder.

    use super::*;
    use experiment::NativeLoop;
    use importer::Status;

    /// The workspace's `target/`.
    pub(crate) fn target_dir() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../target")
    }

    /// The packaged FMUs.
    pub(crate) fn packaged() -> PathBuf {
        let dir = std::env::var_os("HDD_FMU_DIR")
            .map(PathBuf::from)
            .unwrap_or_else(|| target_dir().join("fmu"));
        assert!(
            dir.join("HddPlant.fmu").is_file(),
            "no FMUs in {}: run `cargo xtask package-fmu` (or `cargo xtask test`) first",
            dir.display()
        );
        dir
    }

    /// The loaded FMUs of one test, unpacked into their own folder, removed afterwards.
    pub(crate) struct Fixture<L = FmuLoop> {
        fmus: Option<L>,
        dir: PathBuf,
    }

    impl<L> Fixture<L> {
        /// The FMUs `open` loads from the folder it is given to unpack them into.
        pub(crate) fn open(test: &str, open: impl FnOnce(&Path) -> L) -> Self {
            let dir = target_dir()
                .join("fmu-unpacked-tests")
                .join(format!("{test}-{}", std::process::id()));
            Self {
                fmus: Some(open(&dir)),
                dir,
            }
        }

        pub(crate) fn fmus(&self) -> &L {
            self.fmus.as_ref().expect("present until drop")
        }

        pub(crate) fn fmus_mut(&mut self) -> &mut L {
            self.fmus.as_mut().expect("present until drop")
        }
    }

    impl Fixture {
        fn new(test: &str) -> Self {
            Self::open(test, |dir| FmuLoop::open(&packaged(), dir).unwrap())
        }

        /// The FMUs, run with `sequence`.
        fn under(&mut self, sequence: Sequence) -> &FmuLoop {
            let fmus = self.fmus_mut();
            fmus.set_sequence(sequence);
            fmus
        }
    }

    impl<L> Drop for Fixture<L> {
        fn drop(&mut self) {
            // Unload before the binaries are deleted.
            self.fmus = None;
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }

    /// The signals the acceptance criterion names, by name.
    pub(crate) fn signals(s: &Sample) -> [(&'static str, f64); 9] {
        [
            ("x", s.x),
            ("xd", s.xd),
            ("u", s.u),
            ("e", s.e),
            ("W_norm", s.w_norm),
            ("sigma_hat", s.sigma_hat),
            ("m_hat", s.m_hat),
            ("phi_hat", s.phi_hat),
            ("z", s.z),
        ]
    }

    /// How far one signal (or figure of merit) of the FMU loop is from the native loop's: the
    /// largest |fmu − native| over every sample, and the signal's scale, its largest |native|.
    #[derive(Debug)]
    struct Deviation {
        name: &'static str,
        worst: f64,
        scale: f64,
    }

    /// Runs `experiment` through both loops; returns the deviation of every signal over every
    /// sample and of the run's figures of merit, after checking both traces sample the same
    /// times.
    fn compare(fmus: &FmuLoop, experiment: &Experiment) -> Vec<Deviation> {
        let native = NativeLoop.run(experiment, &mut |_| {}).unwrap();
        let fmu = fmus.run(experiment, &mut |_| {}).unwrap();
        let timing = experiment.base_config();
        let expected = timing.step_count() / timing.record_stride() + 1;
        assert_eq!(native.trace.len(), expected);
        assert_eq!(fmu.trace.len(), expected);
        let mut deviations: Vec<Deviation> = signals(&native.trace[0])
            .map(|(name, _)| Deviation {
                name,
                worst: 0.0,
                scale: 0.0,
            })
            .into();
        for (a, b) in native.trace.iter().zip(&fmu.trace) {
            assert_eq!(a.t, b.t);
            for (d, ((_, va), (_, vb))) in
                deviations.iter_mut().zip(signals(a).iter().zip(signals(b)))
            {
                assert!(vb.is_finite(), "{} at t = {}", d.name, b.t);
                d.worst = d.worst.max((va - vb).abs());
                d.scale = d.scale.max(va.abs());
            }
        }
        let (m, n) = (&native.metrics, &fmu.metrics);
        for (name, a, b) in [
            ("rms_error", m.rms_error, n.rms_error),
            ("max_abs_u", m.max_abs_u, n.max_abs_u),
            ("final_W_norm", m.final_w_norm, n.final_w_norm),
        ] {
            deviations.push(Deviation {
                name,
                worst: (a - b).abs(),
                scale: a.abs(),
            });
        }
        deviations
    }

    /// The README's table ("Using the FMUs in your tool"): under Set-then-Get each signal is
    /// within this fraction of its own scale of the native loop (the law is evaluated at the
    /// FMU's clock t_(k−1) + h instead of k·h, so t differs by rounding only). Measured over
    /// 10 s at h = 1e-4 and 1e-3: ≤ 1.6e-13 (u of the adaptive loop at 1e-4).
    const SET_THEN_GET_RELATIVE: f64 = 1e-12;
    /// The same for the bristle deflection z: a stiff state of scale 1e-5 m that follows v
    /// within microseconds, so the rounding of x, v shows larger against its small scale.
    /// Measured: ≤ 2.4e-11 (adaptive, h = 1e-4).
    const SET_THEN_GET_RELATIVE_Z: f64 = 1e-10;

    /// Asserts the README's claim for `sequence`: the standard's sequence reproduces the
    /// native loop bit for bit, Set-then-Get to `SET_THEN_GET_RELATIVE` of each signal's scale
    /// (`SET_THEN_GET_RELATIVE_Z` for z).
    fn assert_agree(deviations: &[Deviation], label: &str, sequence: Sequence) {
        let relative = match sequence {
            Sequence::GaussSeidel => 0.0,
            Sequence::SetThenGet => SET_THEN_GET_RELATIVE,
            Sequence::Jacobi => panic!("a Jacobi master delays the loop: see jacobi_delay"),
        };
        let bound = |name| match (sequence, name) {
            (Sequence::SetThenGet, "z") => SET_THEN_GET_RELATIVE_Z,
            _ => relative,
        };
        for d in deviations {
            println!(
                "{label}: {} max |fmu - native| {:e} of scale {:e} ({:e} relative)",
                d.name,
                d.worst,
                d.scale,
                d.worst / d.scale
            );
        }
        for d in deviations {
            let relative = bound(d.name);
            assert!(
                d.worst <= relative * d.scale,
                "{label}: {} differs by {:e}, more than {relative:e} of its scale {:e}",
                d.name,
                d.worst,
                d.scale
            );
        }
    }

    /// Every communication step recorded, over the paper's full 10 s.
    pub(crate) fn every_step(kind: RunKind) -> Experiment {
        let paper = Experiment::paper(kind);
        Experiment {
            record_interval: paper.step,
            ..paper
        }
    }

    /// Every communication step recorded, over the paper's full 10 s, at step `h`.
    fn every_step_at(kind: RunKind, h: f64) -> Experiment {
        Experiment {
            step: h,
            record_interval: h,
            ..Experiment::paper(kind)
        }
    }

    /// The standard's sequence and Set-then-Get both run the native loop, at 1e-4 and 1e-3.
    fn exact_under_both_sequences(kind: RunKind, test: &str) {
        let mut fixture = Fixture::new(test);
        for h in [1e-4, 1e-3] {
            let experiment = every_step_at(kind, h);
            for sequence in [Sequence::GaussSeidel, Sequence::SetThenGet] {
                let worst = compare(fixture.under(sequence), &experiment);
                assert_agree(
                    &worst,
                    &format!("{}, {}, h = {h}", kind.label(), sequence.name()),
                    sequence,
                );
            }
        }
    }

    #[test]
    fn the_adaptive_loop_through_the_fmus_matches_the_native_loop_under_both_exact_sequences() {
        exact_under_both_sequences(RunKind::Adaptive { lambda: 1.0 }, "adaptive");
        // The estimates moved: the comparison is not between two idle traces.
        let fixture = Fixture::new("adaptive-moved");
        let experiment = every_step(RunKind::Adaptive { lambda: 1.0 });
        let fmu = fixture.fmus().run(&experiment, &mut |_| {}).unwrap();
        assert!(fmu.metrics.max_w_norm > 0.0 && fmu.metrics.max_abs_phi_hat > 0.0);
    }

    #[test]
    fn the_pid_loop_through_the_fmus_matches_the_native_loop_under_both_exact_sequences() {
        exact_under_both_sequences(RunKind::PAPER_PID, "pid");
        let fixture = Fixture::new("pid-gains");
        for kind in [RunKind::PAPER_PID, RunKind::Pid { gain: 1000.0 }] {
            let experiment = every_step(kind);
            assert_agree(
                &compare(fixture.fmus(), &experiment),
                &kind.label(),
                Sequence::GaussSeidel,
            );
            // The gains reached the FMU: at t = 0, e = 0 and ė = −A·ω = −5, so u = 5·Kd.
            let fmu = fixture.fmus().run(&experiment, &mut |_| {}).unwrap();
            let gain = kind.gain().unwrap();
            assert!((fmu.trace[0].u - 5.0 * gain).abs() <= 1e-9 * gain);
        }
    }

    /// A Jacobi master against the native loop over the paper's 10 s at 1e-4: the largest
    /// |Δx| and the RMS error's relative change.
    fn jacobi_delay(fixture: &mut Fixture, kind: RunKind) -> (f64, f64) {
        let experiment = every_step(kind);
        let native = NativeLoop.run(&experiment, &mut |_| {}).unwrap();
        let jacobi = fixture
            .under(Sequence::Jacobi)
            .run(&experiment, &mut |_| {})
            .unwrap();
        let max_dx = native
            .trace
            .iter()
            .zip(&jacobi.trace)
            .map(|(a, b)| (a.x - b.x).abs())
            .fold(0.0, f64::max);
        let change = jacobi.metrics.rms_error / native.metrics.rms_error - 1.0;
        println!(
            "{} jacobi: max |dx| {max_dx:.3e} m, RMS e {:.6} m against {:.6} m ({:+.4} %)",
            kind.label(),
            jacobi.metrics.rms_error,
            native.metrics.rms_error,
            100.0 * change
        );
        (max_dx, change)
    }

    #[test]
    fn a_jacobi_master_delays_the_loop_by_one_step_as_the_readme_states() {
        let mut fixture = Fixture::new("jacobi");
        // The README's table ("Using the FMUs in your tool"): max |Δx| and the relative change
        // of the RMS error over 10 s at h = 1e-4, to the digits it gives.
        for (kind, readme_dx, readme_change) in [
            (
                RunKind::Adaptive { lambda: 1.0 },
                JACOBI_ADAPTIVE_DX,
                JACOBI_ADAPTIVE_RMS,
            ),
            (RunKind::PAPER_PID, JACOBI_PID_DX, JACOBI_PID_RMS),
        ] {
            let (dx, change) = jacobi_delay(&mut fixture, kind);
            assert!(
                (dx / readme_dx - 1.0).abs() < 0.01,
                "{}: max |dx| {dx:e}, README {readme_dx:e}",
                kind.label()
            );
            assert!(
                (change - readme_change).abs() < 1e-5,
                "{}: RMS change {change:e}, README {readme_change:e}",
                kind.label()
            );
        }
    }

    const JACOBI_ADAPTIVE_DX: f64 = 2.66e-4;
    const JACOBI_ADAPTIVE_RMS: f64 = -6.75e-4;
    const JACOBI_PID_DX: f64 = 5.36e-4;
    const JACOBI_PID_RMS: f64 = 2.31e-4;

    #[test]
    fn initial_estimates_reach_the_fmu_and_the_native_loop_alike() {
        let fixture = Fixture::new("estimates");
        let experiment = Experiment {
            t_end: 0.5,
            parameters: ["sigma_hat0=0.5", "W0=0.1"]
                .map(|p| Override::parse(p).unwrap())
                .to_vec(),
            ..every_step(RunKind::Adaptive { lambda: 1.0 })
        };
        assert_agree(
            &compare(fixture.fmus(), &experiment),
            "sigma_hat0 = 0.5, W0 = 0.1",
            Sequence::GaussSeidel,
        );
        let fmu = fixture.fmus().run(&experiment, &mut |_| {}).unwrap();
        let first = fmu.trace[0];
        assert_eq!(first.sigma_hat, 0.5);
        // 25 weights of 0.1: ‖Ŵ(0)‖ = √25 · 0.1.
        assert!((first.w_norm - 0.5).abs() < 1e-12, "{}", first.w_norm);
    }

    #[test]
    fn start_values_reach_the_fmu_that_has_them() {
        let fixture = Fixture::new("starts");
        let parameters = ["sigma2=0.5", "kp=50", "rbf_nodes=7", "k=20", "d_amp=0"]
            .map(|p| Override::parse(p).unwrap())
            .to_vec();
        for kind in [RunKind::Adaptive { lambda: 5.0 }, RunKind::PAPER_PID] {
            let experiment = Experiment {
                t_end: 1.0,
                parameters: parameters.clone(),
                ..Experiment::paper(kind)
            };
            assert_agree(
                &compare(fixture.fmus(), &experiment),
                &kind.label(),
                Sequence::GaussSeidel,
            );
            // And the values changed the run: the default run differs.
            let changed = fixture.fmus().run(&experiment, &mut |_| {}).unwrap();
            let default = Experiment {
                parameters: Vec::new(),
                ..experiment.clone()
            };
            let default = fixture.fmus().run(&default, &mut |_| {}).unwrap();
            assert!((changed.metrics.rms_error - default.metrics.rms_error).abs() > 1e-6);
        }
    }

    #[test]
    fn an_end_time_between_steps_is_rounded_as_the_native_loop_rounds_it() {
        let fixture = Fixture::new("rounding");
        // 0.1001 / 3e-4 = 333.67: both loops take 334 steps, past t_end, as the stop time allows.
        let experiment = Experiment {
            step: 3e-4,
            t_end: 0.1001,
            record_interval: 3e-4,
            ..Experiment::paper(RunKind::Adaptive { lambda: 1.0 })
        };
        assert_eq!(experiment.base_config().step_count(), 334);
        assert_agree(
            &compare(fixture.fmus(), &experiment),
            "h = 3e-4",
            Sequence::GaussSeidel,
        );
    }

    #[test]
    fn bad_start_values_are_refused_with_the_reason() {
        let fixture = Fixture::new("refused");
        let with = |arg: &str| Experiment {
            parameters: vec![Override::parse(arg).unwrap()],
            ..Experiment::paper(RunKind::Adaptive { lambda: 1.0 })
        };
        let fmus = fixture.fmus();
        match fmus.check(&with("bogus=1")) {
            Err(MasterError::UnknownParameter { name, known }) => {
                assert_eq!(name, "bogus");
                // Names from every description, including ones the native loop has no knob for.
                for expected in [
                    "sigma0",
                    "kp",
                    "rbf_nodes",
                    "sigma_hat0",
                    "external_reference",
                ] {
                    assert!(
                        known.iter().any(|k| k == expected),
                        "{expected} in {known:?}"
                    );
                }
            }
            other => panic!("expected an unknown parameter, got {other:?}"),
        }
        assert!(matches!(
            fmus.check(&with("x=1")),
            Err(MasterError::NotAParameter { ref causality, .. }) if causality == "output"
        ));
        assert!(matches!(
            fmus.check(&with("rbf_nodes=2.5")),
            Err(MasterError::NotAnInteger { .. })
        ));
        // `--param` refuses external_reference; the master's own type check still guards it.
        let not_a_boolean = Experiment {
            parameters: vec![Override {
                name: "external_reference".to_owned(),
                value: 2.0,
            }],
            ..with("k=20")
        };
        assert!(matches!(
            fmus.check(&not_a_boolean),
            Err(MasterError::NotABoolean { .. })
        ));
        // The FMU itself refuses m = -1: its status and logged reason come back.
        assert_the_plant_refused_m(fmus.check(&with("m=-1")), "fmi2SetReal");
        // A kind-specific name is skipped for the other controller.
        let pid_only = Experiment {
            kind: RunKind::PAPER_PID,
            ..with("k=20")
        };
        fmus.check(&pid_only).unwrap();
    }

    /// `result` is the plant's refusal of `m = -1` by `function`, with the reason it logged.
    pub(crate) fn assert_the_plant_refused_m(result: Result<(), MasterError>, function: &str) {
        match result {
            Err(MasterError::Import(ImportError::Call {
                instance,
                function: called,
                status,
                message,
            })) => {
                assert_eq!(instance, "adaptive_lambda1/HddPlant");
                assert_eq!((called, status), (function, Status::Error));
                let message = message.expect("the FMU logged why");
                assert!(
                    message.contains("`m`") && message.contains("-1"),
                    "{message}"
                );
            }
            other => panic!("expected {function} to fail, got {other:?}"),
        }
    }

    #[test]
    fn every_native_knob_is_a_parameter_of_the_fmus() {
        let names = generated_parameter_names();
        let knobs = overrides::known_names();
        for knob in knobs.split(", ") {
            assert!(names.iter().any(|n| n == knob), "{knob} in {names:?}");
        }
        assert!(names.iter().any(|n| n == "lambda"));
    }
}

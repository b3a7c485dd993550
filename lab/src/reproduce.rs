//! `cargo xtask reproduce`: the paper's experiment (SPEC §5) — adaptive NN vs PID and the λ study —
//! with its table, `summary.json`, CSV traces and Figs. 1–5.
//!
//! By default the runs go through the packaged FMUs under [`hdd_fmi_master::FmuLoop`]; `--fmi 3`
//! runs the FMI 3.0 FMUs under [`hdd_fmi_master::fmi3_loop::Fmu3Loop`] (the clocked controllers
//! in Event Mode by default), `--native` the plain-Rust loop instead. Both record through the same [`hdd_servo_fmu::closed_loop::Recorder`].
//! `--update-docs` runs the README's plan ([`crate::readme`]) and rewrites its results.
//!
//! Output files in `--out` (default `target/paper/`): `summary.json`; one trace per run named
//! `adaptive_lambda<λ>.csv` (e.g. `adaptive_lambda1.csv`, `adaptive_lambda0.1.csv`), `pid.csv`
//! (the paper's gains) or `pid_gain<G>.csv`; `fig1_tracking.png` … `fig5_lambda.png`.

use crate::plots;
use crate::readme;
use crate::report::{self, run_one, RunRecord};
use crate::workspace::FmuDir;
use hdd_fmi_master::experiment::{
    Experiment, LoopRunner, NativeLoop, RunKind, PAPER_LAMBDAS, PAPER_PID_GAIN,
};
use hdd_fmi_master::fmi3_loop::{Schedule3, StepOrder};
use hdd_fmi_master::overrides::{self, known_names, Override};
use hdd_fmi_master::{self as master, Sequence};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use std::collections::BTreeMap;
use std::error::Error;
use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// `cargo xtask reproduce`'s command line.
#[derive(Debug, Clone, clap::Args)]
#[command(
    about = "The paper's experiment: the adaptive NN controller for each λ of the study and the PID baseline",
    long_about = "Runs the paper's experiment (SPEC §5): the adaptive NN controller for each λ of the \
study (λ = 1 is also the comparison run) and the PID baseline. By default it runs the packaged \
FMUs (`cargo xtask reproduce` packages them first) under the workspace's FMI 2.0 co-simulation \
master; --fmi 3 runs the FMI 3.0 FMUs instead (by default the clocked controllers, driven in Event \
Mode at each tick of their 1e-4 s clock; --fmi3-controllers plain for the plain ones); --native \
runs the plain-Rust loop. Every exact choice gives the same table, bit for bit. \
Prints a table and writes summary.json, one CSV trace per run (adaptive_lambda<λ>.csv, pid.csv for \
the paper's PID gains, pid_gain<G>.csv for others) and fig1..fig5 PNGs.",
    after_help = param_names_help()
)]
pub struct ReproduceArgs {
    /// Output folder [default: target/paper/ in the workspace]
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Communication step (s) [default: 1e-4]
    #[arg(long, value_name = "H", value_parser = positive, allow_negative_numbers = true)]
    step: Option<f64>,
    /// End time (s) [default: 10]
    #[arg(long, value_name = "T", value_parser = positive, allow_negative_numbers = true)]
    t_end: Option<f64>,
    /// Which controllers run [default: both]
    #[arg(long, value_enum, value_name = "C")]
    controller: Option<Controllers>,
    /// λ of the adaptive runs; repeatable or a comma list [default: 0.1,1,5,10,15]
    #[arg(long, value_name = "L", value_delimiter = ',', value_parser = positive, allow_negative_numbers = true)]
    lambda: Vec<f64>,
    /// Kp = Ki = Kd of the PID runs, one run each; repeatable or a comma list [default: 10, the
    /// paper's baseline]
    #[arg(long, value_name = "G", value_delimiter = ',', value_parser = positive, allow_negative_numbers = true)]
    pid_gain: Vec<f64>,
    /// Set a plant or controller parameter by its FMU variable name, as a start value of
    /// whichever FMU has it, after λ and the PID gains (repeatable; e.g. sigma2=0.5,
    /// sigma_hat0=0.5). Not `lambda` (use --lambda) nor `external_reference` (the runs track the
    /// controllers' internal reference A·sin(ω·t); the master feeds no xd, vd, ad)
    #[arg(long, value_name = "NAME=VALUE", value_parser = Override::parse)]
    param: Vec<Override>,
    /// Skip the PNGs
    #[arg(long)]
    no_figures: bool,
    /// Run the native loop instead of the FMUs
    #[arg(long)]
    native: bool,
    /// FMI version of the FMUs the master runs: 2 (target/fmu/*.fmu) or 3 (target/fmu/fmi3/)
    /// [default: 2]
    #[arg(long, value_name = "V", value_parser = fmi_version)]
    fmi: Option<Fmi>,
    /// With --fmi 3, the controller FMUs: clocked (HddAdaptiveControllerClocked,
    /// HddPidControllerClocked in Event Mode: at each tick of their clock fmi3EnterEventMode,
    /// fmi3SetClock, set x and v, get u, fmi3UpdateDiscreteStates, fmi3EnterStepMode; the step
    /// must be the clock's 1e-4 s) | plain (HddAdaptiveController, HddPidController without
    /// Event Mode, under --sequence as the 2.0 ones) [default: clocked]
    #[arg(long, value_enum, value_name = "C")]
    fmi3_controllers: Option<Fmi3Controllers>,
    /// With --fmi 3 and the clocked controllers, which FMU takes its fmi3DoStep first between
    /// two ticks: plant-first | controller-first (the same results either way) [default:
    /// plant-first]
    #[arg(long, value_enum, value_name = "O")]
    step_order: Option<Order>,
    /// The master's calling sequence: gauss-seidel (the standard's, exact; default) |
    /// set-then-get (exact, outside the standard) | jacobi (both FMUs step on the previous
    /// outputs: a one-step delay)
    #[arg(long, value_name = "S", value_parser = sequence)]
    sequence: Option<Sequence>,
    /// Time N runs of each planned run through both loops (one thread, median and fastest) and
    /// write nothing
    #[arg(long, value_name = "N", value_parser = repetitions)]
    bench: Option<usize>,
    /// Run the README's fixed plan through the FMUs (the λ study, the PID at the paper's gains
    /// and at Kp = Ki = Kd = 30, 100, 1000), write the usual outputs, then copy fig1 and fig5 to
    /// docs/ and rewrite README.md's results block; only --out may be combined with it
    #[arg(long)]
    update_docs: bool,
    #[command(flatten)]
    fmus: FmuDir,
}

/// The `--param` names, for the help text.
fn param_names_help() -> String {
    let names: Vec<String> = master::generated_parameter_names()
        .into_iter()
        .filter(|name| overrides::settable(name))
        .collect();
    format!(
        "--param names: {}\n--param names with --native: {}",
        names.join(", "),
        known_names()
    )
}

/// The FMI version of the FMUs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Fmi {
    #[default]
    Two,
    Three,
}

fn fmi_version(text: &str) -> Result<Fmi, String> {
    match text.trim() {
        "2" | "2.0" => Ok(Fmi::Two),
        "3" | "3.0" => Ok(Fmi::Three),
        _ => Err(format!("`{text}`: expected 2 or 3")),
    }
}

/// The FMI 3.0 controller FMUs `--fmi 3` runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Fmi3Controllers {
    Clocked,
    Plain,
}

/// `--step-order`: [`StepOrder`] on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Order {
    PlantFirst,
    ControllerFirst,
}

/// Which controllers to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Controllers {
    Adaptive,
    Pid,
    Both,
}

impl Controllers {
    pub fn runs_adaptive(self) -> bool {
        self != Self::Pid
    }

    pub fn runs_pid(self) -> bool {
        self != Self::Adaptive
    }
}

/// Parsed command line.
#[derive(Debug, Clone, PartialEq)]
struct Options {
    out: PathBuf,
    step: f64,
    t_end: f64,
    controllers: Controllers,
    lambdas: Vec<f64>,
    /// `Kp = Ki = Kd` of each PID run.
    pid_gains: Vec<f64>,
    figures: bool,
    overrides: Vec<Override>,
    native: bool,
    /// Repetitions of `--bench`.
    bench: Option<usize>,
    update_docs: bool,
    sequence: Sequence,
    fmi: Fmi,
    /// What `--fmi 3` runs.
    schedule3: Schedule3,
    fmus: FmuDir,
}

/// Why a command line clap accepted was refused: options that do not go together.
#[derive(Debug, Clone, PartialEq)]
pub enum OptionsError {
    SequenceWithNative,
    FmiWithNative,
    /// An option of `--fmi 3` without it.
    NeedsFmi3(&'static str),
    /// `--sequence` with the clocked 3.0 controllers, which run in Event Mode.
    SequenceWithClocked,
    /// `--step-order` with the plain 3.0 controllers, which run under `--sequence`.
    StepOrderWithPlain,
    LambdaWithoutAdaptive,
    PidGainWithoutPid,
    /// An option that would change the README's fixed plan, given with `--update-docs`.
    NotWithUpdateDocs(&'static str),
}

impl fmt::Display for OptionsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::SequenceWithNative => {
                write!(f, "`--sequence` is the FMU master's; `--native` has none")
            }
            Self::FmiWithNative => {
                write!(f, "`--fmi` chooses the FMUs; `--native` runs none")
            }
            Self::NeedsFmi3(option) => write!(f, "`{option}` needs `--fmi 3`"),
            Self::SequenceWithClocked => write!(
                f,
                "`--sequence` is for the plain controllers (`--fmi3-controllers plain`); the \
                 clocked ones run in Event Mode at their ticks (`--step-order`)"
            ),
            Self::StepOrderWithPlain => write!(
                f,
                "`--step-order` is for the clocked controllers; the plain ones run under \
                 `--sequence`"
            ),
            Self::LambdaWithoutAdaptive => {
                write!(
                    f,
                    "`--lambda` needs the adaptive controller (`--controller pid` has no λ)"
                )
            }
            Self::PidGainWithoutPid => {
                write!(
                    f,
                    "`--pid-gain` needs the PID (`--controller adaptive` has no PID gains)"
                )
            }
            Self::NotWithUpdateDocs(option) => write!(
                f,
                "`{option}` cannot be combined with `--update-docs`, which runs the README's \
                 fixed plan through the FMUs (only `--out` may be given)"
            ),
        }
    }
}

impl Error for OptionsError {}

/// `target/<folder>` of the workspace.
pub fn default_out(folder: &str) -> PathBuf {
    // The xtask crate sits one level below the workspace root.
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap_or(Path::new("."))
        .join("target")
        .join(folder)
}

/// A finite number > 0.
pub fn positive(text: &str) -> Result<f64, String> {
    let value: f64 = text
        .trim()
        .parse()
        .map_err(|_| format!("`{text}` is not a number"))?;
    if value > 0.0 && value.is_finite() {
        Ok(value)
    } else {
        Err(format!("{value} must be finite and > 0"))
    }
}

fn sequence(text: &str) -> Result<Sequence, String> {
    Sequence::ALL
        .into_iter()
        .find(|s| s.name() == text)
        .ok_or_else(|| format!("`{text}`: expected gauss-seidel, set-then-get or jacobi"))
}

fn repetitions(text: &str) -> Result<usize, String> {
    match text.trim().parse::<usize>() {
        Ok(n) if n >= 1 => Ok(n),
        _ => Err(format!("`{text}`: expected a whole number >= 1")),
    }
}

impl TryFrom<ReproduceArgs> for Options {
    type Error = OptionsError;

    fn try_from(args: ReproduceArgs) -> Result<Self, OptionsError> {
        if args.update_docs {
            // The options that change what runs, for `--update-docs` to refuse.
            let given = [
                ("--step", args.step.is_some()),
                ("--t-end", args.t_end.is_some()),
                ("--controller", args.controller.is_some()),
                ("--lambda", !args.lambda.is_empty()),
                ("--pid-gain", !args.pid_gain.is_empty()),
                ("--param", !args.param.is_empty()),
                ("--no-figures", args.no_figures),
                ("--native", args.native),
                ("--fmi", args.fmi.is_some()),
                ("--fmi3-controllers", args.fmi3_controllers.is_some()),
                ("--step-order", args.step_order.is_some()),
                ("--sequence", args.sequence.is_some()),
                ("--bench", args.bench.is_some()),
            ];
            if let Some((option, _)) = given.iter().find(|(_, given)| *given) {
                return Err(OptionsError::NotWithUpdateDocs(option));
            }
        }
        if args.native && args.sequence.is_some() {
            return Err(OptionsError::SequenceWithNative);
        }
        if args.native && args.fmi.is_some() {
            return Err(OptionsError::FmiWithNative);
        }
        let fmi = args.fmi.unwrap_or_default();
        let schedule3 = schedule3(&args, fmi)?;
        let controllers = args.controller.unwrap_or(Controllers::Both);
        if !controllers.runs_adaptive() && !args.lambda.is_empty() {
            return Err(OptionsError::LambdaWithoutAdaptive);
        }
        if !controllers.runs_pid() && !args.pid_gain.is_empty() {
            return Err(OptionsError::PidGainWithoutPid);
        }
        let mut lambdas = args.lambda;
        if lambdas.is_empty() {
            lambdas = PAPER_LAMBDAS.to_vec();
        }
        let mut pid_gains = args.pid_gain;
        if pid_gains.is_empty() {
            pid_gains = vec![PAPER_PID_GAIN];
        }
        // Ascending, each value once: the comparison run at λ = 1 is the study's λ = 1 run.
        for values in [&mut lambdas, &mut pid_gains] {
            values.sort_by(f64::total_cmp);
            values.dedup();
        }
        Ok(Self {
            out: args.out.unwrap_or_else(|| default_out("paper")),
            step: args.step.unwrap_or(1e-4),
            t_end: args.t_end.unwrap_or(10.0),
            controllers,
            lambdas,
            pid_gains,
            figures: !args.no_figures,
            overrides: args.param,
            native: args.native,
            bench: args.bench,
            update_docs: args.update_docs,
            sequence: args.sequence.unwrap_or_default(),
            fmi,
            schedule3,
            fmus: args.fmus,
        })
    }
}

/// What `--fmi 3` runs, from `--fmi3-controllers`, `--step-order` and `--sequence`.
fn schedule3(args: &ReproduceArgs, fmi: Fmi) -> Result<Schedule3, OptionsError> {
    if fmi != Fmi::Three {
        for (option, given) in [
            ("--fmi3-controllers", args.fmi3_controllers.is_some()),
            ("--step-order", args.step_order.is_some()),
        ] {
            if given {
                return Err(OptionsError::NeedsFmi3(option));
            }
        }
    }
    match args.fmi3_controllers.unwrap_or(Fmi3Controllers::Clocked) {
        Fmi3Controllers::Clocked if fmi == Fmi::Three && args.sequence.is_some() => {
            Err(OptionsError::SequenceWithClocked)
        }
        Fmi3Controllers::Clocked => Ok(Schedule3::EventMode(match args.step_order {
            None | Some(Order::PlantFirst) => StepOrder::PlantFirst,
            Some(Order::ControllerFirst) => StepOrder::ControllerFirst,
        })),
        Fmi3Controllers::Plain if args.step_order.is_some() => {
            Err(OptionsError::StepOrderWithPlain)
        }
        Fmi3Controllers::Plain => Ok(Schedule3::Plain(args.sequence.unwrap_or_default())),
    }
}

impl Options {
    /// The runs to make: adaptive ones by ascending λ, then the PIDs by ascending gain (the
    /// README's plan with `--update-docs`).
    fn plan(&self) -> Vec<Experiment> {
        if self.update_docs {
            return readme::plan();
        }
        let mut kinds = Vec::new();
        if self.controllers.runs_adaptive() {
            kinds.extend(
                self.lambdas
                    .iter()
                    .map(|&lambda| RunKind::Adaptive { lambda }),
            );
        }
        if self.controllers.runs_pid() {
            kinds.extend(self.pid_gains.iter().map(|&gain| RunKind::Pid { gain }));
        }
        kinds
            .into_iter()
            .map(|kind| Experiment {
                step: self.step,
                t_end: self.t_end,
                parameters: self.overrides.clone(),
                ..Experiment::paper(kind)
            })
            .collect()
    }

    /// The `--param` values, the last one of each name winning as it does in the runs.
    fn parameters(&self) -> BTreeMap<String, f64> {
        self.overrides
            .iter()
            .map(|o| (o.name.clone(), o.value))
            .collect()
    }
}

/// A run that failed, named.
#[derive(Debug)]
pub struct RunFailed<E> {
    pub label: String,
    pub source: E,
}

impl<E: fmt::Display> fmt::Display for RunFailed<E> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "run `{}` failed: {}", self.label, self.source)
    }
}

impl<E: Error + 'static> Error for RunFailed<E> {
    fn source(&self) -> Option<&(dyn Error + 'static)> {
        Some(&self.source)
    }
}

/// Progress bar resolution (steps per bar).
const BAR_STEPS: u64 = 1000;

/// Runs `plan` through `runner` on as many threads as there are cores, with a bar per run and
/// a line per finished run; results come back in `plan`'s order.
pub fn execute<R: LoopRunner>(
    runner: &R,
    plan: &[Experiment],
) -> Result<Vec<RunRecord>, RunFailed<R::Error>> {
    let bars = MultiProgress::new();
    let style = ProgressStyle::with_template("{prefix:>20} [{bar:40}] {percent:>3}% {elapsed}")
        .expect("the template is a valid literal")
        .progress_chars("=> ");
    let handles: Vec<ProgressBar> = plan
        .iter()
        .map(|experiment| {
            let bar = bars.add(ProgressBar::new(BAR_STEPS).with_style(style.clone()));
            bar.set_prefix(experiment.kind.label());
            bar
        })
        .collect();
    let next = AtomicUsize::new(0);
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(plan.len());
    let work = || {
        let mut done = Vec::new();
        loop {
            let i = next.fetch_add(1, Ordering::Relaxed);
            let Some(experiment) = plan.get(i) else {
                return done;
            };
            let bar = &handles[i];
            let started = Instant::now();
            let record = run_one(runner, experiment, &mut |fraction| {
                bar.set_position((fraction * BAR_STEPS as f64) as u64);
            });
            bar.finish();
            if let Ok(r) = &record {
                let line = format!(
                    "{}  ({:.2} s)",
                    report::one_line(r),
                    seconds(started.elapsed())
                );
                bars.suspend(|| println!("{line}"));
            }
            done.push((i, record));
        }
    };
    let mut results: Vec<_> = std::thread::scope(|scope| {
        let threads: Vec<_> = (0..workers).map(|_| scope.spawn(work)).collect();
        threads
            .into_iter()
            .flat_map(|t| {
                t.join()
                    .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
            })
            .collect()
    });
    let _ = bars.clear();
    results.sort_by_key(|(i, _)| *i);
    results
        .into_iter()
        .map(|(i, record)| {
            record.map_err(|source| RunFailed {
                label: plan[i].kind.label(),
                source,
            })
        })
        .collect()
}

fn seconds(d: Duration) -> f64 {
    d.as_secs_f64()
}

pub fn run(args: ReproduceArgs) -> Result<(), Box<dyn Error>> {
    let options = Options::try_from(args)?;
    if options.native && options.bench.is_none() {
        return reproduce(&NativeLoop, &options);
    }
    match options.fmi {
        Fmi::Two => {
            let mut opened = options.fmus.open()?;
            opened.fmus.set_sequence(options.sequence);
            through_fmus(&opened.fmus, &options)
        }
        Fmi::Three => {
            let mut opened = options.fmus.open3()?;
            opened.fmus.set_schedule(options.schedule3);
            through_fmus(&opened.fmus, &options)
        }
    }
}

/// `--bench` or the experiment through the loaded FMUs.
fn through_fmus<R: LoopRunner>(fmus: &R, options: &Options) -> Result<(), Box<dyn Error>> {
    match options.bench {
        Some(repetitions) => bench(fmus, &options.plan(), repetitions),
        None => reproduce(fmus, options),
    }
}

/// Checks the whole plan, runs it through `runner` and writes the report.
fn reproduce<R: LoopRunner>(runner: &R, options: &Options) -> Result<(), Box<dyn Error>> {
    let started = Instant::now();
    let plan = options.plan();
    for experiment in &plan {
        runner
            .check(experiment)
            .map_err(|e| format!("{}: {e}", experiment.kind.label()))?;
    }
    println!(
        "reproduce: {} runs, step {} s, t_end {} s, through the {}",
        plan.len(),
        options.step,
        options.t_end,
        match runner.through() {
            "fmu" => "FMUs (FMI 2.0 co-simulation)".to_owned(),
            "fmu3" | "fmu3-event-mode" =>
                format!("FMUs (FMI 3.0 co-simulation, {})", options.schedule3.name()),
            _ => "native loop".to_owned(),
        }
    );
    let runs = execute(runner, &plan)?;
    let simulated = started.elapsed();

    std::fs::create_dir_all(&options.out)?;
    report::write_summary(&options.out, &runs, options.parameters())?;
    for r in &runs {
        report::write_trace(&options.out, r)?;
    }
    println!();
    print!("{}", report::table(&runs));
    println!();
    if options.figures {
        let figures = plots::figures(&options.out, &runs)?;
        println!("{} figures", figures.len());
    }
    if options.update_docs {
        for path in readme::update(&options.out, &runs)? {
            println!("updated {}", path.display());
        }
    }
    println!(
        "wrote {} (simulation {:.2} s, total {:.2} s)",
        options.out.display(),
        seconds(simulated),
        seconds(started.elapsed())
    );
    Ok(())
}

/// Median and fastest of `repetitions` timed runs of `experiment` through `runner`.
fn time_runs<R: LoopRunner>(
    runner: &R,
    experiment: &Experiment,
    repetitions: usize,
) -> Result<(Duration, Duration), R::Error> {
    let mut times = Vec::with_capacity(repetitions);
    for _ in 0..repetitions {
        let started = Instant::now();
        std::hint::black_box(runner.run(experiment, &mut |_| {})?);
        times.push(started.elapsed());
    }
    times.sort();
    Ok((times[times.len() / 2], times[0]))
}

/// `--bench`: each planned run through both loops in turn on this thread, timed.
fn bench<R: LoopRunner>(
    fmus: &R,
    plan: &[Experiment],
    repetitions: usize,
) -> Result<(), Box<dyn Error>> {
    println!(
        "bench: median (fastest) of {repetitions} runs each, one thread, {} profile",
        if cfg!(debug_assertions) {
            "dev (numerics at opt-level 3, debug assertions on)"
        } else {
            "release"
        }
    );
    for experiment in plan {
        NativeLoop.check(experiment)?;
        fmus.check(experiment)?;
        let (native, native_best) = time_runs(&NativeLoop, experiment, repetitions)?;
        let (fmu, fmu_best) = time_runs(fmus, experiment, repetitions)?;
        let ms = |d: Duration| d.as_secs_f64() * 1e3;
        println!(
            "{:<20} native {:8.2} ms ({:8.2})   fmu {:8.2} ms ({:8.2})   fmu/native {:.2}",
            experiment.kind.label(),
            ms(native),
            ms(native_best),
            ms(fmu),
            ms(fmu_best),
            fmu.as_secs_f64() / native.as_secs_f64()
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::error::ErrorKind;
    use clap::Parser;
    use hdd_fmi_master::experiment::NativeError;
    use hdd_fmi_master::overrides::OverrideError;
    use hdd_servo_fmu::closed_loop::{ControllerConfig, LoopError};

    /// `reproduce`'s arguments as the xtask's command line takes them.
    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        args: ReproduceArgs,
    }

    /// Why a command line was refused: by clap (its kind and message) or by [`Options`].
    #[derive(Debug, PartialEq)]
    enum Refused {
        Clap(ErrorKind, String),
        Options(OptionsError),
    }

    fn parse(args: &[&str]) -> Result<Options, Refused> {
        let cli = Cli::try_parse_from(std::iter::once("reproduce").chain(args.iter().copied()))
            .map_err(|e| Refused::Clap(e.kind(), e.to_string()))?;
        Options::try_from(cli.args).map_err(Refused::Options)
    }

    /// Refused by clap with `kind`, its message naming every one of `words`.
    fn assert_clap(args: &[&str], kind: ErrorKind, words: &[&str]) {
        match parse(args) {
            Err(Refused::Clap(k, message)) => {
                assert_eq!(k, kind, "{args:?}: {message}");
                for word in words {
                    assert!(message.contains(word), "{args:?}: {word} in {message}");
                }
            }
            other => panic!("{args:?}: expected clap to refuse, got {other:?}"),
        }
    }

    #[test]
    fn the_default_plan_is_the_lambda_study_plus_the_pid_through_the_fmus() {
        let options = parse(&[]).unwrap();
        assert!(!options.native && options.bench.is_none() && !options.update_docs);
        let kinds: Vec<RunKind> = options.plan().into_iter().map(|e| e.kind).collect();
        let mut expected: Vec<RunKind> = PAPER_LAMBDAS
            .iter()
            .map(|&lambda| RunKind::Adaptive { lambda })
            .collect();
        expected.push(RunKind::PAPER_PID);
        assert_eq!(kinds, expected);
        for experiment in options.plan() {
            let config = experiment.loop_config().unwrap();
            assert_eq!(
                (config.step, config.t_end, config.record_interval),
                (1e-4, 10.0, 1e-3)
            );
            if let (RunKind::Adaptive { lambda }, ControllerConfig::Adaptive(p)) =
                (experiment.kind, config.controller)
            {
                assert_eq!(p.lambda, lambda);
            }
        }
    }

    #[test]
    fn options_reach_the_plan() {
        let options = parse(&[
            "--lambda=5,1",
            "--lambda",
            "1",
            "--step",
            "2e-4",
            "--t-end=1",
            "--controller",
            "adaptive",
            "--param",
            "k=20",
            "--no-figures",
            "--native",
            "--bench=3",
            "--out",
            "/tmp/x",
        ])
        .unwrap();
        assert!(!options.figures && options.native);
        assert_eq!(options.bench, Some(3));
        assert_eq!(options.out, PathBuf::from("/tmp/x"));
        let plan = options.plan();
        assert_eq!(plan.len(), 2);
        assert_eq!(plan[0].kind, RunKind::Adaptive { lambda: 1.0 });
        assert_eq!(plan[1].kind, RunKind::Adaptive { lambda: 5.0 });
        assert_eq!((plan[0].step, plan[0].t_end), (2e-4, 1.0));
        let config = plan[1].loop_config().unwrap();
        assert!(matches!(config.controller, ControllerConfig::Adaptive(p) if p.k == 20.0));
        assert_eq!(
            options.parameters(),
            BTreeMap::from([("k".to_owned(), 20.0)])
        );
    }

    #[test]
    fn pid_gains_make_one_pid_run_each_with_kp_ki_kd_set() {
        let options =
            parse(&["--controller=pid", "--pid-gain", "100,30", "--pid-gain=10"]).unwrap();
        let plan = options.plan();
        let kinds: Vec<RunKind> = plan.iter().map(|e| e.kind).collect();
        assert_eq!(kinds, [10.0, 30.0, 100.0].map(|gain| RunKind::Pid { gain }));
        let labels: Vec<String> = kinds.iter().map(RunKind::label).collect();
        assert_eq!(labels, ["pid", "pid_gain30", "pid_gain100"]);
        let ControllerConfig::Pid(p) = plan[2].loop_config().unwrap().controller else {
            panic!("a PID run without a PID");
        };
        assert_eq!([p.kp, p.ki, p.kd], [100.0; 3]);
        // `--param` comes after the gains.
        let options = parse(&["--pid-gain", "30", "--param", "ki=0"]).unwrap();
        let pid = options.plan().pop().unwrap();
        let ControllerConfig::Pid(p) = pid.loop_config().unwrap().controller else {
            panic!("the last run is the PID");
        };
        assert_eq!([p.kp, p.ki, p.kd], [30.0, 0.0, 30.0]);
    }

    #[test]
    fn update_docs_runs_the_readme_plan_and_takes_only_out() {
        let options = parse(&["--update-docs", "--out", "/tmp/x"]).unwrap();
        assert!(options.update_docs && options.figures && !options.native);
        assert_eq!(options.plan(), readme::plan());
        for other in [
            &["--native"][..],
            &["--lambda", "1"],
            &["--pid-gain", "30"],
            &["--controller", "pid"],
            &["--step", "1e-3"],
            &["--t-end", "1"],
            &["--param", "kp=1"],
            &["--no-figures"],
            &["--bench", "1"],
            &["--fmi", "3"],
            &["--fmi3-controllers", "plain"],
            &["--step-order", "plant-first"],
        ] {
            let mut args = vec!["--update-docs"];
            args.extend_from_slice(other);
            assert_eq!(
                parse(&args),
                Err(Refused::Options(OptionsError::NotWithUpdateDocs(other[0]))),
                "{other:?}"
            );
            // In either order.
            args.rotate_left(1);
            assert_eq!(
                parse(&args),
                Err(Refused::Options(OptionsError::NotWithUpdateDocs(other[0])))
            );
        }
    }

    #[test]
    fn fmi_3_runs_the_clocked_controllers_in_event_mode_unless_told_otherwise() {
        let two = parse(&[]).unwrap();
        assert_eq!(two.fmi, Fmi::Two);
        let three = parse(&["--fmi", "3"]).unwrap();
        assert_eq!(
            (three.fmi, three.schedule3),
            (Fmi::Three, Schedule3::EventMode(StepOrder::PlantFirst))
        );
        assert_eq!(three.plan(), two.plan());
        let order = parse(&["--fmi=3", "--step-order", "controller-first"]).unwrap();
        assert_eq!(
            order.schedule3,
            Schedule3::EventMode(StepOrder::ControllerFirst)
        );
        let plain = parse(&["--fmi", "3", "--fmi3-controllers", "plain"]).unwrap();
        assert_eq!(plain.schedule3, Schedule3::Plain(Sequence::GaussSeidel));
        let jacobi = parse(&[
            "--fmi",
            "3",
            "--fmi3-controllers=plain",
            "--sequence",
            "jacobi",
        ])
        .unwrap();
        assert_eq!(jacobi.schedule3, Schedule3::Plain(Sequence::Jacobi));
        for (args, refused) in [
            (&["--fmi", "3", "--native"][..], OptionsError::FmiWithNative),
            (
                &["--fmi3-controllers", "plain"],
                OptionsError::NeedsFmi3("--fmi3-controllers"),
            ),
            (
                &["--fmi", "2", "--step-order", "plant-first"],
                OptionsError::NeedsFmi3("--step-order"),
            ),
            (
                &["--fmi", "3", "--sequence", "jacobi"],
                OptionsError::SequenceWithClocked,
            ),
            (
                &[
                    "--fmi",
                    "3",
                    "--fmi3-controllers",
                    "plain",
                    "--step-order",
                    "plant-first",
                ],
                OptionsError::StepOrderWithPlain,
            ),
        ] {
            assert_eq!(parse(args), Err(Refused::Options(refused)), "{args:?}");
        }
        assert_clap(&["--fmi", "4"], ErrorKind::ValueValidation, &["2 or 3"]);
        assert_clap(
            &["--fmi", "3", "--fmi3-controllers", "both"],
            ErrorKind::InvalidValue,
            &["clocked", "plain"],
        );
    }

    /// The paper's plan (all six runs, shortened to `t_end`) as `reproduce` runs it with the
    /// command line `args`: its records, through the loop `args` picks.
    fn records(args: &[&str], t_end: &str) -> Vec<RunRecord> {
        let packaged = crate::workspace::tests::packaged();
        let dir = packaged.to_str().expect("a UTF-8 path");
        let mut all = vec!["--t-end", t_end, "--fmu-dir", dir];
        all.extend_from_slice(args);
        let options = parse(&all).unwrap();
        let plan = options.plan();
        assert_eq!(plan.len(), 6);
        match (options.native, options.fmi) {
            (true, _) => execute(&NativeLoop, &plan).unwrap(),
            (false, Fmi::Two) => {
                let mut opened = options.fmus.open().unwrap();
                opened.fmus.set_sequence(options.sequence);
                execute(&opened.fmus, &plan).unwrap()
            }
            (false, Fmi::Three) => {
                let mut opened = options.fmus.open3().unwrap();
                opened.fmus.set_schedule(options.schedule3);
                execute(&opened.fmus, &plan).unwrap()
            }
        }
    }

    /// `reproduce --fmi 3` (the clocked controllers in Event Mode, either step order, and the
    /// plain ones) prints the table `reproduce` and `reproduce --native` print, every figure
    /// of merit equal bit for bit, over the paper's full 10 s.
    #[test]
    fn the_table_through_the_fmi_3_fmus_is_the_fmi_2_and_the_native_table() {
        let native = records(&["--native"], "10");
        let table = report::table(&native);
        let fmi2 = records(&[], "10");
        assert_eq!(report::table(&fmi2), table);
        for args in [
            &["--fmi", "3"][..],
            &["--fmi", "3", "--step-order", "controller-first"],
            &["--fmi", "3", "--fmi3-controllers", "plain"],
        ] {
            let runs = records(args, "10");
            assert_eq!(report::table(&runs), table, "{args:?}");
            for (a, b) in native.iter().zip(&runs) {
                assert_eq!(a.kind, b.kind);
                assert_eq!(a.metrics, b.metrics, "{args:?}, {}", a.kind.label());
            }
            let expected = if args.contains(&"plain") {
                "fmu3"
            } else {
                "fmu3-event-mode"
            };
            assert!(runs.iter().all(|r| r.through == expected), "{args:?}");
        }
        // Through the 2.0 FMUs under Jacobi the table changes: the comparison can fail.
        let jacobi = records(&["--sequence", "jacobi"], "10");
        assert_ne!(report::table(&jacobi), table);
    }

    #[test]
    fn the_native_loop_takes_the_initial_estimates() {
        let options = parse(&[
            "--native",
            "--controller=adaptive",
            "--lambda=1",
            "--param",
            "sigma_hat0=0.5",
            "--param",
            "W0=0.1",
        ])
        .unwrap();
        let experiment = &options.plan()[0];
        NativeLoop.check(experiment).unwrap();
        let e = experiment.loop_config().unwrap().initial_estimates;
        assert_eq!((e.sigma_hat, e.weight), (0.5, 0.1));
        // A non-finite estimate is refused before running, by the law's own check.
        let options = parse(&["--controller=adaptive", "--param", "m_hat0=inf"]).unwrap();
        match NativeLoop.check(&options.plan()[0]) {
            Err(NativeError::Loop(LoopError::Parameter(e))) => assert_eq!(e.name, "m_hat0"),
            other => panic!("expected m_hat0 to be refused, got {other:?}"),
        }
    }

    #[test]
    fn bad_command_lines_are_refused() {
        assert_clap(&["--help"], ErrorKind::DisplayHelp, &["--param names: "]);
        assert_clap(&["--bogus"], ErrorKind::UnknownArgument, &["--bogus"]);
        assert_clap(&["--step"], ErrorKind::InvalidValue, &["--step"]);
        assert_clap(&["--step", "-1"], ErrorKind::ValueValidation, &["> 0"]);
        assert_clap(
            &["--t-end", "ten"],
            ErrorKind::ValueValidation,
            &["not a number"],
        );
        assert_clap(
            &["--controller", "lqr"],
            ErrorKind::InvalidValue,
            &["adaptive", "pid", "both"],
        );
        assert_clap(
            &["--sequence", "newton"],
            ErrorKind::ValueValidation,
            &["gauss-seidel", "jacobi"],
        );
        assert_eq!(
            parse(&["--native", "--sequence", "jacobi"]),
            Err(Refused::Options(OptionsError::SequenceWithNative))
        );
        assert_eq!(
            parse(&["--controller", "pid", "--lambda", "2"]),
            Err(Refused::Options(OptionsError::LambdaWithoutAdaptive))
        );
        assert_eq!(
            parse(&["--controller", "adaptive", "--pid-gain", "30"]),
            Err(Refused::Options(OptionsError::PidGainWithoutPid))
        );
        assert_clap(&["--pid-gain", "0"], ErrorKind::ValueValidation, &["> 0"]);
        for n in ["0", "two"] {
            assert_clap(&["--bench", n], ErrorKind::ValueValidation, &[">= 1"]);
        }
        // The reasons `--param` refuses a name reach the user through clap's message.
        assert_clap(
            &["--param", "lambda=2"],
            ErrorKind::ValueValidation,
            &["--lambda"],
        );
        assert_clap(
            &["--param", "external_reference=1"],
            ErrorKind::ValueValidation,
            &["xd, vd, ad"],
        );
        assert_clap(
            &["--param", "k"],
            ErrorKind::ValueValidation,
            &["NAME=VALUE"],
        );
    }

    #[test]
    fn the_native_loop_refuses_unknown_and_out_of_range_parameters_before_running() {
        let options = parse(&["--param", "bogus=1", "--controller", "pid"]).unwrap();
        let unknown = NativeLoop.check(&options.plan()[0]).unwrap_err();
        assert_eq!(
            unknown,
            NativeError::Override(OverrideError::UnknownName("bogus".into()))
        );
        assert!(unknown.to_string().contains("kp"));
        let options = parse(&["--param", "m=-1", "--controller", "pid"]).unwrap();
        match NativeLoop.check(&options.plan()[0]) {
            Err(NativeError::Loop(LoopError::Parameter(e))) => assert_eq!(e.name, "m"),
            other => panic!("expected m to be refused, got {other:?}"),
        }
    }
}

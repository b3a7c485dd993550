//! `cargo xtask reproduce`: the paper's experiment (SPEC §5) — adaptive NN vs PID and the λ study —
//! with its table, `summary.json`, CSV traces and Figs. 1–5.
//!
//! By default the runs go through the packaged FMUs under [`crate::master`]; `--native` runs
//! the plain-Rust loop instead. Both record through the same [`closed_loop::Recorder`].
//! `--update-docs` runs the README's plan ([`crate::readme`]) and rewrites its results.
//!
//! Output files in `--out` (default `target/paper/`): `summary.json`; one trace per run named
//! `adaptive_lambda<λ>.csv` (e.g. `adaptive_lambda1.csv`, `adaptive_lambda0.1.csv`), `pid.csv`
//! (the paper's gains) or `pid_gain<G>.csv`; `fig1_tracking.png` … `fig5_lambda.png`.

use crate::master::{self, FmuLoop, Sequence};
use crate::overrides::{self, known_names, Override, OverrideError};
use crate::package::{fmu_dir, package_fmus};
use crate::plots;
use crate::readme;
use crate::report::{self, RunKind, RunRecord, PAPER_PID_GAIN};
use crate::workspace::target_dir;
use hdd_servo_fmu::adaptive::AdaptiveParams;
use hdd_servo_fmu::closed_loop::{self, ControllerConfig, LoopConfig, LoopError, LoopResult};
use hdd_servo_fmu::pid::PidParams;
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use std::collections::BTreeMap;
use std::error::Error;
use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// The λ values of the paper's Fig. 5.
pub const PAPER_LAMBDAS: [f64; 5] = [0.1, 1.0, 5.0, 10.0, 15.0];

const HELP: &str = "\
cargo xtask reproduce [options]

Runs the paper's experiment (SPEC §5): the adaptive NN controller for each λ of the study (λ = 1
is also the comparison run) and the PID baseline. By default it packages the FMUs and runs them
under the workspace's FMI 2.0 co-simulation master; --native runs the plain-Rust loop. Prints a
table and writes summary.json, one CSV trace per run (adaptive_lambda<λ>.csv, pid.csv for the
paper's PID gains, pid_gain<G>.csv for others) and fig1..fig5 PNGs.

Options:
  --out DIR             output folder (default: target/paper/ in the workspace)
  --step H              communication step (s) (default 1e-4)
  --t-end T             end time (s) (default 10)
  --controller C        adaptive | pid | both (default both)
  --lambda L            λ of the adaptive runs; repeatable or a comma list
                        (default 0.1,1,5,10,15)
  --pid-gain G          Kp = Ki = Kd of the PID runs, one run each; repeatable or a comma
                        list (default 10, the paper's baseline)
  --param NAME=VALUE    set a plant or controller parameter by its FMU variable name, as a
                        start value of whichever FMU has it, after λ and the PID gains
                        (repeatable; e.g. sigma2=0.5, sigma_hat0=0.5). Not `lambda` (use
                        --lambda) nor `external_reference` (the runs track the controllers'
                        internal reference A·sin(ω·t); the master feeds no xd, vd, ad)
  --no-figures          skip the PNGs
  --native              run the native loop instead of the FMUs
  --sequence S          the master's calling sequence: gauss-seidel (the standard's, exact;
                        default) | set-then-get (exact, outside the standard) | jacobi (both
                        FMUs step on the previous outputs: a one-step delay)
  --bench N             time N runs of each planned run through both loops (one thread,
                        median and fastest) and write nothing
  --update-docs         run the README's fixed plan through the FMUs (the λ study, the PID at
                        the paper's gains and at Kp = Ki = Kd = 30, 100, 1000), write the usual
                        outputs, then copy fig1 and fig5 to docs/ and rewrite README.md's
                        results block; only --out may be combined with it
  -h, --help            this text
";

/// Which controllers to run.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Controllers {
    Adaptive,
    Pid,
    Both,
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
}

/// Why the command line was refused.
#[derive(Debug, Clone, PartialEq)]
enum OptionsError {
    Unknown(String),
    MissingValue(&'static str),
    NotANumber {
        option: &'static str,
        text: String,
    },
    NotPositive {
        option: &'static str,
        value: f64,
    },
    Controller(String),
    Sequence(String),
    SequenceWithNative,
    LambdaWithoutAdaptive,
    PidGainWithoutPid,
    Override(OverrideError),
    BenchRepetitions(String),
    /// An option that would change the README's fixed plan, given with `--update-docs`.
    NotWithUpdateDocs(&'static str),
}

impl fmt::Display for OptionsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Unknown(arg) => write!(f, "unknown option `{arg}` (see --help)"),
            Self::MissingValue(option) => write!(f, "`{option}` needs a value"),
            Self::NotANumber { option, text } => write!(f, "`{option} {text}`: not a number"),
            Self::NotPositive { option, value } => write!(f, "`{option} {value}`: must be > 0"),
            Self::Controller(text) => {
                write!(f, "`--controller {text}`: expected adaptive, pid or both")
            }
            Self::Sequence(text) => write!(
                f,
                "`--sequence {text}`: expected gauss-seidel, set-then-get or jacobi"
            ),
            Self::SequenceWithNative => {
                write!(f, "`--sequence` is the FMU master's; `--native` has none")
            }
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
            Self::Override(e) => e.fmt(f),
            Self::BenchRepetitions(text) => {
                write!(f, "`--bench {text}`: expected a whole number >= 1")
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

fn default_out() -> PathBuf {
    // The xtask crate sits one level below the workspace root.
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap_or(Path::new("."))
        .join("target")
        .join("paper")
}

fn positive(option: &'static str, text: &str) -> Result<f64, OptionsError> {
    let value: f64 = text.trim().parse().map_err(|_| OptionsError::NotANumber {
        option,
        text: text.to_owned(),
    })?;
    if value > 0.0 && value.is_finite() {
        Ok(value)
    } else {
        Err(OptionsError::NotPositive { option, value })
    }
}

impl Options {
    /// Parses the arguments after `reproduce`; `None` means `--help` was asked for.
    fn parse(args: &[String]) -> Result<Option<Self>, OptionsError> {
        let mut options = Self {
            out: default_out(),
            step: 1e-4,
            t_end: 10.0,
            controllers: Controllers::Both,
            lambdas: Vec::new(),
            pid_gains: Vec::new(),
            figures: true,
            overrides: Vec::new(),
            native: false,
            bench: None,
            update_docs: false,
            sequence: Sequence::default(),
        };
        // The first option given that changes what runs, for `--update-docs` to refuse.
        let mut changes_the_plan: Option<&'static str> = None;
        let mut args = args.iter();
        while let Some(arg) = args.next() {
            // `--name=value` and `--name value` are both accepted.
            let (name, inline) = match arg.split_once('=') {
                Some((n, v)) if n.starts_with("--") => (n, Some(v.to_owned())),
                _ => (arg.as_str(), None),
            };
            let mut value = |option: &'static str| {
                inline
                    .clone()
                    .or_else(|| args.next().cloned())
                    .ok_or(OptionsError::MissingValue(option))
            };
            let option = match name {
                "-h" | "--help" => return Ok(None),
                "--out" => {
                    options.out = PathBuf::from(value("--out")?);
                    None
                }
                "--update-docs" if inline.is_none() => {
                    options.update_docs = true;
                    None
                }
                "--step" => {
                    options.step = positive("--step", &value("--step")?)?;
                    Some("--step")
                }
                "--t-end" => {
                    options.t_end = positive("--t-end", &value("--t-end")?)?;
                    Some("--t-end")
                }
                "--controller" => {
                    options.controllers = match value("--controller")?.as_str() {
                        "adaptive" => Controllers::Adaptive,
                        "pid" => Controllers::Pid,
                        "both" => Controllers::Both,
                        other => return Err(OptionsError::Controller(other.to_owned())),
                    };
                    Some("--controller")
                }
                "--lambda" => {
                    for text in value("--lambda")?.split(',') {
                        options.lambdas.push(positive("--lambda", text)?);
                    }
                    Some("--lambda")
                }
                "--pid-gain" => {
                    for text in value("--pid-gain")?.split(',') {
                        options.pid_gains.push(positive("--pid-gain", text)?);
                    }
                    Some("--pid-gain")
                }
                "--param" => {
                    let text = value("--param")?;
                    let parsed = Override::parse(&text).map_err(OptionsError::Override)?;
                    options.overrides.push(parsed);
                    Some("--param")
                }
                "--no-figures" if inline.is_none() => {
                    options.figures = false;
                    Some("--no-figures")
                }
                "--native" if inline.is_none() => {
                    options.native = true;
                    Some("--native")
                }
                "--sequence" => {
                    let text = value("--sequence")?;
                    options.sequence = Sequence::ALL
                        .into_iter()
                        .find(|s| s.name() == text)
                        .ok_or(OptionsError::Sequence(text))?;
                    Some("--sequence")
                }
                "--bench" => {
                    let text = value("--bench")?;
                    match text.trim().parse::<usize>() {
                        Ok(n) if n >= 1 => options.bench = Some(n),
                        _ => return Err(OptionsError::BenchRepetitions(text)),
                    }
                    Some("--bench")
                }
                _ => return Err(OptionsError::Unknown(arg.clone())),
            };
            changes_the_plan = changes_the_plan.or(option);
        }
        if options.update_docs {
            if let Some(option) = changes_the_plan {
                return Err(OptionsError::NotWithUpdateDocs(option));
            }
        }
        if options.native && options.sequence != Sequence::default() {
            return Err(OptionsError::SequenceWithNative);
        }
        if options.controllers == Controllers::Pid && !options.lambdas.is_empty() {
            return Err(OptionsError::LambdaWithoutAdaptive);
        }
        if options.controllers == Controllers::Adaptive && !options.pid_gains.is_empty() {
            return Err(OptionsError::PidGainWithoutPid);
        }
        if options.lambdas.is_empty() {
            options.lambdas = PAPER_LAMBDAS.to_vec();
        }
        if options.pid_gains.is_empty() {
            options.pid_gains = vec![PAPER_PID_GAIN];
        }
        // Ascending, each value once: the comparison run at λ = 1 is the study's λ = 1 run.
        for values in [&mut options.lambdas, &mut options.pid_gains] {
            values.sort_by(f64::total_cmp);
            values.dedup();
        }
        Ok(Some(options))
    }

    /// The runs to make: adaptive ones by ascending λ, then the PIDs by ascending gain (the
    /// README's plan with `--update-docs`).
    fn plan(&self) -> Vec<Experiment> {
        if self.update_docs {
            return readme::plan();
        }
        let mut kinds = Vec::new();
        if self.controllers != Controllers::Pid {
            kinds.extend(
                self.lambdas
                    .iter()
                    .map(|&lambda| RunKind::Adaptive { lambda }),
            );
        }
        if self.controllers != Controllers::Adaptive {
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

/// One run of the experiment, in the terms every [`LoopRunner`] takes.
#[derive(Debug, Clone, PartialEq)]
pub struct Experiment {
    pub kind: RunKind,
    /// Communication step (s).
    pub step: f64,
    /// End time (s).
    pub t_end: f64,
    /// Spacing of the recorded trace (s).
    pub record_interval: f64,
    /// `--param` values, applied in order after the defaults, `λ` and the PID gains.
    pub parameters: Vec<Override>,
}

impl Experiment {
    /// SPEC §5 with the defaults of §1–§3 for `kind`.
    pub fn paper(kind: RunKind) -> Self {
        let paper = LoopConfig::paper(ControllerConfig::Pid(PidParams::default()));
        Self {
            kind,
            step: paper.step,
            t_end: paper.t_end,
            record_interval: paper.record_interval,
            parameters: Vec::new(),
        }
    }

    /// The native configuration without the `--param` values: defaults, `λ` or the PID gains,
    /// and the timing (whose `step_count` and `record_stride` every loop samples by).
    pub fn base_config(&self) -> LoopConfig {
        let controller = match self.kind {
            RunKind::Adaptive { lambda } => ControllerConfig::Adaptive(AdaptiveParams {
                lambda,
                ..AdaptiveParams::default()
            }),
            RunKind::Pid { gain } => ControllerConfig::Pid(PidParams {
                kp: gain,
                ki: gain,
                kd: gain,
                ..PidParams::default()
            }),
        };
        LoopConfig {
            step: self.step,
            t_end: self.t_end,
            record_interval: self.record_interval,
            ..LoopConfig::paper(controller)
        }
    }

    /// The native loop's configuration, `--param` values included.
    pub fn loop_config(&self) -> Result<LoopConfig, OverrideError> {
        let mut config = self.base_config();
        for o in &self.parameters {
            o.apply(&mut config)?;
        }
        Ok(config)
    }
}

/// A closed-loop implementation the experiment can be run through: the native loop or the
/// FMUs under the master. Both report through [`closed_loop::Recorder`]'s metrics.
pub trait LoopRunner: Sync {
    type Error: Error + Send + Sync + 'static;

    /// Recorded as `"through"` in `summary.json`.
    fn through(&self) -> &'static str;

    /// Refuses an experiment whose parameters cannot run, without running it.
    fn check(&self, experiment: &Experiment) -> Result<(), Self::Error>;

    fn run(
        &self,
        experiment: &Experiment,
        progress: &mut dyn FnMut(f64),
    ) -> Result<LoopResult, Self::Error>;
}

/// Why a native run was refused or failed.
#[derive(Debug, Clone, PartialEq)]
pub enum NativeError {
    Override(OverrideError),
    Loop(LoopError),
}

impl fmt::Display for NativeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Override(e) => e.fmt(f),
            Self::Loop(e) => e.fmt(f),
        }
    }
}

impl Error for NativeError {
    fn source(&self) -> Option<&(dyn Error + 'static)> {
        match self {
            Self::Override(e) => Some(e),
            Self::Loop(e) => Some(e),
        }
    }
}

/// [`closed_loop::run`], the plain-Rust loop.
pub struct NativeLoop;

impl LoopRunner for NativeLoop {
    type Error = NativeError;

    fn through(&self) -> &'static str {
        "native"
    }

    fn check(&self, experiment: &Experiment) -> Result<(), NativeError> {
        let config = experiment.loop_config().map_err(NativeError::Override)?;
        closed_loop::validate(&config).map_err(|e| NativeError::Loop(e.into()))
    }

    fn run(
        &self,
        experiment: &Experiment,
        progress: &mut dyn FnMut(f64),
    ) -> Result<LoopResult, NativeError> {
        let config = experiment.loop_config().map_err(NativeError::Override)?;
        closed_loop::run(&config, progress).map_err(NativeError::Loop)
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

/// Runs one experiment through `runner` into the record the report takes.
pub fn run_one<R: LoopRunner>(
    runner: &R,
    experiment: &Experiment,
    progress: &mut dyn FnMut(f64),
) -> Result<RunRecord, R::Error> {
    let LoopResult { metrics, trace } = runner.run(experiment, progress)?;
    Ok(RunRecord {
        kind: experiment.kind,
        through: runner.through(),
        step: experiment.step,
        t_end: experiment.t_end,
        metrics,
        trace,
    })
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

pub fn run(args: &[String]) -> Result<(), Box<dyn Error>> {
    let Some(options) = Options::parse(args)? else {
        let names: Vec<String> = master::generated_parameter_names()
            .into_iter()
            .filter(|name| overrides::settable(name))
            .collect();
        print!(
            "{HELP}\n--param names: {}\n--param names with --native: {}\n",
            names.join(", "),
            known_names()
        );
        return Ok(());
    };
    if options.native && options.bench.is_none() {
        return reproduce(&NativeLoop, &options);
    }
    package_fmus()?;
    let fmus = FmuLoop::open(&fmu_dir(), &target_dir().join("fmu-unpacked"))?
        .with_sequence(options.sequence);
    match options.bench {
        Some(repetitions) => bench(&fmus, &options.plan(), repetitions),
        None => reproduce(&fmus, &options),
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
            "fmu" => "FMUs (FMI 2.0 co-simulation)",
            _ => "native loop",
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
fn bench(fmus: &FmuLoop, plan: &[Experiment], repetitions: usize) -> Result<(), Box<dyn Error>> {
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

    fn parse(args: &[&str]) -> Result<Option<Options>, OptionsError> {
        let args: Vec<String> = args.iter().map(|s| s.to_string()).collect();
        Options::parse(&args)
    }

    #[test]
    fn the_default_plan_is_the_lambda_study_plus_the_pid_through_the_fmus() {
        let options = parse(&[]).unwrap().unwrap();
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
        .unwrap()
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
        let options = parse(&["--controller=pid", "--pid-gain", "100,30", "--pid-gain=10"])
            .unwrap()
            .unwrap();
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
        let options = parse(&["--pid-gain", "30", "--param", "ki=0"])
            .unwrap()
            .unwrap();
        let pid = options.plan().pop().unwrap();
        let ControllerConfig::Pid(p) = pid.loop_config().unwrap().controller else {
            panic!("the last run is the PID");
        };
        assert_eq!([p.kp, p.ki, p.kd], [30.0, 0.0, 30.0]);
    }

    #[test]
    fn update_docs_runs_the_readme_plan_and_takes_only_out() {
        let options = parse(&["--update-docs", "--out", "/tmp/x"])
            .unwrap()
            .unwrap();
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
        ] {
            let mut args = vec!["--update-docs"];
            args.extend_from_slice(other);
            assert_eq!(
                parse(&args),
                Err(OptionsError::NotWithUpdateDocs(other[0])),
                "{other:?}"
            );
            // In either order.
            args.rotate_left(1);
            assert_eq!(parse(&args), Err(OptionsError::NotWithUpdateDocs(other[0])));
        }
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
        .unwrap()
        .unwrap();
        let experiment = &options.plan()[0];
        NativeLoop.check(experiment).unwrap();
        let e = experiment.loop_config().unwrap().initial_estimates;
        assert_eq!((e.sigma_hat, e.weight), (0.5, 0.1));
        // A non-finite estimate is refused before running, by the law's own check.
        let options = parse(&["--controller=adaptive", "--param", "m_hat0=inf"])
            .unwrap()
            .unwrap();
        match NativeLoop.check(&options.plan()[0]) {
            Err(NativeError::Loop(LoopError::Parameter(e))) => assert_eq!(e.name, "m_hat0"),
            other => panic!("expected m_hat0 to be refused, got {other:?}"),
        }
    }

    #[test]
    fn bad_command_lines_are_refused() {
        assert_eq!(parse(&["--help"]), Ok(None));
        assert!(matches!(parse(&["--bogus"]), Err(OptionsError::Unknown(_))));
        assert!(matches!(
            parse(&["--step"]),
            Err(OptionsError::MissingValue(_))
        ));
        assert!(matches!(
            parse(&["--step", "-1"]),
            Err(OptionsError::NotPositive { .. })
        ));
        assert!(matches!(
            parse(&["--t-end", "ten"]),
            Err(OptionsError::NotANumber { .. })
        ));
        assert!(matches!(
            parse(&["--controller", "lqr"]),
            Err(OptionsError::Controller(_))
        ));
        assert_eq!(
            parse(&["--controller", "pid", "--lambda", "2"]),
            Err(OptionsError::LambdaWithoutAdaptive)
        );
        assert_eq!(
            parse(&["--controller", "adaptive", "--pid-gain", "30"]),
            Err(OptionsError::PidGainWithoutPid)
        );
        assert!(matches!(
            parse(&["--pid-gain", "0"]),
            Err(OptionsError::NotPositive { .. })
        ));
        for n in ["0", "two"] {
            assert_eq!(
                parse(&["--bench", n]),
                Err(OptionsError::BenchRepetitions(n.to_owned()))
            );
        }
        assert!(matches!(
            parse(&["--param", "lambda=2"]),
            Err(OptionsError::Override(OverrideError::UseOption { .. }))
        ));
        let external = parse(&["--param", "external_reference=1"]).unwrap_err();
        assert!(matches!(
            external,
            OptionsError::Override(OverrideError::Unsupported { .. })
        ));
        assert!(external.to_string().contains("xd, vd, ad"), "{external}");
    }

    #[test]
    fn the_native_loop_refuses_unknown_and_out_of_range_parameters_before_running() {
        let options = parse(&["--param", "bogus=1", "--controller", "pid"])
            .unwrap()
            .unwrap();
        let unknown = NativeLoop.check(&options.plan()[0]).unwrap_err();
        assert_eq!(
            unknown,
            NativeError::Override(OverrideError::UnknownName("bogus".into()))
        );
        assert!(unknown.to_string().contains("kp"));
        let options = parse(&["--param", "m=-1", "--controller", "pid"])
            .unwrap()
            .unwrap();
        match NativeLoop.check(&options.plan()[0]) {
            Err(NativeError::Loop(LoopError::Parameter(e))) => assert_eq!(e.name, "m"),
            other => panic!("expected m to be refused, got {other:?}"),
        }
    }
}

//! `cargo xtask reproduce`: the paper's experiment (SPEC §5) — adaptive NN vs PID and the λ study —
//! with its table, `summary.json`, CSV traces and Figs. 1–5.
//!
//! Output files in `--out` (default `target/paper/`): `summary.json`; one trace per run named
//! `adaptive_lambda<λ>.csv` (e.g. `adaptive_lambda1.csv`, `adaptive_lambda0.1.csv`) or `pid.csv`;
//! `fig1_tracking.png` … `fig5_lambda.png`.

use crate::overrides::{known_names, Override, OverrideError};
use crate::plots;
use crate::report::{self, RunKind, RunRecord};
use hdd_servo_fmu::adaptive::{AdaptiveController, AdaptiveParams};
use hdd_servo_fmu::closed_loop::{self, ControllerConfig, LoopConfig, LoopError, LoopResult};
use hdd_servo_fmu::params::ParameterError;
use hdd_servo_fmu::pid::{PidController, PidParams};
use hdd_servo_fmu::plant::Plant;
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

Runs the paper's experiment (SPEC §5) through the native closed loop: the adaptive NN controller
for each λ of the study (λ = 1 is also the comparison run) and the PID baseline. Prints a table and
writes summary.json, one CSV trace per run (adaptive_lambda<λ>.csv, pid.csv) and fig1..fig5 PNGs.

Options:
  --out DIR             output folder (default: target/paper/ in the workspace)
  --step H              communication step [s] (default 1e-4)
  --t-end T             end time [s] (default 10)
  --controller C        adaptive | pid | both (default both)
  --lambda L            λ of the adaptive runs; repeatable or a comma list
                        (default 0.1,1,5,10,15)
  --param NAME=VALUE    set a plant or controller parameter by its FMU variable name
                        (repeatable; e.g. kp=50, sigma2=0.5)
  --no-figures          skip the PNGs
  --native              run the native loop (currently the only mode)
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
    figures: bool,
    overrides: Vec<Override>,
}

/// Why the command line was refused.
#[derive(Debug, Clone, PartialEq)]
enum OptionsError {
    Unknown(String),
    MissingValue(&'static str),
    NotANumber { option: &'static str, text: String },
    NotPositive { option: &'static str, value: f64 },
    Controller(String),
    LambdaWithoutAdaptive,
    Override(OverrideError),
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
            Self::LambdaWithoutAdaptive => {
                write!(
                    f,
                    "`--lambda` needs the adaptive controller (`--controller pid` has no λ)"
                )
            }
            Self::Override(e) => e.fmt(f),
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
            figures: true,
            overrides: Vec::new(),
        };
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
            match name {
                "-h" | "--help" => return Ok(None),
                "--out" => options.out = PathBuf::from(value("--out")?),
                "--step" => options.step = positive("--step", &value("--step")?)?,
                "--t-end" => options.t_end = positive("--t-end", &value("--t-end")?)?,
                "--controller" => {
                    options.controllers = match value("--controller")?.as_str() {
                        "adaptive" => Controllers::Adaptive,
                        "pid" => Controllers::Pid,
                        "both" => Controllers::Both,
                        other => return Err(OptionsError::Controller(other.to_owned())),
                    }
                }
                "--lambda" => {
                    for text in value("--lambda")?.split(',') {
                        options.lambdas.push(positive("--lambda", text)?);
                    }
                }
                "--param" => {
                    let text = value("--param")?;
                    let parsed = Override::parse(&text).map_err(OptionsError::Override)?;
                    options.overrides.push(parsed);
                }
                "--no-figures" if inline.is_none() => options.figures = false,
                "--native" if inline.is_none() => {}
                _ => return Err(OptionsError::Unknown(arg.clone())),
            }
        }
        if options.controllers == Controllers::Pid && !options.lambdas.is_empty() {
            return Err(OptionsError::LambdaWithoutAdaptive);
        }
        if options.lambdas.is_empty() {
            options.lambdas = PAPER_LAMBDAS.to_vec();
        }
        // Ascending, each λ once: the comparison run at λ = 1 is the study's λ = 1 run.
        options.lambdas.sort_by(f64::total_cmp);
        options.lambdas.dedup();
        Ok(Some(options))
    }

    /// The runs to make, adaptive ones by ascending λ and then the PID.
    fn plan(&self) -> Vec<(RunKind, LoopConfig)> {
        let mut kinds = Vec::new();
        if self.controllers != Controllers::Pid {
            kinds.extend(
                self.lambdas
                    .iter()
                    .map(|&lambda| RunKind::Adaptive { lambda }),
            );
        }
        if self.controllers != Controllers::Adaptive {
            kinds.push(RunKind::Pid);
        }
        kinds
            .into_iter()
            .map(|kind| {
                let controller = match kind {
                    RunKind::Adaptive { lambda } => ControllerConfig::Adaptive(AdaptiveParams {
                        lambda,
                        ..AdaptiveParams::default()
                    }),
                    RunKind::Pid => ControllerConfig::Pid(PidParams::default()),
                };
                let mut config = LoopConfig {
                    step: self.step,
                    t_end: self.t_end,
                    ..LoopConfig::paper(controller)
                };
                for o in &self.overrides {
                    o.apply(&mut config);
                }
                (kind, config)
            })
            .collect()
    }

    /// The `--param` values, the last one of each name winning as it does in the runs.
    fn parameters(&self) -> BTreeMap<&'static str, f64> {
        self.overrides.iter().map(|o| (o.name(), o.value)).collect()
    }
}

/// Checks every parameter of `config` by building its models once, before any run starts.
fn validate(config: &LoopConfig) -> Result<(), ParameterError> {
    Plant::new(config.plant, config.initial_state)?;
    match config.controller {
        ControllerConfig::Adaptive(p) => {
            AdaptiveController::with_zero_estimates(p, config.reference).map(drop)
        }
        ControllerConfig::Pid(p) => PidController::new(p, config.reference).map(drop),
    }
}

/// A closed-loop implementation the experiment can be run through: the native loop now, the
/// FMUs under an FMI master later. Both report through [`closed_loop::Recorder`]'s metrics.
pub trait LoopRunner: Sync {
    type Error: Error + Send + Sync + 'static;

    /// Recorded as `"through"` in `summary.json`.
    fn through(&self) -> &'static str;

    fn run(
        &self,
        config: &LoopConfig,
        progress: &mut dyn FnMut(f64),
    ) -> Result<LoopResult, Self::Error>;
}

/// [`closed_loop::run`], the plain-Rust loop.
pub struct NativeLoop;

impl LoopRunner for NativeLoop {
    type Error = LoopError;

    fn through(&self) -> &'static str {
        "native"
    }

    fn run(
        &self,
        config: &LoopConfig,
        progress: &mut dyn FnMut(f64),
    ) -> Result<LoopResult, LoopError> {
        closed_loop::run(config, progress)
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
    plan: &[(RunKind, LoopConfig)],
) -> Result<Vec<RunRecord>, RunFailed<R::Error>> {
    let bars = MultiProgress::new();
    let style = ProgressStyle::with_template("{prefix:>20} [{bar:40}] {percent:>3}% {elapsed}")
        .expect("the template is a valid literal")
        .progress_chars("=> ");
    let handles: Vec<ProgressBar> = plan
        .iter()
        .map(|(kind, _)| {
            let bar = bars.add(ProgressBar::new(BAR_STEPS).with_style(style.clone()));
            bar.set_prefix(kind.label());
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
            let Some((kind, config)) = plan.get(i) else {
                return done;
            };
            let bar = &handles[i];
            let started = Instant::now();
            let result = runner.run(config, &mut |fraction| {
                bar.set_position((fraction * BAR_STEPS as f64) as u64);
            });
            bar.finish();
            let record = result.map(|LoopResult { metrics, trace }| RunRecord {
                kind: *kind,
                through: runner.through(),
                step: config.step,
                t_end: config.t_end,
                metrics,
                trace,
            });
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
                label: plan[i].0.label(),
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
        print!("{HELP}\n--param names: {}\n", known_names());
        return Ok(());
    };
    let started = Instant::now();
    let plan = options.plan();
    for (kind, config) in &plan {
        validate(config).map_err(|e| format!("{}: {e}", kind.label()))?;
    }
    println!(
        "reproduce: {} runs, step {} s, t_end {} s, through the native loop",
        plan.len(),
        options.step,
        options.t_end
    );
    let runs = execute(&NativeLoop, &plan)?;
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
    println!(
        "wrote {} (simulation {:.2} s, total {:.2} s)",
        options.out.display(),
        seconds(simulated),
        seconds(started.elapsed())
    );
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
    fn the_default_plan_is_the_lambda_study_plus_the_pid() {
        let options = parse(&[]).unwrap().unwrap();
        let kinds: Vec<RunKind> = options.plan().into_iter().map(|(k, _)| k).collect();
        let mut expected: Vec<RunKind> = PAPER_LAMBDAS
            .iter()
            .map(|&lambda| RunKind::Adaptive { lambda })
            .collect();
        expected.push(RunKind::Pid);
        assert_eq!(kinds, expected);
        for (kind, config) in options.plan() {
            assert_eq!((config.step, config.t_end), (1e-4, 10.0));
            if let (RunKind::Adaptive { lambda }, ControllerConfig::Adaptive(p)) =
                (kind, config.controller)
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
            "--out",
            "/tmp/x",
        ])
        .unwrap()
        .unwrap();
        assert!(!options.figures);
        assert_eq!(options.out, PathBuf::from("/tmp/x"));
        let plan = options.plan();
        assert_eq!(plan.len(), 2);
        assert_eq!(plan[0].0, RunKind::Adaptive { lambda: 1.0 });
        assert_eq!(plan[1].0, RunKind::Adaptive { lambda: 5.0 });
        assert_eq!((plan[0].1.step, plan[0].1.t_end), (2e-4, 1.0));
        assert!(matches!(plan[1].1.controller, ControllerConfig::Adaptive(p) if p.k == 20.0));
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
        let unknown = parse(&["--param", "bogus=1"]).unwrap_err().to_string();
        assert!(unknown.contains("`bogus`") && unknown.contains("kp"));
    }

    #[test]
    fn an_out_of_range_parameter_is_caught_before_running() {
        let options = parse(&["--param", "m=-1", "--controller", "pid"])
            .unwrap()
            .unwrap();
        let (_, config) = &options.plan()[0];
        let e = validate(config).unwrap_err();
        assert_eq!(e.name, "m");
    }
}

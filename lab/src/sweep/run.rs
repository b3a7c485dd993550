//! `cargo xtask sweep`: every sample of a design through the packaged FMUs under the master, on
//! all cores (rayon), into the files of [`super::write_samples`] and [`super::write_results`].

use super::design::{Controller, Design, DesignError, Method, ParamSpread, Plan, Sample};
use super::docs;
use super::records::{ResultRow, RunSettings};
use super::{write_results, write_samples, Written};
use crate::reproduce::{default_out, positive, Controllers};
use crate::workspace::FmuDir;
use hdd_fmi_master::experiment::{Experiment, LoopRunner, RunKind};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use std::error::Error;
use std::path::PathBuf;
use std::time::Instant;

/// `--method`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MethodArg {
    /// Monte Carlo: independent draws
    Mc,
    /// Latin hypercube: one sample in each equal-probability stratum of every parameter
    Lhs,
}

/// `cargo xtask sweep`'s command line.
#[derive(Debug, Clone, clap::Args)]
#[command(
    about = "A population of drives through the packaged FMUs: both controllers on every sample, on all cores",
    after_help = "Without --spread or --design: the default design (README, \"Robustness across \
drives\"): sigma0, sigma1, sigma2, fc, fs, vs ±30 %, m ±20 %, d_amp 0..0.3, uniform, Latin \
hypercube, 1000 samples, seed 1, 10 s at 1e-4 s, λ = 1. Options given beside --design override \
the file's values. Writes samples.csv, design.json, results.csv, summary.json and \
sweep_rms_ecdf.png, sweep_rms_vs_parameter.png into --out."
)]
pub struct SweepArgs {
    /// A swept parameter: NAME=±30% (uniform), NAME=normal:σ=10% (normal truncated to the
    /// parameter's valid range) or NAME=a..b (uniform on [a, b]); repeatable. Replaces the
    /// design's spreads
    #[arg(long, value_name = "NAME=SPREAD", value_parser = ParamSpread::parse)]
    spread: Vec<ParamSpread>,
    /// A TOML design file (examples/sweep_design.toml is the default design)
    #[arg(long, value_name = "FILE.toml")]
    design: Option<PathBuf>,
    /// How the sample points are placed [default: lhs]
    #[arg(long, value_enum)]
    method: Option<MethodArg>,
    /// Number of drives [default: 1000]
    #[arg(long, value_name = "N")]
    samples: Option<usize>,
    /// Seed of the sample design [default: 1]
    #[arg(long, value_name = "S")]
    seed: Option<u64>,
    /// End time (s) [default: 10]
    #[arg(long, value_name = "T", value_parser = positive, allow_negative_numbers = true)]
    t_end: Option<f64>,
    /// Communication step (s) [default: 1e-4]
    #[arg(long, value_name = "H", value_parser = positive, allow_negative_numbers = true)]
    step: Option<f64>,
    /// Which controllers run on every drive; both are paired on the same drives [default: both]
    #[arg(long, value_enum, value_name = "C")]
    controller: Option<Controllers>,
    /// λ of the adaptive law [default: 1]
    #[arg(long, value_name = "L", value_parser = positive, allow_negative_numbers = true)]
    lambda: Option<f64>,
    /// Output folder [default: target/sweep/ in the workspace]
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Run these runs of `cargo xtask ablation` on every drive instead of the two controllers
    /// (a comma list: full, no-network, …, pid-tuned), paired, into variants.csv, variants.json
    /// and variants_rms_ecdf.png
    #[arg(long, value_enum, value_name = "V", value_delimiter = ',')]
    variant: Vec<crate::ablation::Variant>,
    /// Copy summary.json and the figures to docs/ and rewrite README.md's "Robustness across
    /// drives" block (the default design only)
    #[arg(long)]
    update_docs: bool,
    /// Write the wall time of the runs (without the files and figures) as JSON: samples,
    /// threads, seconds, samples per second per thread
    #[arg(long, value_name = "FILE.json")]
    timing: Option<PathBuf>,
    #[command(flatten)]
    fmus: FmuDir,
}

impl SweepArgs {
    /// The design the options describe: the file's (or the default), with the options on top.
    pub fn design(&self) -> Result<Design, DesignError> {
        let mut design = match &self.design {
            Some(path) => Design::load(path)?,
            None => Design::default(),
        };
        if !self.spread.is_empty() {
            design.spread = self.spread.clone();
        }
        if let Some(method) = self.method {
            design.method = match method {
                MethodArg::Mc => Method::MonteCarlo,
                MethodArg::Lhs => Method::LatinHypercube,
            };
        }
        design.samples = self.samples.unwrap_or(design.samples);
        design.seed = self.seed.unwrap_or(design.seed);
        design.t_end = self.t_end.unwrap_or(design.t_end);
        design.step = self.step.unwrap_or(design.step);
        design.lambda = self.lambda.unwrap_or(design.lambda);
        if let Some(controllers) = self.controller {
            design.controllers = [
                (Controller::Adaptive, controllers.runs_adaptive()),
                (Controller::Pid, controllers.runs_pid()),
            ]
            .into_iter()
            .filter_map(|(c, runs)| runs.then_some(c))
            .collect();
        }
        Ok(design)
    }
}

/// The experiment of one sample under one controller: the design's timing, λ or the paper's
/// PID gains, the sample's values as start values; no trace beyond the first and last samples.
pub(crate) fn experiment(
    design: &Design,
    plan: &Plan,
    sample: &Sample,
    controller: Controller,
) -> Experiment {
    let kind = match controller {
        Controller::Adaptive => RunKind::Adaptive {
            lambda: design.lambda,
        },
        Controller::Pid => RunKind::PAPER_PID,
    };
    Experiment {
        step: design.step,
        t_end: design.t_end,
        record_interval: design.t_end,
        parameters: plan.overrides(sample),
        ..Experiment::paper(kind)
    }
}

/// Runs every sample under every controller of `design` on the current rayon pool. A run that
/// fails is a row with the master's reason (the FMU's logged message); rows come back in
/// sample and controller order, whatever the pool's size.
pub fn run_samples<R: LoopRunner>(
    runner: &R,
    design: &Design,
    plan: &Plan,
    samples: &[Sample],
    progress: &ProgressBar,
) -> Vec<ResultRow> {
    samples
        .par_iter()
        .flat_map_iter(|sample| {
            let rows: Vec<ResultRow> = design
                .controllers
                .iter()
                .map(|&controller| {
                    let e = experiment(design, plan, sample, controller);
                    match runner.run(&e, &mut |_| {}) {
                        Ok(result) => ResultRow::ok(sample.index, controller, &result.metrics),
                        Err(reason) => {
                            ResultRow::failed(sample.index, controller, reason.to_string())
                        }
                    }
                })
                .collect();
            progress.inc(1);
            rows
        })
        .collect()
}

/// The whole sweep of `design` through `runner` into `out`: samples.csv and design.json, the
/// runs, then results.csv, summary.json and the figures; with the runs' wall time.
pub fn sweep<R: LoopRunner>(
    runner: &R,
    design: &Design,
    out: &std::path::Path,
    progress: &ProgressBar,
) -> Result<(Written, Timing), Box<dyn Error>> {
    let plan = design.plan()?;
    let samples = plan.samples();
    write_samples(out, design, &plan, &samples)?;
    let (started, cpu_before) = (Instant::now(), cpu_seconds());
    let rows = run_samples(runner, design, &plan, &samples, progress);
    let timing = Timing::of(samples.len(), started.elapsed(), cpu_seconds() - cpu_before);
    let names: Vec<String> = plan.names().iter().map(|n| n.to_string()).collect();
    let written = write_results(out, RunSettings::of(design), &names, &samples, rows)?;
    Ok((written, timing))
}

/// The wall and CPU time of a sweep's runs on the current rayon pool (`--timing`, which `cargo
/// xtask bench` reads for its row "sweep, samples per second per core").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timing {
    pub samples: usize,
    pub threads: usize,
    pub seconds: f64,
    /// The process's CPU time over the runs, all threads: what a core spent, whatever share of
    /// it a loaded machine gave this process.
    pub cpu_seconds: f64,
}

impl Timing {
    fn of(samples: usize, wall: std::time::Duration, cpu_seconds: f64) -> Self {
        Self {
            samples,
            threads: rayon::current_num_threads(),
            seconds: wall.as_secs_f64(),
            cpu_seconds,
        }
    }

    pub fn per_thread(&self) -> f64 {
        self.samples as f64 / (self.seconds * self.threads as f64)
    }

    pub fn per_cpu_second(&self) -> f64 {
        self.samples as f64 / self.cpu_seconds
    }

    fn write(&self, path: &std::path::Path) -> Result<(), Box<dyn Error>> {
        let json = serde_json::json!({
            "samples": self.samples,
            "threads": self.threads,
            "seconds": self.seconds,
            "samples_per_second_per_thread": self.per_thread(),
            "cpu_seconds": self.cpu_seconds,
            "samples_per_cpu_second": self.per_cpu_second(),
        });
        std::fs::write(path, format!("{json:#}\n"))
            .map_err(|e| format!("{}: {e}", path.display()).into())
    }
}

/// The CPU time this process has used so far, user and system, over all its threads.
fn cpu_seconds() -> f64 {
    let mut usage = std::mem::MaybeUninit::<libc::rusage>::uninit();
    // SAFETY: `getrusage` writes a whole `rusage` through the pointer, which points at one; it
    // fails only for an unknown `who`, and RUSAGE_SELF is known.
    let status = unsafe { libc::getrusage(libc::RUSAGE_SELF, usage.as_mut_ptr()) };
    assert_eq!(status, 0, "getrusage(RUSAGE_SELF) cannot fail");
    // SAFETY: a successful `getrusage` has written the whole struct.
    let usage = unsafe { usage.assume_init() };
    let seconds = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    seconds(usage.ru_utime) + seconds(usage.ru_stime)
}

/// A bar counting samples, with their rate and the time left.
fn progress_bar(samples: usize) -> ProgressBar {
    let style = ProgressStyle::with_template(
        "{prefix} [{bar:40}] {pos}/{len} samples  {per_sec}  {elapsed} elapsed, {eta} left",
    )
    .expect("the template is a valid literal")
    .progress_chars("=> ");
    let bar = ProgressBar::new(samples as u64).with_style(style);
    bar.set_prefix("sweep");
    bar
}

pub fn run(args: SweepArgs) -> Result<(), Box<dyn Error>> {
    let design = args.design()?;
    if args.update_docs && design != Design::default() {
        return Err(
            "`--update-docs` writes the README's default design only: give no other \
                    option than --out (or options equal to the defaults)"
                .into(),
        );
    }
    // Refused before the FMUs are built.
    design.plan()?;
    let out = args.out.clone().unwrap_or_else(|| default_out("sweep"));
    if !args.variant.is_empty() {
        return crate::ablation_sweep::run(
            &design,
            &args.variant,
            &out,
            args.update_docs,
            &args.fmus,
        );
    }
    let opened = args.fmus.open()?;
    let threads = rayon::current_num_threads();
    println!(
        "sweep: {} samples × {} controllers, {} s at {} s, {threads} threads",
        design.samples,
        design.controllers.len(),
        design.t_end,
        design.step
    );
    let bar = progress_bar(design.samples);
    let started = Instant::now();
    let (written, runs) = sweep(&opened.fmus, &design, &out, &bar)?;
    bar.finish_and_clear();
    let wall = started.elapsed().as_secs_f64();
    print!("{}", docs::table(&docs::DocSummary::of(&written.summary)?));
    println!(
        "{} samples in {wall:.1} s on {threads} threads ({:.1} s of runs: {:.2} samples/s per thread)",
        design.samples,
        runs.seconds,
        runs.per_thread()
    );
    if let Some(path) = &args.timing {
        runs.write(path)?;
    }
    for f in &written.files {
        println!("wrote {}", f.display());
    }
    if args.update_docs {
        for path in docs::update(&out)? {
            println!("updated {}", path.display());
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    //! The sweep through the packaged FMUs (packaged once per test process).

    use super::*;
    use crate::sweep::design::tests::design;
    use crate::sweep::records::{read_results, Status};
    use clap::Parser;
    use hdd_fmi_master::FmuLoop;

    fn fmus(test: &str) -> FmuLoop {
        let dir = std::env::temp_dir().join(format!("sweep-fmus-{test}-{}", std::process::id()));
        FmuLoop::open(&crate::workspace::tests::packaged(), &dir).unwrap()
    }

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("sweep-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn the_same_seed_gives_the_same_files_on_one_and_on_two_threads() {
        let fmus = fmus("threads");
        let design = Design {
            samples: 12,
            t_end: 0.05,
            ..Design::default()
        };
        let dirs = [scratch("one-thread"), scratch("two-threads")];
        for (threads, dir) in [1, 2].into_iter().zip(&dirs) {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                sweep(&fmus, &design, dir, &ProgressBar::hidden())
                    .map(|(_, timing)| assert_eq!((timing.samples, timing.threads), (12, threads)))
                    .map_err(|e| e.to_string())
            })
            .unwrap();
        }
        let files = [
            "samples.csv",
            "design.json",
            "results.csv",
            "summary.json",
            "sweep_rms_ecdf.png",
            "sweep_rms_vs_parameter.png",
        ];
        for name in files {
            let [a, b] = [&dirs[0], &dirs[1]].map(|d| std::fs::read(d.join(name)).unwrap());
            assert!(a == b, "{name} differs between one and two threads");
        }
        let rows = read_results(&dirs[0].join("results.csv")).unwrap();
        assert_eq!(rows.len(), 24);
        let order: Vec<(usize, Controller)> =
            rows.iter().map(|r| (r.sample, r.controller)).collect();
        let expected: Vec<(usize, Controller)> = (0..12)
            .flat_map(|i| [(i, Controller::Adaptive), (i, Controller::Pid)])
            .collect();
        assert_eq!(order, expected);
        // Every finished run is a real one: a positive, finite RMS error.
        for r in rows.iter().filter(|r| r.status == Status::Ok) {
            assert!(
                r.rms_error.is_some_and(|e| e > 0.0 && e.is_finite()),
                "{r:?}"
            );
        }
        for dir in dirs {
            std::fs::remove_dir_all(dir).unwrap();
        }
    }

    #[test]
    fn a_drive_the_fmu_refuses_is_a_row_with_the_fmus_message() {
        let fmus = fmus("refused");
        let design = Design {
            t_end: 0.05,
            ..design(Method::MonteCarlo, 3, &["m=±20%", "fc=±30%", "fs=±30%"])
        };
        let plan = design.plan().unwrap();
        // fc > fs (refused when the plant leaves initialization), m < 0 (refused by
        // fmi2SetReal; outside any design, so made by hand), and a drive that runs.
        let samples = [
            Sample {
                index: 0,
                values: vec![1.0, 1.6, 1.5],
            },
            Sample {
                index: 1,
                values: vec![-0.5, 1.0, 1.5],
            },
            Sample {
                index: 2,
                values: vec![1.1, 1.0, 1.5],
            },
        ];
        let rows = run_samples(&fmus, &design, &plan, &samples, &ProgressBar::hidden());
        assert_eq!(rows.len(), 6);
        for (row, label) in rows.iter().zip(["adaptive_lambda1", "pid"].iter().cycle()) {
            match row.sample {
                0 => {
                    assert_eq!(row.status, Status::Failed);
                    assert!(
                        row.reason.starts_with(&format!(
                            "fmi2ExitInitializationMode on `{label}/HddPlant` returned fmi2Error: "
                        )) && row.reason.contains("parameter `fc` = 1.6 must be <= `fs`"),
                        "{}",
                        row.reason
                    );
                }
                1 => {
                    assert_eq!(row.status, Status::Failed);
                    assert!(
                        row.reason.starts_with(&format!(
                            "fmi2SetReal on `{label}/HddPlant` returned fmi2Error: "
                        )) && row.reason.contains("parameter `m` = -0.5 must be > 0"),
                        "{}",
                        row.reason
                    );
                }
                _ => {
                    assert_eq!(row.status, Status::Ok, "{}", row.reason);
                    assert!(row.reason.is_empty() && row.rms_error.unwrap() > 0.0);
                }
            }
            if row.status == Status::Failed {
                assert!(row.rms_error.is_none() && row.max_abs_u.is_none());
            }
        }
    }

    /// `sweep`'s arguments as the xtask's command line takes them.
    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        args: SweepArgs,
    }

    fn parse(args: &[&str]) -> Result<Design, String> {
        let cli = Cli::try_parse_from(std::iter::once("sweep").chain(args.iter().copied()))
            .map_err(|e| e.to_string())?;
        cli.args.design().map_err(|e| e.to_string())
    }

    #[test]
    fn options_make_the_design_over_the_default_or_a_file() {
        assert_eq!(parse(&[]).unwrap(), Design::default());
        let d = parse(&[
            "--spread",
            "m=±10%",
            "--spread=fc=normal:σ=5%",
            "--method",
            "mc",
            "--samples",
            "7",
            "--seed",
            "3",
            "--t-end",
            "0.5",
            "--step",
            "2e-4",
            "--controller",
            "pid",
            "--lambda",
            "5",
        ])
        .unwrap();
        assert_eq!(
            d.spread.iter().map(|s| s.arg()).collect::<Vec<_>>(),
            ["m=±10%", "fc=normal:σ=5%"]
        );
        assert_eq!((d.method, d.samples, d.seed), (Method::MonteCarlo, 7, 3));
        assert_eq!((d.t_end, d.step, d.lambda), (0.5, 2e-4, 5.0));
        assert_eq!(d.controllers, [Controller::Pid]);
        // The example file is the default design; options override it.
        let file = crate::workspace::root().join("examples/sweep_design.toml");
        let file = file.to_str().unwrap();
        assert_eq!(parse(&["--design", file]).unwrap(), Design::default());
        assert_eq!(
            parse(&["--design", file, "--samples", "5"])
                .unwrap()
                .samples,
            5
        );
        for (bad, words) in [
            (&["--spread", "m"][..], "NAME"),
            (&["--method", "sobol"], "mc"),
            (&["--t-end", "0"], "> 0"),
            (&["--design", "/nonexistent.toml"], "nonexistent"),
        ] {
            let message = parse(bad).unwrap_err();
            assert!(message.contains(words), "{bad:?}: {message}");
        }
    }

    #[test]
    fn update_docs_takes_the_default_design_only() {
        let cli = Cli::try_parse_from(["sweep", "--update-docs", "--samples", "10"]).unwrap();
        let message = run(cli.args).unwrap_err().to_string();
        assert!(message.contains("default design"), "{message}");
    }
}

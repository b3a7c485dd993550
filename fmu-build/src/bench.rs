//! `cargo xtask bench [--quick]`: runs the benches of `fmu-bench/` and prints one summary table.
//!
//! Packages the FMUs (the benches `dlopen` their binaries), makes sure the test venv is there
//! (scipy's Radau runs from it), runs `cargo bench -p fmu-bench`, and prints the rows the
//! benches wrote, under a header that names the command and the machine, with the rows of the
//! lab's sweep: samples per second on one core, and the same samples through
//! `examples/sweep_dask.py` on one worker. The full run also draws `docs/work_precision.png`
//! (by `lab work-precision`); `--quick` only proves the machinery (a few seconds of
//! measurement, everything written under `target/bench/`).

use crate::error::{io, Error};
use crate::lab;
use crate::models;
use crate::package::{fmu_dir, package_fmus, unpack};
use crate::venv;
use crate::workspace::{cargo, output, root, run, target_dir};
use fmu_bench::results::{criterion_median_ns, duration, Point, Row};
use serde::Deserialize;
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Benchmarks: where the cost of a communication step goes (issue 8).
#[derive(Debug, clap::Args)]
pub struct Options {
    /// Short spans and measurements: checks the machinery in seconds, numbers are rough.
    #[arg(long)]
    pub quick: bool,
}

pub fn run_command(options: Options) -> Result<(), Error> {
    let python = venv::ensure()?.python;
    bench(&options, &python)
}

/// Where the benches write their rows and criterion its data.
fn out_dir() -> PathBuf {
    target_dir().join("bench")
}

/// Packages and unpacks the FMUs, runs both benches, prints and saves the table.
pub fn bench(options: &Options, python: &Path) -> Result<(), Error> {
    package_fmus()?;
    let out = out_dir();
    let fmus = out.join("fmu");
    for model in models::all() {
        let fmu = fmu_dir().join(format!("{}.fmu", model.identifier));
        unpack(&fmu, &fmus.join(model.identifier))?;
    }
    for stale in ["cost.json", "accuracy.json", "work_precision.json"] {
        let _ = fs::remove_file(out.join(stale));
    }
    let mut command = cargo();
    command.args([
        "bench",
        "--package",
        "fmu-bench",
        "--bench",
        "cost",
        "--bench",
        "accuracy",
    ]);
    // diffsol takes minutes to compile: the full run only, not the test suite's quick one.
    if !options.quick {
        command.args(["--features", "diffsol"]);
    }
    command
        .env("HDD_BENCH_FMU_DIR", &fmus)
        .env("HDD_BENCH_OUT", &out)
        .env("HDD_BENCH_PYTHON", python)
        .env("HDD_BENCH_QUICK", if options.quick { "1" } else { "0" });
    run(&mut command)?;

    let mut rows: Vec<Row> = read_json(&out.join("cost.json"))?;
    rows.extend(read_json::<Vec<Row>>(&out.join("accuracy.json"))?);
    rows.extend(sweep_rows(options, python, &out)?);
    // Stable: the sweep's rows follow the loop's.
    rows.sort_by_key(|r| r.item);
    let points: Vec<Point> = read_json(&out.join("work_precision.json"))?;
    let command_line = if options.quick {
        "cargo xtask bench --quick"
    } else {
        "cargo xtask bench"
    };
    let table = summary(command_line, &machine(), &rows);
    println!("\n{table}");
    let summary_path = out.join("summary.md");
    fs::write(&summary_path, &table).map_err(io(&summary_path))?;
    let figure = if options.quick {
        out.join("work_precision.png")
    } else {
        root().join("docs/work_precision.png")
    };
    run(lab::command()?
        .arg("work-precision")
        .arg(out.join("work_precision.json"))
        .arg(&figure))?;
    println!("wrote {} and {}", summary_path.display(), figure.display());
    if points.iter().all(|p| !p.solver.starts_with("ours")) {
        return Err(Error::MissingArtifact {
            path: out.join("work_precision.json"),
        });
    }
    Ok(())
}

/// The loop bench's span (`loop_bench` in `fmu-bench/benches/cost.rs`).
fn loop_span(quick: bool) -> f64 {
    if quick {
        0.1
    } else {
        10.0
    }
}

/// What `lab sweep --timing` and `examples/sweep_dask.py --timing` write.
#[derive(Debug, Clone, Copy, Deserialize)]
struct Timing {
    samples: usize,
    seconds: f64,
    samples_per_second_per_thread: f64,
    /// The CPU time of the runs: the lab's process, or for Dask every process of the cluster.
    cpu_seconds: f64,
}

/// The lab's sweep on one thread, then its samples through the Dask script on one worker
/// (each task a chunk handed to `lab sweep-samples`), in alternating rounds, the fastest of
/// each kept (this machine's load moves single runs by up to 2×); both rows per core, against
/// the loop bench's cost per run, and the two results.csv compared byte for byte each round.
/// The Dask row compares per core twice: by wall time, and by the CPU time the whole cluster
/// spent (which a loaded machine's share of the cores does not move).
fn sweep_rows(options: &Options, python: &Path, out: &Path) -> Result<Vec<Row>, Error> {
    let (samples, t_end, rounds) = if options.quick {
        (4, 0.5, 1)
    } else {
        (40, 10.0, 3)
    };
    let (rust, dask) = (out.join("sweep"), out.join("sweep-dask"));
    fs::create_dir_all(&dask).map_err(io(&dask))?;
    let (rust_timing, dask_timing) = (rust.join("timing.json"), dask.join("timing.json"));
    let mut lab_sweep = lab::command()?;
    lab_sweep
        .args(["sweep", "--samples", &samples.to_string()])
        .args(["--t-end", &t_end.to_string(), "--out"])
        .arg(&rust)
        .arg("--fmu-dir")
        .arg(fmu_dir())
        .arg("--timing")
        .arg(&rust_timing)
        .env("RAYON_NUM_THREADS", "1");
    let mut dask_sweep = Command::new(python);
    dask_sweep
        .arg(root().join("examples/sweep_dask.py"))
        .arg(rust.join("samples.csv"))
        .arg("--out")
        .arg(&dask)
        .args(["--workers", "1", "--fmu-dir"])
        .arg(fmu_dir())
        .arg("--lab")
        .arg(lab::binary())
        .arg("--timing")
        .arg(&dask_timing);
    let results = |dir: &Path| {
        let path = dir.join("results.csv");
        fs::read(&path).map_err(io(path))
    };
    let mut fastest: Option<[Timing; 2]> = None;
    for _ in 0..rounds {
        run(&mut lab_sweep)?;
        run(&mut dask_sweep)?;
        if results(&rust)? != results(&dask)? {
            return Err(Error::ResultsDiffer {
                left: rust.join("results.csv"),
                right: dask.join("results.csv"),
            });
        }
        let round: [Timing; 2] = [read_json(&rust_timing)?, read_json(&dask_timing)?];
        fastest = Some(match fastest {
            None => round,
            Some(best) => [0, 1].map(|i| Timing {
                cpu_seconds: round[i].cpu_seconds.min(best[i].cpu_seconds),
                ..if round[i].seconds < best[i].seconds {
                    round[i]
                } else {
                    best[i]
                }
            }),
        });
    }
    let [rust_timing, dask_timing] = fastest.expect("at least one round");
    let loop_per_second =
        criterion_median_ns(&out.join("criterion"), "loop", "abi") / loop_span(options.quick);
    // Two runs a sample (adaptive and PID), each `t_end` simulated seconds.
    let per_run = |t: &Timing| t.seconds * 1e9 / (2 * t.samples) as f64;
    let ratio = per_run(&rust_timing) / (loop_per_second * t_end);
    let speed =
        dask_timing.samples_per_second_per_thread / rust_timing.samples_per_second_per_thread;
    let cpu_speed = rust_timing.cpu_seconds / dask_timing.cpu_seconds;
    Ok(vec![
        Row {
            item: 3,
            case: "sweep, samples per second per core".into(),
            value: format!("{:.2} samples/s", rust_timing.samples_per_second_per_thread),
            note: format!(
                "`lab sweep` on 1 thread, {samples} drives × 2 controllers × {t_end} s, fastest \
                 of {rounds}: {} per run, {ratio:.2}× the loop's median per simulated second \
                 (target ≤ 1.5×)",
                duration(per_run(&rust_timing)),
            ),
        },
        Row {
            item: 3,
            case: "Dask sweep, samples per second per core".into(),
            value: format!("{:.2} samples/s", dask_timing.samples_per_second_per_thread),
            note: format!(
                "examples/sweep_dask.py on 1 worker, each task a chunk for `lab sweep-samples`, \
                 fastest of {rounds}: {speed:.2}× the lab's sweep by wall time, {cpu_speed:.2}× \
                 by CPU time ({:.2} s against the lab's {:.2} s, the whole cluster counted; \
                 target ≥ 0.8×); results.csv byte-identical",
                dask_timing.cpu_seconds, rust_timing.cpu_seconds,
            ),
        },
    ])
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, Error> {
    let text = fs::read_to_string(path).map_err(io(path))?;
    serde_json::from_str(&text).map_err(|e| Error::Io {
        path: path.to_owned(),
        source: std::io::Error::new(std::io::ErrorKind::InvalidData, e),
    })
}

/// CPU model, core count and compiler, for the table's header.
fn machine() -> String {
    let cpu = fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|info| {
            info.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_owned())
        })
        .unwrap_or_else(|| "unknown CPU".to_owned());
    let cores = std::thread::available_parallelism().map_or(0, usize::from);
    let rustc = output(Command::new("rustc").arg("--version"))
        .map(|s| s.trim().to_owned())
        .unwrap_or_else(|_| "rustc unknown".to_owned());
    format!("{cpu}, {cores} cores, {rustc}")
}

const ITEMS: [&str; 5] = ["controller", "plant", "loop", "accuracy", "growth"];

/// The Markdown table with its header.
fn summary(command: &str, machine: &str, rows: &[Row]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "`{command}` on {machine}\n");
    let _ = writeln!(s, "| # | bench | case | median | what it is |");
    let _ = writeln!(s, "| --- | --- | --- | ---: | --- |");
    for r in rows {
        let item = ITEMS
            .get(usize::from(r.item).wrapping_sub(1))
            .unwrap_or(&"?");
        let _ = writeln!(
            s,
            "| {} | {item} | {} | {} | {} |",
            r.item, r.case, r.value, r.note
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summary_names_the_command_the_machine_and_each_item() {
        let rows = [Row {
            item: 3,
            case: "loop".into(),
            value: "93.2 ms".into(),
            note: "107× real time".into(),
        }];
        let table = summary("cargo xtask bench", "CPU X, 2 cores, rustc 1", &rows);
        assert!(table.starts_with("`cargo xtask bench` on CPU X, 2 cores, rustc 1"));
        assert!(table.contains("| 3 | loop | loop | 93.2 ms | 107× real time |"));
    }
}

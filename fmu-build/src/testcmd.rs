//! `cargo xtask test [--only STAGE,...]`: the project's one test command.
//!
//! Runs every check in order, from the cheapest to the one needing the most, stops at the
//! first failure and prints each stage's duration. Installs what it needs (the venv) itself,
//! so it works on a fresh clone.

use crate::bench;
use crate::crossrun;
use crate::ctests;
use crate::error::Error;
use crate::lab;
use crate::package::{fmu_dir, package_fmus};
use crate::venv::{self, Venv};
use crate::workspace::{cargo, root, run, target_dir};
use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

/// What later stages reuse from earlier ones; each is made on first use, so `--only` works.
#[derive(Default)]
struct Context {
    packaged: bool,
    venv: Option<Venv>,
    native_traces: Option<[PathBuf; 2]>,
    rust_sweep: Option<PathBuf>,
}

impl Context {
    fn package(&mut self) -> Result<(), Error> {
        if !self.packaged {
            package_fmus()?;
            self.packaged = true;
        }
        Ok(())
    }

    fn venv(&mut self) -> Result<&Venv, Error> {
        if self.venv.is_none() {
            self.venv = Some(venv::ensure()?);
        }
        Ok(self.venv.as_ref().expect("just set"))
    }

    fn native_traces(&mut self) -> Result<&[PathBuf; 2], Error> {
        if self.native_traces.is_none() {
            self.native_traces = Some(lab::write_traces(&native_trace_dir())?);
        }
        Ok(self.native_traces.as_ref().expect("just set"))
    }
}

impl Context {
    /// The small Rust sweep the Dask script's pytest is compared with: the default spreads,
    /// 20 drives, 0.2 s (`RUST_SWEEP` in `tests/test_sweep_dask.py`).
    fn rust_sweep(&mut self) -> Result<PathBuf, Error> {
        if self.rust_sweep.is_none() {
            self.package()?;
            let dir = target_dir().join("sweep-test");
            run(lab::command()?
                .args(["sweep", "--samples", "20", "--t-end", "0.2", "--out"])
                .arg(&dir)
                .arg("--fmu-dir")
                .arg(fmu_dir()))?;
            self.rust_sweep = Some(dir);
        }
        Ok(self.rust_sweep.clone().expect("just set"))
    }
}

struct Stage {
    name: &'static str,
    what: &'static str,
    run: fn(&mut Context) -> Result<(), Error>,
}

const STAGES: [Stage; 15] = [
    Stage {
        name: "fmt",
        what: "cargo fmt --all -- --check",
        run: |_| run(cargo().args(["fmt", "--all", "--", "--check"])),
    },
    Stage {
        name: "clippy",
        what: "cargo clippy --workspace --all-targets -- -D warnings",
        run: |_| {
            run(cargo().args([
                "clippy",
                "--workspace",
                "--all-targets",
                "--",
                "-D",
                "warnings",
            ]))
        },
    },
    Stage {
        name: "test",
        what: "cargo test --workspace (on the FMUs packaged first, for the master's tests)",
        // The dev profile, not --release: the workspace optimises the numerics even there, and
        // the xtask's own build has already compiled every dependency in it.
        run: |ctx| {
            ctx.package()?;
            run(cargo()
                .args(["test", "--workspace"])
                .env("HDD_FMU_DIR", fmu_dir()))
        },
    },
    Stage {
        name: "doc",
        what: "cargo doc --workspace --no-deps (warnings denied)",
        run: |_| {
            run(cargo()
                .args(["doc", "--workspace", "--no-deps"])
                .env("RUSTDOCFLAGS", "-D warnings"))
        },
    },
    Stage {
        name: "package",
        what: "every FMU and the two SSP archives into target/fmu/ (Linux x86-64 and Arm, Windows, macOS builds; ELF, PE, Mach-O checks; licences)",
        run: |ctx| ctx.package(),
    },
    Stage {
        name: "venv",
        what: ".venv/ with tests/requirements.txt",
        run: |ctx| ctx.venv().map(|_| ()),
    },
    Stage {
        name: "c",
        what: "tests/c/: the header alone and with the standard's, its types and prototypes against the standard, closed loop through the FMUs; tests/c/fmi3_master.c: the FMI 3.0 loops (plain, clocked in Event Mode) against the native traces, states, refusals",
        run: |ctx| {
            ctx.package()?;
            let headers = ctx.venv()?.fmi_headers.clone();
            let traces = ctx.native_traces()?.clone();
            ctests::run_all(&headers, &traces)
        },
    },
    Stage {
        name: "wine",
        what: "the Windows DLL under Wine: tests/c/closed_loop.c for Windows, 10 s against the Linux binary's trace",
        run: |ctx| {
            ctx.package()?;
            crossrun::windows()
        },
    },
    Stage {
        name: "qemu",
        what: "the Linux-on-Arm binary under qemu-aarch64: tests/c/closed_loop.c for aarch64, bit for bit",
        run: |ctx| {
            ctx.package()?;
            crossrun::aarch64()
        },
    },
    Stage {
        name: "valgrind",
        what: "valgrind memcheck: the C closed loop and 1000 life cycles per model (3 steps each), FMI 2.0 and 3.0",
        run: |ctx| {
            ctx.package()?;
            let headers = ctx.venv()?.fmi_headers.clone();
            let traces = ctx.native_traces()?.clone();
            ctests::valgrind(&headers, &traces)
        },
    },
    Stage {
        name: "asan",
        what: "ASan + LSan: the library with -Zsanitizer=address under the same C programs (2.0 and 3.0)",
        run: |ctx| {
            ctx.package()?;
            let headers = ctx.venv()?.fmi_headers.clone();
            let traces = ctx.native_traces()?.clone();
            ctests::address_sanitizer(&headers, &traces)
        },
    },
    Stage {
        name: "tsan",
        what: "ThreadSanitizer: 16 threads of closed loops (tests/threads_tsan.rs) with -Zsanitizer=thread",
        run: |_| ctests::thread_sanitizer(),
    },
    Stage {
        name: "fuzz",
        what: "fuzz/: its corpus and regression inputs replayed through the harnesses",
        run: |_| {
            run(cargo()
                .args(["test", "--manifest-path", "fuzz/Cargo.toml", "--release"])
                .env("CARGO_TARGET_DIR", target_dir().join("fuzz-replay")))
        },
    },
    Stage {
        name: "pytest",
        what: ".venv/bin/python -m pytest tests/ -q (after a 20-drive sweep of the lab into target/sweep-test/)",
        run: |ctx| {
            ctx.package()?;
            ctx.native_traces()?;
            let sweep = ctx.rust_sweep()?;
            let python = ctx.venv()?.python.clone();
            ensure_libtbb()?;
            pytest(&python, &sweep)
        },
    },
    Stage {
        name: "bench",
        what: "cargo xtask bench --quick: the benchmark machinery, short spans",
        run: |ctx| {
            let python = ctx.venv()?.python.clone();
            bench::bench(&bench::Options { quick: true }, &python)
        },
    },
];

/// `cargo xtask test`'s one-line help: the stages by name.
pub fn about() -> String {
    let names: Vec<&str> = STAGES.iter().map(|s| s.name).collect();
    format!("Every check in order: {}", names.join(", "))
}

/// `cargo xtask test --help`: each stage with what it runs.
pub fn long_about() -> String {
    let mut text = format!(
        "Every check in order, stopping at the first failure; `--only` runs some of them. \
         Installs what it needs (the Python venv, valgrind) itself. The {} stages:\n",
        STAGES.len()
    );
    for stage in &STAGES {
        text.push_str(&format!("\n  {:<9}{}", stage.name, stage.what));
    }
    text
}

/// Where the native reference traces for the C and Python suites go.
fn native_trace_dir() -> PathBuf {
    target_dir().join("native-traces")
}

/// Installs Intel TBB through apt-get when it is missing: ecospy's bundled engine links it.
fn ensure_libtbb() -> Result<(), Error> {
    let cache = Command::new("ldconfig").arg("-p").output();
    let present =
        cache.is_ok_and(|out| String::from_utf8_lossy(&out.stdout).contains("libtbb.so.12"));
    crate::ctests::ensure_apt(!present, &["libtbb12"])
}

fn pytest(python: &std::path::Path, rust_sweep: &std::path::Path) -> Result<(), Error> {
    /// pytest's exit code when it collected nothing: a suite that vanished must not pass.
    const NO_TESTS_COLLECTED: i32 = 5;
    let result = run(Command::new(python)
        .args(["-m", "pytest", "tests/", "-q"])
        .current_dir(root())
        .env("HDD_NATIVE_TRACE_DIR", native_trace_dir())
        .env("HDD_FMU_DIR", fmu_dir())
        .env("HDD_RUST_SWEEP_DIR", rust_sweep)
        .env("HDD_LAB", lab::binary()));
    match result {
        Err(Error::CommandFailed { status, .. }) if status.code() == Some(NO_TESTS_COLLECTED) => {
            Err(Error::NoTestsCollected { runner: "pytest" })
        }
        other => other,
    }
}

/// `cargo xtask test [--only a,b]`: the stages named in `only` (all when empty), in order.
pub fn run_command(only: &[String]) -> Result<(), Error> {
    let selected = select(only)?;
    let mut ctx = Context::default();
    let mut timings: Vec<(&'static str, Duration)> = Vec::new();
    let total = Instant::now();
    let mut failure = None;
    for (i, stage) in selected.iter().enumerate() {
        println!(
            "\n==> [{}/{}] {}: {}",
            i + 1,
            selected.len(),
            stage.name,
            stage.what
        );
        let start = Instant::now();
        let result = (stage.run)(&mut ctx);
        let elapsed = start.elapsed();
        timings.push((stage.name, elapsed));
        if result.is_ok() && std::env::var_os("CI").is_some() {
            remove_leftovers(stage.name);
        }
        println!("{}", disk_line());
        match result {
            Ok(()) => println!(
                "<== {} passed in {:.1} s",
                stage.name,
                elapsed.as_secs_f64()
            ),
            Err(e) => {
                println!(
                    "<== {} FAILED in {:.1} s",
                    stage.name,
                    elapsed.as_secs_f64()
                );
                failure = Some(Error::StageFailed {
                    stage: stage.name,
                    source: Box::new(e),
                });
                break;
            }
        }
    }
    println!("\nstage durations:");
    for (name, elapsed) in &timings {
        println!("  {name:<8} {:>7.1} s", elapsed.as_secs_f64());
    }
    println!("  {:<8} {:>7.1} s", "total", total.elapsed().as_secs_f64());
    let failed = usize::from(failure.is_some());
    println!("stages: {} passed, {failed} failed", timings.len() - failed);
    match failure {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

/// What a stage leaves under `target/` that no later stage reads: its own build or prefix.
/// A CI run (`CI` set) removes it once the stage passed, so that the run's disk peak is one
/// stage's, not their sum (a CI machine ran out); a developer's machine keeps it for the
/// next run.
fn leftovers(stage: &str) -> &'static [&'static str] {
    match stage {
        "wine" => &["cross-runs/wine-prefix"],
        "asan" => &["asan"],
        "tsan" => &["tsan"],
        "fuzz" => &["fuzz-replay"],
        _ => &[],
    }
}

fn remove_leftovers(stage: &str) {
    for dir in leftovers(stage) {
        let path = target_dir().join(dir);
        if let Err(e) = std::fs::remove_dir_all(&path) {
            if e.kind() != std::io::ErrorKind::NotFound {
                println!("    (could not remove {}: {e})", path.display());
            }
        }
    }
}

/// How much disk `target/` takes and how much is left on its file system, after a stage: CI
/// machines can be small, and a full disk fails a stage far from where the space went.
fn disk_line() -> String {
    let target = target_dir();
    let used = tree_bytes(&target) / 1_000_000;
    let free = Command::new("df")
        .args(["-Pm"])
        .arg(&target)
        .output()
        .ok()
        .and_then(|out| {
            let text = String::from_utf8_lossy(&out.stdout).into_owned();
            // `df -P`: the second line's fourth field is the space available, in MB here.
            text.lines()
                .nth(1)?
                .split_whitespace()
                .nth(3)
                .map(str::to_owned)
        })
        .unwrap_or_else(|| "?".into());
    format!("    disk: target/ {used} MB, {free} MB free")
}

/// The bytes of the files under `dir` (symbolic links not followed; unreadable entries skipped).
fn tree_bytes(dir: &std::path::Path) -> u64 {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    entries
        .flatten()
        .map(|entry| match entry.file_type() {
            Ok(kind) if kind.is_dir() => tree_bytes(&entry.path()),
            Ok(kind) if kind.is_file() => entry.metadata().map_or(0, |m| m.len()),
            _ => 0,
        })
        .sum()
}

/// The stages to run: all, or those named by `--only a,b` (kept in the standard order).
fn select(only: &[String]) -> Result<Vec<&'static Stage>, Error> {
    if only.is_empty() {
        return Ok(STAGES.iter().collect());
    }
    if let Some(unknown) = only
        .iter()
        .find(|name| !STAGES.iter().any(|s| s.name == name.as_str()))
    {
        return Err(Error::UnknownStage(unknown.clone()));
    }
    Ok(STAGES
        .iter()
        .filter(|stage| only.iter().any(|name| name == stage.name))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(stages: &[&Stage]) -> Vec<&'static str> {
        stages.iter().map(|s| s.name).collect()
    }

    #[test]
    fn runs_every_stage_in_order_by_default() {
        assert_eq!(
            names(&select(&[]).unwrap()),
            [
                "fmt", "clippy", "test", "doc", "package", "venv", "c", "wine", "qemu", "valgrind",
                "asan", "tsan", "fuzz", "pytest", "bench"
            ]
        );
    }

    #[test]
    fn the_help_lists_every_stage_in_order_with_what_it_runs() {
        let help = long_about();
        let mut from = 0;
        for stage in &STAGES {
            let line = format!("\n  {:<9}{}", stage.name, stage.what);
            let at = help[from..]
                .find(&line)
                .unwrap_or_else(|| panic!("{line} in {help}"));
            from += at + line.len();
        }
        assert!(help.contains(&format!("The {} stages", STAGES.len())));
        let short = about();
        let listed: Vec<&str> = short
            .trim_start_matches("Every check in order: ")
            .split(", ")
            .collect();
        assert_eq!(listed, names(&select(&[]).unwrap()));
    }

    #[test]
    fn only_a_stage_own_build_is_removed_in_ci() {
        // What later stages share: the FMUs, the traces, the toolchain and cargo's builds.
        let shared = [
            "fmu",
            "native-traces",
            "tools",
            "debug",
            "release",
            "sweep-test",
        ];
        let mut removed = 0;
        for stage in &STAGES {
            for dir in leftovers(stage.name) {
                assert!(!shared.iter().any(|s| dir.starts_with(s)), "{dir}");
                removed += 1;
            }
        }
        assert_eq!(removed, 4);
        assert!(leftovers("pytest").is_empty() && leftovers("no such stage").is_empty());
    }

    #[test]
    fn the_disk_line_counts_the_bytes_of_files_below_a_folder() {
        let dir = std::env::temp_dir().join(format!("hdd-tree-bytes-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("a/b")).unwrap();
        std::fs::write(dir.join("one"), [0u8; 1000]).unwrap();
        std::fs::write(dir.join("a/b/two"), [0u8; 234]).unwrap();
        assert_eq!(tree_bytes(&dir), 1234);
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(tree_bytes(&dir), 0);
    }

    #[test]
    fn only_keeps_the_standard_order_and_rejects_unknown_names() {
        let only = ["pytest".to_owned(), "fmt".to_owned()];
        assert_eq!(names(&select(&only).unwrap()), ["fmt", "pytest"]);
        let only = ["fmt".to_owned(), "lint".to_owned()];
        assert!(matches!(select(&only), Err(Error::UnknownStage(s)) if s == "lint"));
    }
}

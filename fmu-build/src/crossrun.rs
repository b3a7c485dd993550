//! The Windows and Linux-on-Arm binaries run, not only built: `tests/c/closed_loop.c`, compiled
//! by zig for each platform, runs the paper's loop for 10 s through the packaged binary (with
//! the state round trip and the bad-input subset it does everywhere), under Wine and under
//! qemu-aarch64 on this x86-64 Linux machine; its trace is then compared with the trace the same
//! program writes through the Linux binary. Both emulators run with a timeout, so neither can
//! hang the suite.

use crate::ctests::{closed_loop_program, ensure_apt, include_dir, source, CFLAGS};
use crate::error::{io, Error};
use crate::package::{fmu_dir, unpack};
use crate::toolchain::{self, Zigbuild};
use crate::workspace::{relative, run, target_dir};
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The loop's length: 10 s of 0.1 ms steps, the paper's run.
const STEPS: &str = "-DSTEPS=100000";
/// Wine's 64-bit launcher and server, where Debian's `wine64` puts them (not on PATH).
const WINE: &str = "/usr/lib/wine/wine64";
const WINESERVER: &str = "/usr/lib/wine/wineserver64";
/// Debian's `qemu-user-static` and the Arm sysroot of `libc6-arm64-cross` for its `-L`.
const QEMU: &str = "/usr/bin/qemu-aarch64-static";
const ARM_SYSROOT: &str = "/usr/aarch64-linux-gnu";
/// The most a run may take before it is killed (the loop takes seconds under either).
const TIMEOUT: &str = "300";

/// Where the programs, the Wine prefix and the traces go.
fn out_dir() -> PathBuf {
    target_dir().join("cross-runs")
}

/// A trace the master wrote: its header and rows.
#[derive(Debug, PartialEq)]
pub struct Trace {
    pub columns: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

impl Trace {
    pub fn parse(text: &str) -> Result<Self, String> {
        let mut lines = text.lines();
        let columns: Vec<String> = lines
            .next()
            .ok_or("empty trace")?
            .split(',')
            .map(str::to_owned)
            .collect();
        let rows = lines
            .map(|line| {
                let row: Vec<f64> = line
                    .split(',')
                    .map(|v| v.parse().map_err(|e| format!("{v:?}: {e}")))
                    .collect::<Result<_, _>>()?;
                if row.len() == columns.len() {
                    Ok(row)
                } else {
                    Err(format!("row {line:?} has {} values", row.len()))
                }
            })
            .collect::<Result<_, String>>()?;
        Ok(Self { columns, rows })
    }

    fn read(path: &Path) -> Result<Self, Error> {
        let text = fs::read_to_string(path).map_err(io(path))?;
        Self::parse(&text).map_err(|problem| Error::CrossRun {
            platform: relative(path).display().to_string(),
            problem,
        })
    }

    /// The last row's value of `column`.
    pub fn last(&self, column: &str) -> Option<f64> {
        let i = self.columns.iter().position(|c| c == column)?;
        self.rows.last().map(|row| row[i])
    }
}

/// How far a trace is from the reference, signal by signal.
#[derive(Debug, PartialEq)]
pub struct Deviation {
    pub column: String,
    /// The largest |trace − reference| over the run.
    pub max_abs: f64,
    /// That, over the signal's largest |reference| (0 for a signal that is 0 throughout).
    pub relative: f64,
    /// How many points differ at all.
    pub points: usize,
}

/// Every column's deviation of `trace` from `reference`; an error when their shapes differ.
pub fn compare(reference: &Trace, trace: &Trace) -> Result<Vec<Deviation>, String> {
    if reference.columns != trace.columns || reference.rows.len() != trace.rows.len() {
        return Err(format!(
            "shape {:?} x {} against {:?} x {}",
            trace.columns,
            trace.rows.len(),
            reference.columns,
            reference.rows.len()
        ));
    }
    Ok(reference
        .columns
        .iter()
        .enumerate()
        .map(|(i, column)| {
            let mut max_abs = 0.0_f64;
            let mut scale = 0.0_f64;
            let mut points = 0;
            for (a, b) in reference.rows.iter().zip(&trace.rows) {
                let d = (a[i] - b[i]).abs();
                // NaN counts as a difference and makes the bound fail.
                if a[i].to_bits() != b[i].to_bits() {
                    points += 1;
                    max_abs = if d.is_nan() || max_abs.is_nan() {
                        f64::NAN
                    } else {
                        max_abs.max(d)
                    };
                }
                scale = scale.max(a[i].abs());
            }
            Deviation {
                column: column.clone(),
                max_abs,
                relative: if scale > 0.0 {
                    max_abs / scale
                } else {
                    max_abs
                },
                points,
            }
        })
        .collect())
}

/// Unpacks the plant and the adaptive controller; returns their folders.
fn unpacked() -> Result<[PathBuf; 2], Error> {
    let dir = out_dir().join("fmu");
    let mut folders = Vec::new();
    for id in ["HddPlant", "HddAdaptiveController"] {
        let folder = dir.join(id);
        unpack(&fmu_dir().join(format!("{id}.fmu")), &folder)?;
        folders.push(folder);
    }
    Ok([folders[0].clone(), folders[1].clone()])
}

/// The 10 s trace through the Linux x86-64 binary: what the other platforms are compared with.
fn linux_reference(fmus: &[PathBuf; 2]) -> Result<Trace, Error> {
    let dir = out_dir().join("linux64");
    fs::create_dir_all(&dir).map_err(io(&dir))?;
    let exe = closed_loop_program(&dir, &[STEPS])?;
    let csv = dir.join("closed_loop.csv");
    run(Command::new(&exe)
        .arg(&fmus[0])
        .arg(&fmus[1])
        .arg("-")
        .arg(&csv))?;
    Trace::read(&csv)
}

/// `zig cc` for `target` with the C tests' warning flags and `include/`.
fn zig_cc(zig: &Zigbuild, target: &str) -> Command {
    let mut command = zig.zig();
    command
        .args(["cc", "-target", target, "-O2"])
        .args(CFLAGS)
        .arg("-I")
        .arg(include_dir());
    command
}

/// Checks `trace` against the Linux one: every signal within `bound` of the largest magnitude
/// that signal takes (0: identical bits); prints the deviations and both x(10 s).
fn check(platform: &str, reference: &Trace, csv: &Path, bound: f64) -> Result<(), Error> {
    let trace = Trace::read(csv)?;
    let failure = |problem: String| Error::CrossRun {
        platform: platform.to_owned(),
        problem,
    };
    let deviations = compare(reference, &trace).map_err(failure)?;
    let (Some(linux_x), Some(x)) = (reference.last("x"), trace.last("x")) else {
        return Err(failure("no column x".into()));
    };
    println!(
        "{platform}: x(10 s) = {x:?} m, Linux x86-64 {linux_x:?} m ({:e} m apart)",
        (x - linux_x).abs()
    );
    let mut over = Vec::new();
    for d in &deviations {
        println!(
            "  {:<9} max |{platform} - linux64| = {:.3e} ({:.3e} of its largest value) at {} of {} points",
            d.column,
            d.max_abs,
            d.relative,
            d.points,
            trace.rows.len()
        );
        // NaN is over every bound.
        if d.relative.is_nan() || d.relative > bound {
            over.push(format!(
                "{} differs by {:e} of its scale",
                d.column, d.relative
            ));
        }
    }
    if over.is_empty() {
        Ok(())
    } else {
        Err(failure(format!("{} (bound {bound:e})", over.join("; "))))
    }
}

/// Windows: under Wine, with a private prefix under `target/`, headless and with a timeout.
pub fn windows() -> Result<(), Error> {
    ensure_apt(!Path::new(WINE).is_file(), &["wine64"])?;
    let zig = toolchain::ensure()?;
    let fmus = unpacked()?;
    let reference = linux_reference(&fmus)?;
    let dir = out_dir().join("win64");
    fs::create_dir_all(&dir).map_err(io(&dir))?;
    let exe = dir.join("closed_loop.exe");
    run(zig_cc(&zig, "x86_64-windows-gnu")
        .arg(STEPS)
        .arg(source("closed_loop.c"))
        .arg("-o")
        .arg(&exe))?;
    // Next to the program, so the loader finds it first when the FMU's DLL imports it.
    run(zig_cc(&zig, "x86_64-windows-gnu")
        .arg("-shared")
        .arg(source("bcryptprimitives.c"))
        .arg("-ladvapi32")
        .arg("-o")
        .arg(dir.join("bcryptprimitives.dll")))?;
    let prefix = out_dir().join("wine-prefix");
    let csv = dir.join("closed_loop.csv");
    let windows_path = |path: &Path| format!("Z:{}", path.display());
    let mut wine = |program: &Path| {
        let mut command = Command::new("timeout");
        command
            .args(["--kill-after=10", TIMEOUT, WINE])
            .arg(program)
            .env("WINEPREFIX", &prefix)
            .env("WINEARCH", "win64")
            .env("WINEDEBUG", "-all")
            // No Mono or Gecko installer dialogs when the prefix is made, and no X display.
            .env("WINEDLLOVERRIDES", "mscoree,mshtml=")
            .env_remove("DISPLAY");
        command
    };
    let result = run(wine(&exe)
        .args(fmus.iter().map(|f| windows_path(f)))
        .arg("-")
        .arg(windows_path(&csv)))
    .and_then(|()| libm_probe(&zig, &dir, &mut wine));
    // The prefix's server would linger a few seconds after the run.
    let _ = Command::new(WINESERVER)
        .arg("-k")
        .env("WINEPREFIX", &prefix)
        .status();
    result?;
    check("win64", &reference, &csv, WINDOWS_BOUND)
}

/// The bound on the Windows trace's deviation from the Linux one, relative to each signal's
/// largest magnitude: the C runtimes' `exp`, `expm1`, `pow`, `tanh`, `sin`, `cos` round
/// differently in the last bit now and then ([`libm_probe`]), and from t ≈ 0.094 s on the loop
/// carries such differences; measured at most 1.05e-11 (the bristle deflection `z`, whose
/// differences are absolute ~1e-16 m on a signal of ~1e-5 m), 4e-14 for every other signal.
pub const WINDOWS_BOUND: f64 = 1e-10;

/// `tests/c/libm_probe.c` on Linux and under Wine: how many of its arguments each function
/// rounds differently in the Windows C runtime than in glibc (printed, as the bound's reason).
fn libm_probe(
    zig: &Zigbuild,
    dir: &Path,
    wine: &mut dyn FnMut(&Path) -> Command,
) -> Result<(), Error> {
    const FUNCTIONS: [&str; 6] = ["exp", "expm1", "pow", "tanh", "sin", "cos"];
    let linux = dir.join("libm_probe");
    run(crate::ctests::c_compiler()
        .arg(source("libm_probe.c"))
        .args(["-lm", "-o"])
        .arg(&linux))?;
    let windows = dir.join("libm_probe.exe");
    run(zig_cc(zig, "x86_64-windows-gnu")
        .arg(source("libm_probe.c"))
        .arg("-o")
        .arg(&windows))?;
    let glibc = crate::workspace::output(&mut Command::new(&linux))?;
    let ucrt = crate::workspace::output(&mut wine(&windows))?;
    let (glibc, ucrt): (Vec<&str>, Vec<&str>) = (glibc.lines().collect(), ucrt.lines().collect());
    if glibc.len() != ucrt.len() || glibc.is_empty() {
        return Err(Error::CrossRun {
            platform: "win64".into(),
            problem: format!(
                "libm_probe printed {} lines, {} on Linux",
                ucrt.len(),
                glibc.len()
            ),
        });
    }
    let mut counts = [0usize; 6];
    for (a, b) in glibc.iter().zip(&ucrt) {
        for (k, (x, y)) in a.split(' ').zip(b.trim_end().split(' ')).enumerate() {
            counts[k.min(5)] += usize::from(x != y);
        }
    }
    let summary: Vec<String> = FUNCTIONS
        .iter()
        .zip(counts)
        .map(|(f, n)| format!("{f} {n}"))
        .collect();
    println!(
        "win64: of {} arguments, the Windows C runtime rounds differently from glibc: {}",
        glibc.len(),
        summary.join(", ")
    );
    Ok(())
}

/// Linux on Arm: under qemu-aarch64 with the Arm glibc of `libc6-arm64-cross`, bit for bit.
pub fn aarch64() -> Result<(), Error> {
    ensure_apt(
        !Path::new(QEMU).is_file() || !Path::new(ARM_SYSROOT).join("lib").is_dir(),
        &["qemu-user-static", "libc6-arm64-cross"],
    )?;
    let zig = toolchain::ensure()?;
    let fmus = unpacked()?;
    let reference = linux_reference(&fmus)?;
    let dir = out_dir().join("aarch64-linux");
    fs::create_dir_all(&dir).map_err(io(&dir))?;
    let exe = dir.join("closed_loop");
    run(zig_cc(&zig, "aarch64-linux-gnu.2.17")
        .arg(STEPS)
        .arg(source("closed_loop.c"))
        .args(["-ldl", "-lm", "-o"])
        .arg(&exe))?;
    let csv = dir.join("closed_loop.csv");
    run(Command::new("timeout")
        .args(["--kill-after=10", TIMEOUT, QEMU, "-L", ARM_SYSROOT])
        .arg(&exe)
        .args(&fmus)
        .arg("-")
        .arg(&csv))?;
    check("aarch64-linux", &reference, &csv, 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn traces_are_compared_bit_by_bit_and_relative_to_each_signal() {
        let reference = Trace::parse("t,x\n0,0.5\n1,-1\n").unwrap();
        let same = Trace::parse("t,x\n0,0.5\n1,-1\n").unwrap();
        let deviations = compare(&reference, &same).unwrap();
        assert!(deviations.iter().all(|d| d.points == 0 && d.max_abs == 0.0));
        let off = Trace::parse("t,x\n0,0.5\n1,-1.000000000000001\n").unwrap();
        let x = &compare(&reference, &off).unwrap()[1];
        assert_eq!(x.points, 1);
        assert!(x.max_abs > 0.0 && x.max_abs < 2e-15, "{x:?}");
        assert_eq!(x.relative, x.max_abs);
        assert_eq!(off.last("x"), Some(-1.000000000000001));
        let nan = Trace::parse("t,x\n0,NaN\n1,-1\n").unwrap();
        assert!(compare(&reference, &nan).unwrap()[1].relative.is_nan());
        assert!(compare(&reference, &Trace::parse("t,x\n0,0.5\n").unwrap()).is_err());
        assert!(Trace::parse("t,x\n0\n").is_err());
    }
}

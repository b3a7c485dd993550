//! The C tests: the generated header against the standard's, and the closed loop through the
//! packaged FMUs from a plain C importer.

use crate::codegen::HEADER_PATH;
use crate::error::{io, Error};
use crate::package::{fmu_dir, unpack, PLATFORM};
use crate::workspace::{root, run, target_dir};
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Warnings are errors, and the code must be plain ISO C99 apart from POSIX `dlopen`.
const CFLAGS: [&str; 5] = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"];

/// Compiles and runs both C programs against the packaged FMUs in `target/fmu/`.
pub fn run_all(fmi_headers: &Path, native_adaptive_trace: &Path) -> Result<(), Error> {
    let out = target_dir().join("c-tests");
    fs::create_dir_all(&out).map_err(io(&out))?;
    let unpacked = target_dir().join("fmu-unpacked");
    let mut dirs = Vec::new();
    for id in ["HddPlant", "HddAdaptiveController", "HddPidController"] {
        let dir = unpacked.join(id);
        unpack(&fmu_dir().join(format!("{id}.fmu")), &dir)?;
        dirs.push((id, dir));
    }

    // The generated header alone must declare all 34: compiled, not linked.
    run(compiler(fmi_headers)
        .arg("-DONLY_GENERATED_HEADER")
        .arg("-c")
        .arg(source("check_prototypes.c"))
        .arg("-o")
        .arg(out.join("check_prototypes_header_only.o")))?;

    // One executable per FMU: each links its binary, so each is checked for all 34 exports.
    for (id, dir) in &dirs {
        let binary = dir.join(format!("binaries/{PLATFORM}/{id}.so"));
        let exe = out.join(format!("check_prototypes_{id}"));
        run(compiler(fmi_headers)
            .arg(source("check_prototypes.c"))
            .arg(&binary)
            .arg("-o")
            .arg(&exe))?;
        run(&mut Command::new(&exe))?;
    }

    let exe = out.join("closed_loop");
    run(compiler(fmi_headers)
        .arg(source("closed_loop.c"))
        .args(["-ldl", "-lm", "-o"])
        .arg(&exe))?;
    run(Command::new(&exe)
        .arg(&dirs[0].1)
        .arg(&dirs[1].1)
        .arg(native_adaptive_trace)
        .arg(out.join("closed_loop_fmu.csv")))
}

/// The three models: identifier and GUID, in the order the memory checks run them.
fn models() -> [(&'static str, String); 3] {
    use hdd_servo_fmu::fmi::model::{guid, Model};
    use hdd_servo_fmu::models::{adaptive::AdaptiveFmu, pid::PidFmu, plant::PlantFmu};
    [
        (PlantFmu::MODEL_IDENTIFIER, guid::<PlantFmu>()),
        (AdaptiveFmu::MODEL_IDENTIFIER, guid::<AdaptiveFmu>()),
        (PidFmu::MODEL_IDENTIFIER, guid::<PidFmu>()),
    ]
}

/// Life cycles per model in the memory checks (issue 11 asks for 1000).
const CYCLES: &str = "1000";
/// Steps per initialisation in each cycle; few, since the cycles are about allocation.
const CYCLE_STEPS: &str = "3";

/// `cycles` and `closed_loop` built against `unpacked/<ID>/`, with `extra` compiler flags.
fn memory_programs(
    fmi_headers: &Path,
    out: &Path,
    extra: &[&str],
) -> Result<(PathBuf, PathBuf), Error> {
    fs::create_dir_all(out).map_err(io(out))?;
    let cycles = out.join("cycles");
    run(compiler(fmi_headers)
        .args(extra)
        .arg(source("cycles.c"))
        .args(["-ldl", "-o"])
        .arg(&cycles))?;
    let closed_loop = out.join("closed_loop");
    run(compiler(fmi_headers)
        .args(extra)
        .arg(source("closed_loop.c"))
        .args(["-ldl", "-lm", "-o"])
        .arg(&closed_loop))?;
    Ok((cycles, closed_loop))
}

/// `prefix…` running the cycles over every model in `unpacked`, then the closed loop.
fn run_memory_programs(
    prefix: &[&str],
    env: &[(&str, &str)],
    programs: &(PathBuf, PathBuf),
    unpacked: &Path,
    native_adaptive_trace: &Path,
    out: &Path,
) -> Result<(), Error> {
    let (cycles, closed_loop) = programs;
    let mut command = Command::new(prefix[0]);
    command
        .args(&prefix[1..])
        .arg(cycles)
        .args([CYCLES, CYCLE_STEPS]);
    for (id, guid) in models() {
        command.arg(unpacked.join(id)).arg(id).arg(guid);
    }
    command.envs(env.iter().copied());
    run(&mut command)?;
    let mut command = Command::new(prefix[0]);
    command
        .args(&prefix[1..])
        .arg(closed_loop)
        .arg(unpacked.join("HddPlant"))
        .arg(unpacked.join("HddAdaptiveController"))
        .arg(native_adaptive_trace)
        .arg(out.join("closed_loop_fmu.csv"))
        .envs(env.iter().copied());
    run(&mut command)
}

/// The memory stage: the closed loop and 1000 life cycles per model under valgrind memcheck,
/// failing on any error and on any definitely or indirectly lost byte.
pub fn valgrind(fmi_headers: &Path, native_adaptive_trace: &Path) -> Result<(), Error> {
    ensure_valgrind()?;
    let out = target_dir().join("c-tests/valgrind");
    let programs = memory_programs(fmi_headers, &out, &["-g"])?;
    let unpacked = target_dir().join("fmu-unpacked");
    for (id, _) in models() {
        unpack(&fmu_dir().join(format!("{id}.fmu")), &unpacked.join(id))?;
    }
    let prefix = [
        "valgrind",
        "--tool=memcheck",
        "--error-exitcode=99",
        "--leak-check=full",
        "--show-leak-kinds=definite,indirect",
        "--errors-for-leak-kinds=definite,indirect",
        "--track-origins=yes",
    ];
    run_memory_programs(
        &prefix,
        &[],
        &programs,
        &unpacked,
        native_adaptive_trace,
        &out,
    )
}

/// Installs valgrind through apt-get when it is missing (CI machines are fresh).
fn ensure_valgrind() -> Result<(), Error> {
    if Command::new("valgrind").arg("--version").output().is_ok() {
        return Ok(());
    }
    run(Command::new("apt-get").arg("update"))?;
    run(Command::new("apt-get").args(["install", "-y", "--no-install-recommends", "valgrind"]))
}

/// `cargo xtask sanitize`: the library built with AddressSanitizer (RUSTC_BOOTSTRAP=1,
/// `-Zsanitizer=address`, its own target directory), swapped into copies of the unpacked
/// FMUs, and the same two C programs built with `-fsanitize=address` run over it, with
/// LeakSanitizer on.
pub fn sanitize_command(args: &[String]) -> Result<(), Error> {
    if let Some(other) = args.first() {
        return Err(Error::UnknownArgument(other.clone()));
    }
    crate::package::package_fmus()?;
    let venv = crate::venv::ensure()?;
    let trace = crate::native::write_traces(&target_dir().join("native-traces"))?[0].clone();
    address_sanitizer(&venv.fmi_headers, &trace)
}

/// The ASan + LSan run (see [`sanitize_command`]).
pub fn address_sanitizer(fmi_headers: &Path, native_adaptive_trace: &Path) -> Result<(), Error> {
    const TRIPLE: &str = "x86_64-unknown-linux-gnu";
    let asan_target = target_dir().join("asan");
    run(crate::workspace::cargo()
        .args([
            "build",
            "--release",
            "--lib",
            "--package",
            "hdd-servo-fmu",
            "--target",
            TRIPLE,
        ])
        .arg("--target-dir")
        .arg(&asan_target)
        .env("RUSTC_BOOTSTRAP", "1")
        .env("RUSTFLAGS", "-Zsanitizer=address"))?;
    let library = asan_target.join(TRIPLE).join("release/libhdd_servo_fmu.so");
    let unpacked = asan_target.join("fmu");
    for (id, _) in models() {
        let dir = unpacked.join(id);
        unpack(&fmu_dir().join(format!("{id}.fmu")), &dir)?;
        let binary = dir.join(format!("binaries/{PLATFORM}/{id}.so"));
        fs::copy(&library, &binary).map_err(io(&binary))?;
    }
    let out = target_dir().join("c-tests/asan");
    let programs = memory_programs(fmi_headers, &out, &["-g", "-fsanitize=address"])?;
    run_memory_programs(
        &["env"],
        &[(
            "ASAN_OPTIONS",
            "detect_leaks=1:halt_on_error=1:abort_on_error=0",
        )],
        &programs,
        &unpacked,
        native_adaptive_trace,
        &out,
    )
}

fn compiler(fmi_headers: &Path) -> Command {
    let cc = std::env::var_os("CC").unwrap_or_else(|| "cc".into());
    let mut command = Command::new(cc);
    command
        .args(CFLAGS)
        .arg("-I")
        .arg(fmi_headers)
        .arg("-I")
        .arg(
            root().join(
                Path::new(HEADER_PATH)
                    .parent()
                    .expect("header is in a folder"),
            ),
        );
    command
}

fn source(name: &str) -> PathBuf {
    root().join("tests/c").join(name)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fmi2::CS_FUNCTIONS;

    #[test]
    fn check_prototypes_takes_every_function_through_its_standard_type() {
        let c = fs::read_to_string(source("check_prototypes.c")).unwrap();
        for name in CS_FUNCTIONS {
            let member_type = format!("{name}TYPE *");
            let initialiser = format!("    {name},\n");
            assert!(
                c.contains(&member_type),
                "check_prototypes.c lacks `{member_type}`"
            );
            assert!(
                c.contains(&initialiser),
                "check_prototypes.c does not take `{name}`"
            );
        }
    }
}

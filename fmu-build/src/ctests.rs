//! The C tests: the generated header on its own and against the standard's, and the closed
//! loop through the packaged FMUs from a plain C importer that has only `include/`.

use crate::codegen::HEADER_PATH;
use crate::error::{io, Error};
use crate::package::{fmi3_dir, fmu_dir, unpack, PLATFORM};
use crate::workspace::{output, root, run, target_dir};
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Warnings are errors, and the code must be plain ISO C99 apart from POSIX `dlopen` (and
/// `LoadLibrary` on Windows).
pub const CFLAGS: [&str; 5] = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"];
/// The same for C++ users of the header.
const CXXFLAGS: [&str; 5] = ["-std=c++11", "-Wall", "-Wextra", "-Werror", "-pedantic"];

/// The C and C++ compilers, as `CC` and `CXX` name them.
#[derive(Clone, Copy)]
enum Language {
    C,
    Cxx,
}

/// Compiles and runs the C programs against the packaged FMUs in `target/fmu/` (the 2.0
/// ones) and `target/fmu/fmi3/` (`fmi3_master.c`, 10 life cycles each here).
pub fn run_all(fmi_headers: &Path, native_traces: &[PathBuf; 2]) -> Result<(), Error> {
    let native_adaptive_trace = native_traces[0].as_path();
    let out = target_dir().join("c-tests");
    fs::create_dir_all(&out).map_err(io(&out))?;
    header_checks(fmi_headers, &out)?;
    let unpacked = target_dir().join("fmu-unpacked");
    let mut dirs = Vec::new();
    for (id, _) in models() {
        let dir = unpacked.join(id);
        unpack(&fmu_dir().join(format!("{id}.fmu")), &dir)?;
        dirs.push((id, dir));
    }

    // The generated header alone must declare all 44: compiled, not linked.
    let include = include_dir();
    run(compiler(Language::C, &[&include])
        .arg("-DONLY_GENERATED_HEADER")
        .arg("-c")
        .arg(source("check_prototypes.c"))
        .arg("-o")
        .arg(out.join("check_prototypes_header_only.o")))?;

    // One executable per FMU: each links its binary, so each is checked for all 44 exports.
    for (id, dir) in &dirs {
        let binary = dir.join(format!("binaries/{PLATFORM}/{id}.so"));
        let exe = out.join(format!("check_prototypes_{id}"));
        run(compiler(Language::C, &[fmi_headers, &include])
            .arg(source("check_prototypes.c"))
            .arg(&binary)
            .arg("-o")
            .arg(&exe))?;
        run(&mut Command::new(&exe))?;
    }

    let exe = closed_loop_program(&out, &[])?;
    run(Command::new(&exe)
        .arg(&dirs[0].1)
        .arg(&dirs[1].1)
        .arg(native_adaptive_trace)
        .arg(out.join("closed_loop_fmu.csv")))?;
    let fmi3_unpacked = unpack_fmi3(&target_dir().join("fmu-unpacked/fmi3"))?;
    let exe = fmi3_program(&out, &[])?;
    run(Command::new(&exe)
        .arg("10")
        .arg(&fmi3_unpacked)
        .args(native_traces))
}

/// Every FMI 3.0 FMU unpacked into `dir/<ID>/`; `dir`.
fn unpack_fmi3(dir: &Path) -> Result<PathBuf, Error> {
    for model in crate::models::fmi3() {
        let id = model.identifier;
        unpack(&fmi3_dir().join(format!("{id}.fmu")), &dir.join(id))?;
    }
    Ok(dir.to_path_buf())
}

/// `out/fmi3_master` built with `extra` flags: the FMI 3.0 importer with only `include/`.
fn fmi3_program(out: &Path, extra: &[&str]) -> Result<PathBuf, Error> {
    let exe = out.join("fmi3_master");
    run(compiler(Language::C, &[&include_dir()])
        .args(extra)
        .arg(source("fmi3_master.c"))
        .args(["-ldl", "-lm", "-o"])
        .arg(&exe))?;
    Ok(exe)
}

/// `out/closed_loop` built with the host's compiler and `flags`: a C importer with nothing but
/// `include/` on its include path.
pub fn closed_loop_program(out: &Path, flags: &[&str]) -> Result<PathBuf, Error> {
    let exe = out.join("closed_loop");
    run(compiler(Language::C, &[&include_dir()])
        .args(flags)
        .arg(source("closed_loop.c"))
        .args(["-ldl", "-lm", "-o"])
        .arg(&exe))?;
    Ok(exe)
}

/// `include/hdd_servo.h` compiles on its own as C99 and C++11, after the standard's
/// `fmi2Functions.h` and `fmi3Functions.h` and before each; and its types are the standard's, definition by
/// definition (`check_types.cpp` prints them from either header, the two must agree).
fn header_checks(fmi_headers: &Path, out: &Path) -> Result<(), Error> {
    let header = root().join(HEADER_PATH);
    let standard = fmi_headers.join("fmi2Functions.h");
    let fmi2_functions = Path::new("fmi2Functions.h");
    let standard3 = fmi_headers.join("fmi3Functions.h");
    let fmi3_functions = Path::new("fmi3Functions.h");
    // (include path, file included first, file compiled)
    let cases: [(&[&Path], Option<&Path>, &Path); 5] = [
        // Alone, with no include path at all.
        (&[], None, &header),
        // After the standard's header: its guards keep the types from being defined twice.
        (&[fmi_headers], Some(fmi2_functions), &header),
        // Before it: the standard's header then finds every type it uses already defined.
        (&[fmi_headers], Some(&header), &standard),
        // The same with FMI 3.0's: its declarations must agree with the exports' prototypes.
        (&[fmi_headers], Some(fmi3_functions), &header),
        (&[fmi_headers], Some(&header), &standard3),
    ];
    for language in [Language::C, Language::Cxx] {
        for (include, first, file) in cases {
            let mut command = compiler(language, include);
            command.arg("-fsyntax-only");
            if let Some(first) = first {
                command.arg("-include").arg(first);
            }
            run(command.args(language.header_input()).arg(file))?;
        }
    }
    let mut printed = Vec::new();
    for (name, define, include) in [
        ("check_types_standard", Some("-DSTANDARD"), fmi_headers),
        ("check_types_generated", None, include_dir().as_path()),
    ] {
        let exe = out.join(name);
        run(compiler(Language::Cxx, &[include])
            .args(define)
            .arg(source("check_types.cpp"))
            .arg("-o")
            .arg(&exe))?;
        printed.push(output(&mut Command::new(&exe))?);
    }
    let [standard_types, generated_types] = [&printed[0], &printed[1]];
    let differing = standard_types
        .lines()
        .zip(generated_types.lines())
        .find(|(a, b)| a != b);
    match differing {
        None if standard_types == generated_types => {
            println!(
                "check_types: the {} definitions of hdd_servo.h are the standard's",
                standard_types.lines().count()
            );
            Ok(())
        }
        _ => {
            let (standard, generated) = differing.unwrap_or(("(length)", "(length)"));
            Err(Error::HeaderTypesDiffer {
                standard: standard.to_owned(),
                generated: generated.to_owned(),
            })
        }
    }
}

impl Language {
    /// `-x c-header` / `-x c++-header`: compile the `.h` file given next as this language.
    fn header_input(self) -> [&'static str; 2] {
        match self {
            Self::C => ["-x", "c-header"],
            Self::Cxx => ["-x", "c++-header"],
        }
    }
}

/// Every model: identifier and GUID, in the order the memory checks run them.
fn models() -> Vec<(&'static str, String)> {
    crate::models::all()
        .iter()
        .map(|m| (m.identifier, (m.guid)()))
        .collect()
}

/// Life cycles per model in the memory checks (issue 11 asks for 1000).
const CYCLES: &str = "1000";
/// Steps per initialisation in each cycle; few, since the cycles are about allocation.
const CYCLE_STEPS: &str = "3";

/// `cycles`, `closed_loop` and `fmi3_master` built with `extra` compiler flags.
fn memory_programs(
    fmi_headers: &Path,
    out: &Path,
    extra: &[&str],
) -> Result<MemoryPrograms, Error> {
    fs::create_dir_all(out).map_err(io(out))?;
    let cycles = out.join("cycles");
    run(compiler(Language::C, &[fmi_headers, &include_dir()])
        .args(extra)
        .arg(source("cycles.c"))
        .args(["-ldl", "-o"])
        .arg(&cycles))?;
    let closed_loop = out.join("closed_loop");
    run(compiler(Language::C, &[fmi_headers, &include_dir()])
        .args(extra)
        .arg(source("closed_loop.c"))
        .args(["-ldl", "-lm", "-o"])
        .arg(&closed_loop))?;
    Ok(MemoryPrograms {
        cycles,
        closed_loop,
        fmi3: fmi3_program(out, extra)?,
    })
}

/// `prefix…` running the cycles over every model in `unpacked`, then the closed loop, then the
/// FMI 3.0 program over `unpacked/fmi3/` (its loops, refusals and [`CYCLES`] life cycles).
fn run_memory_programs(
    prefix: &[&str],
    env: &[(&str, &str)],
    programs: &MemoryPrograms,
    unpacked: &Path,
    native_traces: &[PathBuf; 2],
    out: &Path,
) -> Result<(), Error> {
    let native_adaptive_trace = native_traces[0].as_path();
    let MemoryPrograms {
        cycles,
        closed_loop,
        fmi3,
    } = programs;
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
    run(&mut command)?;
    let mut command = Command::new(prefix[0]);
    command
        .args(&prefix[1..])
        .arg(fmi3)
        .arg(CYCLES)
        .arg(unpacked.join("fmi3"))
        .args(native_traces)
        .envs(env.iter().copied());
    run(&mut command)
}

/// The memory checks' three programs.
struct MemoryPrograms {
    cycles: PathBuf,
    closed_loop: PathBuf,
    fmi3: PathBuf,
}

/// The memory stage: the closed loop and 1000 life cycles per model under valgrind memcheck,
/// the 2.0 and the 3.0 FMUs, failing on any error and on any definitely or indirectly lost byte.
pub fn valgrind(fmi_headers: &Path, native_traces: &[PathBuf; 2]) -> Result<(), Error> {
    ensure_valgrind()?;
    let out = target_dir().join("c-tests/valgrind");
    let programs = memory_programs(fmi_headers, &out, &["-g"])?;
    let unpacked = target_dir().join("fmu-unpacked");
    for (id, _) in models() {
        unpack(&fmu_dir().join(format!("{id}.fmu")), &unpacked.join(id))?;
    }
    unpack_fmi3(&unpacked.join("fmi3"))?;
    let prefix = [
        "valgrind",
        "--tool=memcheck",
        "--error-exitcode=99",
        "--leak-check=full",
        "--show-leak-kinds=definite,indirect",
        "--errors-for-leak-kinds=definite,indirect",
        "--track-origins=yes",
    ];
    run_memory_programs(&prefix, &[], &programs, &unpacked, native_traces, &out)
}

/// Installs valgrind through apt-get when it is missing (CI machines are fresh).
fn ensure_valgrind() -> Result<(), Error> {
    let missing = Command::new("valgrind").arg("--version").output().is_err();
    ensure_apt(missing, &["valgrind"])
}

/// Installs the Debian `packages` through apt-get when `missing` (`.ci/run` installs them
/// first on CI; this keeps a stage runnable on its own on a fresh machine).
pub fn ensure_apt(missing: bool, packages: &[&str]) -> Result<(), Error> {
    if !missing {
        return Ok(());
    }
    run(Command::new("apt-get").arg("update"))?;
    run(Command::new("apt-get")
        .args(["install", "-y", "--no-install-recommends"])
        .args(packages))
}

/// `cargo xtask sanitize`: the library built with AddressSanitizer (RUSTC_BOOTSTRAP=1,
/// `-Zsanitizer=address`, its own target directory), swapped into copies of the unpacked
/// FMUs, and the same two C programs built with `-fsanitize=address` run over it, with
/// LeakSanitizer on.
pub fn sanitize_command() -> Result<(), Error> {
    crate::package::package_fmus()?;
    let venv = crate::venv::ensure()?;
    let traces = crate::lab::write_traces(&target_dir().join("native-traces"))?;
    address_sanitizer(&venv.fmi_headers, &traces)?;
    thread_sanitizer()
}

/// ThreadSanitizer over `tests/threads_tsan.rs` (16 threads × both controllers through the C
/// functions, a plain program without libtest): the library and the program built with
/// `-Zsanitizer=thread` into their own target directory; any report fails the run.
pub fn thread_sanitizer() -> Result<(), Error> {
    const TRIPLE: &str = "x86_64-unknown-linux-gnu";
    run(crate::workspace::cargo()
        .args([
            "test",
            "--package",
            "hdd-servo-fmu",
            "--test",
            "threads_tsan",
            "--target",
            TRIPLE,
        ])
        .arg("--target-dir")
        .arg(target_dir().join("tsan"))
        .env("RUSTC_BOOTSTRAP", "1")
        // The standard library is not instrumented (no rust-src here for -Zbuild-std), so the
        // check that refuses linking it with instrumented code is waived on purpose; the
        // program has no libtest threads whose uninstrumented channel would report falsely.
        .env(
            "RUSTFLAGS",
            "-Zsanitizer=thread -Cunsafe-allow-abi-mismatch=sanitizer",
        )
        .env("TSAN_OPTIONS", "halt_on_error=1"))
}

/// The ASan + LSan run (see [`sanitize_command`]).
pub fn address_sanitizer(fmi_headers: &Path, native_traces: &[PathBuf; 2]) -> Result<(), Error> {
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
    // The 3.0 FMUs carry the same library under the 3.0 platform folder.
    let fmi3_unpacked = unpack_fmi3(&unpacked.join("fmi3"))?;
    for model in crate::models::fmi3() {
        let id = model.identifier;
        let binary = fmi3_unpacked.join(format!("{id}/binaries/x86_64-linux/{id}.so"));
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
        native_traces,
        &out,
    )
}

/// The host's C compiler with the C tests' warning flags.
pub fn c_compiler() -> Command {
    compiler(Language::C, &[])
}

/// The compiler with the language's warning flags and exactly the given include folders.
fn compiler(language: Language, include: &[&Path]) -> Command {
    let (variable, default, flags) = match language {
        Language::C => ("CC", "cc", CFLAGS),
        Language::Cxx => ("CXX", "c++", CXXFLAGS),
    };
    let program = std::env::var_os(variable).unwrap_or_else(|| default.into());
    let mut command = Command::new(program);
    command.args(flags);
    for dir in include {
        command.arg("-I").arg(dir);
    }
    command
}

/// `include/`, the folder of the generated header.
pub fn include_dir() -> PathBuf {
    root().join(
        Path::new(HEADER_PATH)
            .parent()
            .expect("header is in a folder"),
    )
}

/// `tests/c/<name>`.
pub fn source(name: &str) -> PathBuf {
    root().join("tests/c").join(name)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fmi2::all_functions;

    #[test]
    fn check_types_prints_every_type_the_header_defines() {
        let cpp = fs::read_to_string(source("check_types.cpp")).unwrap();
        let header = crate::codegen::header().unwrap();
        let mut checked = 0;
        for line in header.lines() {
            let Some(definition) = line.strip_prefix("typedef ") else {
                continue;
            };
            if definition.ends_with('{') {
                continue; // an enum or struct, named at its `}` below
            }
            // `typedef T name;`, `typedef R nameTYPE(args);`, `typedef R (*name)(args);`
            let name = if let Some(rest) = definition.split_once("(*") {
                rest.1.split(')').next().unwrap_or_default()
            } else if let Some((head, _)) = definition.split_once('(') {
                head.rsplit([' ', '*']).next().unwrap_or_default()
            } else {
                definition
                    .trim_end_matches(';')
                    .rsplit([' ', '*'])
                    .next()
                    .unwrap_or_default()
            };
            assert!(
                cpp.contains(&format!("TYPE({name});")),
                "check_types.cpp lacks {name}"
            );
            checked += 1;
        }
        // The enums and structs close with `} name;`.
        for line in header.lines().filter(|l| l.starts_with("} fmi")) {
            let name = line.trim_start_matches("} ").trim_end_matches(';');
            assert!(
                cpp.contains(&format!("TYPE({name});")),
                "check_types.cpp lacks {name}"
            );
            checked += 1;
        }
        // FMI 2.0: typedefs, callbacks, functions, enums, structs; then FMI 3.0's.
        assert_eq!(checked, (10 + 4 + 44 + 3 + 2) + (20 + 5 + 75 + 3));
    }

    #[test]
    fn check_prototypes_takes_every_function_through_its_standard_type() {
        let c = fs::read_to_string(source("check_prototypes.c")).unwrap();
        for name in all_functions() {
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

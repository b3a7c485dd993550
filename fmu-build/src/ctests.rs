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

    // The generated header alone must declare all 44: compiled, not linked.
    run(compiler(fmi_headers)
        .arg("-DONLY_GENERATED_HEADER")
        .arg("-c")
        .arg(source("check_prototypes.c"))
        .arg("-o")
        .arg(out.join("check_prototypes_header_only.o")))?;

    // One executable per FMU: each links its binary, so each is checked for all 44 exports.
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
    use crate::fmi2::all_functions;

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

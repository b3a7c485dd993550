//! The C tests: the generated header on its own and against the standard's, and the closed
//! loop through the packaged FMUs from a plain C importer that has only `include/`.

use crate::codegen::HEADER_PATH;
use crate::error::{io, Error};
use crate::package::{fmu_dir, unpack, PLATFORM};
use crate::workspace::{output, root, run, target_dir};
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Warnings are errors, and the code must be plain ISO C99 apart from POSIX `dlopen`.
const CFLAGS: [&str; 5] = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"];
/// The same for C++ users of the header.
const CXXFLAGS: [&str; 5] = ["-std=c++11", "-Wall", "-Wextra", "-Werror", "-pedantic"];

/// The C and C++ compilers, as `CC` and `CXX` name them.
#[derive(Clone, Copy)]
enum Language {
    C,
    Cxx,
}

/// Compiles and runs both C programs against the packaged FMUs in `target/fmu/`.
pub fn run_all(fmi_headers: &Path, native_adaptive_trace: &Path) -> Result<(), Error> {
    let out = target_dir().join("c-tests");
    fs::create_dir_all(&out).map_err(io(&out))?;
    header_checks(fmi_headers, &out)?;
    let unpacked = target_dir().join("fmu-unpacked");
    let mut dirs = Vec::new();
    for id in ["HddPlant", "HddAdaptiveController", "HddPidController"] {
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

    // A C importer with nothing but `include/` on its include path.
    let exe = out.join("closed_loop");
    run(compiler(Language::C, &[&include])
        .arg(source("closed_loop.c"))
        .args(["-ldl", "-lm", "-o"])
        .arg(&exe))?;
    run(Command::new(&exe)
        .arg(&dirs[0].1)
        .arg(&dirs[1].1)
        .arg(native_adaptive_trace)
        .arg(out.join("closed_loop_fmu.csv")))
}

/// `include/hdd_servo.h` compiles on its own as C99 and C++11, after the standard's
/// `fmi2Functions.h` and before it; and its types are the standard's, definition by
/// definition (`check_types.cpp` prints them from either header, the two must agree).
fn header_checks(fmi_headers: &Path, out: &Path) -> Result<(), Error> {
    let header = root().join(HEADER_PATH);
    let standard = fmi_headers.join("fmi2Functions.h");
    let fmi2_functions = Path::new("fmi2Functions.h");
    // (include path, file included first, file compiled)
    let cases: [(&[&Path], Option<&Path>, &Path); 3] = [
        // Alone, with no include path at all.
        (&[], None, &header),
        // After the standard's header: its guards keep the types from being defined twice.
        (&[fmi_headers], Some(fmi2_functions), &header),
        // Before it: the standard's header then finds every type it uses already defined.
        (&[fmi_headers], Some(&header), &standard),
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
fn include_dir() -> PathBuf {
    root().join(
        Path::new(HEADER_PATH)
            .parent()
            .expect("header is in a folder"),
    )
}

fn source(name: &str) -> PathBuf {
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
        for line in header.lines().filter(|l| l.starts_with("} fmi2")) {
            let name = line.trim_start_matches("} ").trim_end_matches(';');
            assert!(
                cpp.contains(&format!("TYPE({name});")),
                "check_types.cpp lacks {name}"
            );
            checked += 1;
        }
        assert_eq!(checked, 10 + 4 + 44 + 3 + 2);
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

//! `cargo xtask`: the project's build automation (an ordinary crate behind a cargo alias).
//!
//! Subcommands: `test`, `codegen [--check]`, `package-fmu`, `reproduce [options]`,
//! `bench [--quick]`.

use std::process::ExitCode;

mod bench;
mod codegen;
mod ctests;
mod error;
mod fmi2;
mod fuzz;
mod header;
mod licenses;
mod models;
mod native;
mod package;
mod portable;
mod testcmd;
mod toolchain;
mod venv;
mod workspace;

mod master;
mod overrides;
mod plots;
mod readme;
mod report;
mod reproduce;
mod ssp;
mod sweep;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some((command, rest)) = args.split_first() else {
        eprintln!(
            "usage: cargo xtask <test|codegen [--check]|package-fmu|reproduce [options]|bench [--quick]|fuzz|sanitize>"
        );
        return ExitCode::FAILURE;
    };
    let result = match command.as_str() {
        "test" => testcmd::run_command(rest).map_err(Into::into),
        "codegen" => codegen::run(rest).map_err(Into::into),
        "package-fmu" => package::run_command(rest).map_err(Into::into),
        "reproduce" => reproduce::run(rest),
        "bench" => bench::run_command(rest).map_err(Into::into),
        "fuzz" => fuzz::run_command(rest).map_err(Into::into),
        "sanitize" => ctests::sanitize_command(rest).map_err(Into::into),
        other => Err(format!("unknown xtask command `{other}`").into()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

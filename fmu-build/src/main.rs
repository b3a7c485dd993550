//! `cargo xtask`: the project's build automation (an ordinary crate behind a cargo alias).
//!
//! Subcommands: `test`, `codegen [--check]`, `package-fmu`, `reproduce [options]`,
//! `sweep [options]`, `bench [--quick]`, `fuzz [options]`, `sanitize`; `cargo xtask help
//! <command>` lists each one's options.

use clap::{Parser, Subcommand};
use std::process::ExitCode;

mod bench;
mod codegen;
mod crossrun;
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

mod plots;
mod readme;
mod report;
mod reproduce;
mod ssp;
mod sweep;

/// The project's build automation: tests, code generation, FMU packaging, the paper's
/// experiment and robustness sweeps.
#[derive(Debug, Parser)]
#[command(name = "cargo xtask", bin_name = "cargo xtask", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Every check in order (fmt, clippy, cargo test, doc, package, venv, C, pytest)
    Test {
        /// Only these stages, kept in the standard order (a comma list)
        #[arg(long, value_name = "STAGES", value_delimiter = ',')]
        only: Vec<String>,
    },
    /// Writes modelDescription/*.xml and include/hdd_servo.h from the models' metadata
    Codegen {
        /// Only report the files that are stale, writing nothing
        #[arg(long)]
        check: bool,
    },
    /// Builds the portable library for every platform and writes the FMUs and the SSP into target/fmu/
    PackageFmu {
        /// Only this platform's binaries (repeatable; default: all)
        #[arg(long, value_name = "NAME", value_parser = toolchain::Platform::ALL.map(toolchain::Platform::name))]
        platform: Vec<String>,
    },
    Reproduce(reproduce::ReproduceArgs),
    Sweep(sweep::run::SweepArgs),
    /// Runs the benches of fmu-bench/ and prints one summary table
    Bench(bench::Options),
    /// Runs the libFuzzer targets of fuzz/ (cargo-fuzz installed on first use)
    Fuzz(fuzz::FuzzArgs),
    /// The AddressSanitizer + LeakSanitizer stage alone
    Sanitize,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result: Result<(), Box<dyn std::error::Error>> = match cli.command {
        Command::Test { only } => testcmd::run_command(&only).map_err(Into::into),
        Command::Codegen { check } => codegen::run(check).map_err(Into::into),
        Command::PackageFmu { platform } => {
            let mut platforms: Vec<_> = platform
                .iter()
                .filter_map(|name| toolchain::Platform::from_name(name))
                .collect();
            if platforms.is_empty() {
                platforms = toolchain::Platform::ALL.to_vec();
            }
            package::package_platforms(&platforms)
                .map(drop)
                .map_err(Into::into)
        }
        Command::Reproduce(args) => reproduce::run(args),
        Command::Sweep(args) => sweep::run::run(args),
        Command::Bench(options) => bench::run_command(options).map_err(Into::into),
        Command::Fuzz(args) => fuzz::run_command(args).map_err(Into::into),
        Command::Sanitize => ctests::sanitize_command().map_err(Into::into),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn the_command_line_is_consistent() {
        Cli::command().debug_assert();
    }

    #[test]
    fn commands_and_their_options_parse() {
        let cli = Cli::try_parse_from(["xtask", "test", "--only", "fmt,pytest"]).unwrap();
        assert!(matches!(cli.command, Command::Test { only } if only == ["fmt", "pytest"]));
        let cli = Cli::try_parse_from(["xtask", "codegen", "--check"]).unwrap();
        assert!(matches!(cli.command, Command::Codegen { check: true }));
        let cli = Cli::try_parse_from(["xtask", "package-fmu"]).unwrap();
        assert!(matches!(cli.command, Command::PackageFmu { platform } if platform.is_empty()));
        let cli = Cli::try_parse_from([
            "xtask",
            "package-fmu",
            "--platform",
            "x86_64-windows",
            "--platform",
            "darwin",
        ])
        .unwrap();
        assert!(
            matches!(cli.command, Command::PackageFmu { platform } if platform == ["x86_64-windows", "darwin"])
        );
        let cli = Cli::try_parse_from(["xtask", "reproduce", "--native"]).unwrap();
        assert!(matches!(cli.command, Command::Reproduce(_)));
        let cli = Cli::try_parse_from(["xtask", "sweep", "--samples", "4"]).unwrap();
        assert!(matches!(cli.command, Command::Sweep(_)));
        let cli = Cli::try_parse_from(["xtask", "bench", "--quick"]).unwrap();
        assert!(matches!(
            cli.command,
            Command::Bench(bench::Options { quick: true })
        ));
        let cli = Cli::try_parse_from(["xtask", "bench"]).unwrap();
        assert!(matches!(
            cli.command,
            Command::Bench(bench::Options { quick: false })
        ));
        let cli = Cli::try_parse_from(["xtask", "fuzz", "--seconds", "5"]).unwrap();
        assert!(matches!(cli.command, Command::Fuzz(_)));
        let cli = Cli::try_parse_from(["xtask", "sanitize"]).unwrap();
        assert!(matches!(cli.command, Command::Sanitize));
        for bad in [
            &["xtask", "lint"][..],
            &["xtask", "package-fmu", "--out"],
            &["xtask", "package-fmu", "--platform", "linux64"],
            &["xtask", "bench", "--fast"],
            &["xtask", "fuzz", "--target", "nope"],
            &["xtask", "sanitize", "extra"],
        ] {
            assert!(Cli::try_parse_from(bad).is_err(), "{bad:?}");
        }
    }
}

//! `cargo xtask`: the project's build automation (an ordinary crate behind a cargo alias).
//!
//! Subcommands: `test`, `codegen [--check]`, `package-fmu`, `reproduce [options]`,
//! `sweep [options]`, `ablation [options]`, `bench [--quick]`, `fuzz [options]`, `sanitize`; `cargo xtask <command>
//! --help` lists each one's options. `reproduce`, `sweep` and `ablation` are the experiments of `lab/`,
//! which the xtask builds optimised and runs on the FMUs it packaged ([`lab`]).

use clap::{Parser, Subcommand};
use std::ffi::OsString;
use std::process::ExitCode;

mod bench;
#[cfg(test)]
mod binary_fixtures;
mod codegen;
mod crossrun;
mod ctests;
mod error;
mod fmi2;
mod fmi3;
mod fuzz;
mod header;
mod lab;
mod licenses;
mod models;
mod package;
mod portable;
mod ssp;
mod testcmd;
mod toolchain;
mod venv;
mod workspace;

/// The project's build automation: code generation, FMU packaging, the tests and checks, the
/// benchmarks, fuzzing and sanitizers; the paper's experiment, the ablation and the robustness sweep run
/// through the lab (`lab/`), built optimised.
#[derive(Debug, Parser)]
#[command(name = "cargo xtask", bin_name = "cargo xtask", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    #[command(about = testcmd::about(), long_about = testcmd::long_about())]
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
    /// Packages the FMUs and runs the paper's experiment through them (`lab reproduce`,
    /// built optimised): table, summary.json, CSVs, Figs 1–5 in target/paper/; `cargo xtask
    /// reproduce --help` lists its options
    #[command(disable_help_flag = true)]
    Reproduce(LabOptions),
    /// Packages the FMUs and runs a population of drives through them, both controllers on
    /// all cores (`lab sweep`, built optimised), into target/sweep/; `cargo xtask sweep --help`
    /// lists its options
    #[command(disable_help_flag = true)]
    Sweep(LabOptions),
    /// Packages the FMUs and runs the paper's experiment with each part of the adaptive law
    /// switched off in turn, the PID tuned at the same effort (`lab ablation`, built optimised),
    /// into target/ablation/; `cargo xtask ablation --help` lists its options
    #[command(disable_help_flag = true)]
    Ablation(LabOptions),
    /// Runs the benches of fmu-bench/ and the lab's sweep (one core, and through
    /// examples/sweep_dask.py), prints one summary table
    Bench(bench::Options),
    /// Runs the libFuzzer targets of fuzz/ (cargo-fuzz installed on first use)
    Fuzz(fuzz::FuzzArgs),
    /// The stages `asan` (the C programs over an AddressSanitizer + LeakSanitizer build) and
    /// `tsan` (16 threads of closed loops under ThreadSanitizer), alone
    Sanitize,
}

/// The options of a `lab` command, handed to it as they are (its own help and errors).
#[derive(Debug, clap::Args)]
struct LabOptions {
    #[arg(
        trailing_var_arg = true,
        allow_hyphen_values = true,
        value_name = "OPTIONS"
    )]
    options: Vec<OsString>,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Test { only } => testcmd::run_command(&only),
        Command::Codegen { check } => codegen::run(check),
        Command::PackageFmu { platform } => {
            let mut platforms: Vec<_> = platform
                .iter()
                .filter_map(|name| toolchain::Platform::from_name(name))
                .collect();
            if platforms.is_empty() {
                platforms = toolchain::Platform::ALL.to_vec();
            }
            package::package_platforms(&platforms).map(drop)
        }
        Command::Reproduce(lab_options) => lab::dispatch("reproduce", &lab_options.options),
        Command::Sweep(lab_options) => lab::dispatch("sweep", &lab_options.options),
        Command::Ablation(lab_options) => lab::dispatch("ablation", &lab_options.options),
        Command::Bench(options) => bench::run_command(options),
        Command::Fuzz(args) => fuzz::run_command(args),
        Command::Sanitize => ctests::sanitize_command(),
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
        assert!(matches!(cli.command, Command::Reproduce(lab) if lab.options == ["--native"]));
        let cli = Cli::try_parse_from(["xtask", "sweep", "--samples", "4", "--help"]).unwrap();
        assert!(
            matches!(cli.command, Command::Sweep(lab) if lab.options == ["--samples", "4", "--help"])
        );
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

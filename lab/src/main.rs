//! `lab`: the experiments on the packaged FMUs, a program of their own.
//!
//! `cargo xtask reproduce` and `cargo xtask sweep` package the FMUs, build this binary
//! optimised and run it with `--fmu-dir`; it never builds anything itself. One subcommand is
//! one line of [`Command`] and one of the `match` in [`main`].

use clap::{Parser, Subcommand};
use std::error::Error;
use std::process::ExitCode;

mod ablation;
mod ablation_sweep;
mod native;
mod plots;
mod readme;
mod report;
mod reproduce;
mod sweep;
mod tune;
mod work_precision;
mod workspace;

/// The experiments on the hdd-servo-fmu FMUs: the paper's reproduction and the population
/// sweep, through the packaged FMUs under the workspace's FMI 2.0 master.
#[derive(Debug, Parser)]
#[command(name = "lab", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    Reproduce(reproduce::ReproduceArgs),
    Ablation(ablation::AblationArgs),
    Sweep(sweep::run::SweepArgs),
    SweepSamples(sweep::samples::SamplesArgs),
    Traces(native::TracesArgs),
    WorkPrecision(work_precision::WorkPrecisionArgs),
}

fn main() -> ExitCode {
    let result: Result<(), Box<dyn Error>> = match Cli::parse().command {
        Command::Reproduce(args) => reproduce::run(args),
        Command::Ablation(args) => ablation::run(args),
        Command::Sweep(args) => sweep::run::run(args),
        Command::SweepSamples(args) => sweep::samples::run(args),
        Command::Traces(args) => native::run_command(args).map_err(Into::into),
        Command::WorkPrecision(args) => work_precision::run(args),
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
    fn each_command_parses_and_unknown_ones_are_refused() {
        for (args, ok) in [
            (&["lab", "reproduce", "--native"][..], true),
            (&["lab", "ablation", "--grid", "3"], true),
            (&["lab", "sweep", "--samples", "4", "--fmu-dir", "f"], true),
            (&["lab", "sweep-samples", "s.csv", "--out", "r.csv"], true),
            (&["lab", "traces", "--out", "d"], true),
            (&["lab", "work-precision", "p.json", "f.png"], true),
            (&["lab", "sweep-samples", "s.csv"], false),
            (&["lab", "package-fmu"], false),
        ] {
            assert_eq!(Cli::try_parse_from(args).is_ok(), ok, "{args:?}");
        }
    }
}

//! The experiments live in `lab/` (binary `lab`): the xtask builds it optimised and runs it
//! with the packaged FMUs as data (`--fmu-dir`), for `reproduce`, `sweep`, the reference
//! traces of the test stages and the bench's sweep row and figure.

use crate::error::Error;
use crate::package::{fmu_dir, package_fmus};
use crate::workspace::{cargo, run, target_dir};
use std::ffi::OsString;
use std::path::PathBuf;
use std::process::Command;

/// Builds `lab` in the release profile (the experiments run optimised, the dependencies are
/// those the benches already compiled) and returns a command that runs it.
pub fn command() -> Result<Command, Error> {
    run(cargo().args(["build", "--release", "--package", "hdd-lab", "--bin", "lab"]))?;
    Ok(Command::new(binary()))
}

/// Where cargo puts the release `lab`.
pub fn binary() -> PathBuf {
    target_dir().join("release").join("lab")
}

/// `cargo xtask reproduce|sweep [OPTIONS]`: packages the FMUs and runs `lab <experiment>
/// --fmu-dir target/fmu/ [OPTIONS]`; a help request goes to the lab alone.
pub fn dispatch(experiment: &str, options: &[OsString]) -> Result<(), Error> {
    let mut lab = command()?;
    lab.arg(experiment);
    if !asks_for_help(options) {
        package_fmus()?;
        lab.arg("--fmu-dir").arg(fmu_dir());
    }
    run(lab.args(options))
}

/// `-h` or `--help` among the options (before a `--`, after which everything is a value).
fn asks_for_help(options: &[OsString]) -> bool {
    options
        .iter()
        .take_while(|o| *o != "--")
        .any(|o| o == "-h" || o == "--help")
}

/// `lab traces`: the native loop's reference traces into `dir` (adaptive.csv, pid.csv).
pub fn write_traces(dir: &std::path::Path) -> Result<[PathBuf; 2], Error> {
    run(command()?.arg("traces").arg("--out").arg(dir))?;
    Ok(["adaptive.csv", "pid.csv"].map(|name| dir.join(name)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_help_request_is_an_option_before_any_double_dash() {
        let options = |list: &[&str]| list.iter().map(OsString::from).collect::<Vec<_>>();
        assert!(asks_for_help(&options(&["--help"])));
        assert!(asks_for_help(&options(&["--native", "-h"])));
        assert!(!asks_for_help(&options(&["--native"])));
        assert!(!asks_for_help(&options(&["--out", "x", "--", "--help"])));
        assert!(!asks_for_help(&options(&["--helpful"])));
    }
}

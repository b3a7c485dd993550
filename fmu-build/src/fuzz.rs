//! `cargo xtask fuzz [--seconds N] [--target T]`: the libFuzzer targets of `fuzz/`, each for
//! N seconds, with cargo-fuzz installed into `target/tools/` when it is missing.
//!
//! Only the stable toolchain exists here: `RUSTC_BOOTSTRAP=1` lets cargo-fuzz's `-Z` flags
//! (the sanitizer and coverage instrumentation) through. New inputs go to
//! `target/fuzz-corpus/<target>/`, read together with the committed seeds in
//! `fuzz/corpus/<target>/`; a crash is written to `fuzz/artifacts/<target>/` and fails the
//! command.

use crate::error::Error;
use crate::workspace::{cargo, root, run, target_dir};
use std::path::PathBuf;
use std::process::Command;

/// The fuzz targets, in the order they run.
pub const TARGETS: [&str; 5] = [
    "fmi_calls",
    "fmi3_calls",
    "me_calls",
    "state_bytes",
    "plant_numerics",
];

/// The cargo-fuzz release the command installs (pinned, so runs are reproducible).
const CARGO_FUZZ_VERSION: &str = "0.13.1";

/// `cargo xtask fuzz`: run the libFuzzer targets of `fuzz/`.
#[derive(clap::Args, Debug)]
pub struct FuzzArgs {
    /// Seconds per target.
    #[arg(long, default_value_t = 60)]
    seconds: u64,
    /// Run only this target (default: all of them).
    #[arg(long, value_parser = clap::builder::PossibleValuesParser::new(TARGETS))]
    target: Option<String>,
}

pub fn run_command(args: FuzzArgs) -> Result<(), Error> {
    let tool = ensure_cargo_fuzz()?;
    let targets: Vec<&str> = match &args.target {
        Some(t) => vec![t.as_str()],
        None => TARGETS.to_vec(),
    };
    for target in targets {
        let corpus = target_dir().join("fuzz-corpus").join(target);
        std::fs::create_dir_all(&corpus).map_err(crate::error::io(&corpus))?;
        run(fuzz_command(&tool)
            .args(["run", "--release", "--debug-assertions", target])
            .arg(&corpus)
            .arg(root().join("fuzz/corpus").join(target))
            .arg("--")
            .arg(format!("-max_total_time={}", args.seconds))
            .args([
                "-timeout=20",
                "-rss_limit_mb=4096",
                "-max_len=4096",
                "-len_control=10",
                "-print_final_stats=1",
            ]))?;
    }
    Ok(())
}

/// `cargo fuzz` with the environment it needs on a stable toolchain.
fn fuzz_command(tool: &PathBuf) -> Command {
    let mut command = Command::new(tool);
    command
        .current_dir(root().join("fuzz"))
        .env("RUSTC_BOOTSTRAP", "1")
        .env("CARGO_TARGET_DIR", target_dir().join("fuzz"));
    command
}

/// `target/tools/bin/cargo-fuzz`, installed there first if it is not yet.
fn ensure_cargo_fuzz() -> Result<PathBuf, Error> {
    let tools = target_dir().join("tools");
    let tool = tools.join("bin/cargo-fuzz");
    if !tool.exists() {
        run(cargo()
            .args([
                "install",
                "cargo-fuzz",
                "--locked",
                "--version",
                CARGO_FUZZ_VERSION,
                "--root",
            ])
            .arg(&tools))?;
    }
    Ok(tool)
}

//! `lab traces`: the native closed loop's traces that the FMU-based tests (C and Python)
//! compare against.

use hdd_servo_fmu::adaptive::AdaptiveParams;
use hdd_servo_fmu::closed_loop::{run, ControllerConfig, LoopConfig, LoopError, Sample};
use hdd_servo_fmu::pid::PidParams;
use std::fmt::{self, Write as _};
use std::fs;
use std::path::{Path, PathBuf};

/// `lab traces`'s command line.
#[derive(Debug, Clone, clap::Args)]
#[command(
    about = "Writes the native loop's reference traces adaptive.csv and pid.csv (the paper's 1 s) for the C and Python suites"
)]
pub struct TracesArgs {
    /// Output folder
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
}

/// Why the traces could not be written.
#[derive(Debug)]
pub enum Error {
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    NativeLoop(LoopError),
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io { path, source } => write!(f, "{}: {source}", path.display()),
            Self::NativeLoop(e) => write!(f, "native closed loop: {e}"),
        }
    }
}

impl std::error::Error for Error {}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| Error::Io {
        path: path.to_owned(),
        source,
    }
}

pub fn run_command(args: TracesArgs) -> Result<(), Error> {
    for path in write_traces(&args.out)? {
        println!("wrote {}", path.display());
    }
    Ok(())
}

/// Length of the reference runs in seconds: long enough for the transient and the adaptation to
/// matter, short enough for a test.
pub const T_END: f64 = 1.0;

/// Writes `adaptive.csv` and `pid.csv` (SPEC §5 defaults, `T_END` seconds) into `dir`;
/// returns their paths in that order.
pub fn write_traces(dir: &Path) -> Result<[PathBuf; 2], Error> {
    fs::create_dir_all(dir).map_err(io(dir))?;
    let adaptive = write_trace(dir, ControllerConfig::Adaptive(AdaptiveParams::default()))?;
    let pid = write_trace(dir, ControllerConfig::Pid(PidParams::default()))?;
    Ok([adaptive, pid])
}

fn write_trace(dir: &Path, controller: ControllerConfig) -> Result<PathBuf, Error> {
    let config = LoopConfig {
        t_end: T_END,
        ..LoopConfig::paper(controller)
    };
    let result = run(&config, |_| {}).map_err(Error::NativeLoop)?;
    let path = dir.join(format!("{}.csv", controller.name()));
    fs::write(&path, csv(&result.trace)).map_err(io(&path))?;
    Ok(path)
}

/// The trace as CSV, floats in Rust's shortest round-trip form.
pub fn csv(trace: &[Sample]) -> String {
    let mut text = String::with_capacity(trace.len() * 160);
    text.push_str(Sample::CSV_HEADER);
    text.push('\n');
    for sample in trace {
        let _ = writeln!(text, "{}", sample.csv_row());
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn traces_hold_every_millisecond_and_start_at_the_paper_values() {
        let dir = std::env::temp_dir().join(format!("native-traces-{}", std::process::id()));
        let [adaptive, pid] = write_traces(&dir).unwrap();
        for path in [&adaptive, &pid] {
            let text = fs::read_to_string(path).unwrap();
            let mut lines = text.lines();
            assert_eq!(lines.next(), Some(Sample::CSV_HEADER));
            let rows: Vec<Vec<f64>> = lines
                .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
                .collect();
            assert_eq!(rows.len(), 1001, "{}", path.display());
            for (i, row) in rows.iter().enumerate() {
                assert!((row[0] - i as f64 * 1e-3).abs() < 1e-12, "t of row {i}");
            }
            // SPEC §6: u(0) = −k·r(0) = −10·(ė(0) + λ·e(0)) = −10·(0 − 5) for both laws.
            assert_eq!(rows[0][4], 50.0, "u(0) in {}", path.display());
        }
        fs::remove_dir_all(&dir).unwrap();
    }
}

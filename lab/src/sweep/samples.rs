//! `lab sweep-samples`: some rows of a sweep's `samples.csv` run exactly as `sweep` runs them,
//! into their `results.csv` rows. Each task of `examples/sweep_dask.py` hands its chunk of
//! samples to this command, so a cluster runs the sweep at this program's speed.

use super::design::{Design, ParamSpread, SpreadError};
use super::records::{self, RecordError, RunSettings};
use super::run::run_samples;
use crate::workspace::FmuDir;
use indicatif::ProgressBar;
use std::error::Error;
use std::fmt;
use std::path::{Path, PathBuf};

/// `lab sweep-samples`'s command line.
#[derive(Debug, Clone, clap::Args)]
#[command(
    about = "Runs the rows of a samples.csv (with the design.json `sweep` writes beside it) as `sweep` runs them, into their results.csv rows"
)]
pub struct SamplesArgs {
    /// A samples.csv as `sweep` writes it, or any subset of its rows; the run settings come
    /// from design.json in the same folder
    #[arg(value_name = "SAMPLES.csv")]
    samples: PathBuf,
    /// The results.csv to write: one row per sample and controller, in sample order
    #[arg(long, value_name = "RESULTS.csv")]
    out: PathBuf,
    #[command(flatten)]
    fmus: FmuDir,
}

/// Why the samples could not be run.
#[derive(Debug)]
pub enum SamplesError {
    Record(RecordError),
    Spread(SpreadError),
    /// The columns of `samples.csv` are not the parameters of `design.json`'s spreads.
    Columns {
        path: PathBuf,
        columns: Vec<String>,
        design: Vec<String>,
    },
}

impl fmt::Display for SamplesError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Record(e) => e.fmt(f),
            Self::Spread(e) => write!(f, "design.json: {e}"),
            Self::Columns {
                path,
                columns,
                design,
            } => write!(
                f,
                "{}: columns {columns:?} are not design.json's parameters {design:?}",
                path.display()
            ),
        }
    }
}

impl Error for SamplesError {}

/// `design.json` beside `samples`, read back.
pub fn settings(samples: &Path) -> Result<RunSettings, RecordError> {
    let path = samples.with_file_name("design.json");
    let text = std::fs::read_to_string(&path).map_err(|source| RecordError::Io {
        path: path.clone(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|source| RecordError::Json { path, source })
}

/// The design the settings were written from.
pub fn design(settings: &RunSettings) -> Result<Design, SpreadError> {
    Ok(Design {
        method: settings.method,
        samples: settings.samples,
        seed: settings.seed,
        t_end: settings.t_end,
        step: settings.step,
        controllers: settings.controllers.clone(),
        lambda: settings.lambda,
        spread: settings
            .spread
            .iter()
            .map(|s| ParamSpread::parse(s))
            .collect::<Result<_, _>>()?,
    })
}

pub fn run(args: SamplesArgs) -> Result<(), Box<dyn Error>> {
    let settings = settings(&args.samples).map_err(SamplesError::Record)?;
    let design = design(&settings).map_err(SamplesError::Spread)?;
    let plan = design.plan()?;
    let (columns, samples) = records::read_samples(&args.samples).map_err(SamplesError::Record)?;
    if columns != plan.names() {
        return Err(SamplesError::Columns {
            path: args.samples,
            columns,
            design: plan.names().iter().map(|n| n.to_string()).collect(),
        }
        .into());
    }
    let opened = args.fmus.open()?;
    let mut rows = run_samples(
        &opened.fmus,
        &design,
        &plan,
        &samples,
        &ProgressBar::hidden(),
    );
    rows.sort_by_key(|r| (r.sample, r.controller));
    records::write_results(&args.out, &rows).map_err(SamplesError::Record)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::design::Sample;
    use crate::workspace::tests::packaged;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        args: SamplesArgs,
    }

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("sweep-samples-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    fn samples_command(samples: &Path, out: &Path) -> Result<(), String> {
        let fmus = packaged();
        let cli = Cli::try_parse_from([
            "sweep-samples".as_ref(),
            samples.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
            "--fmu-dir".as_ref(),
            fmus.as_os_str(),
        ])
        .map_err(|e| e.to_string())?;
        run(cli.args).map_err(|e| e.to_string())
    }

    #[test]
    fn a_chunk_of_a_sweep_gives_the_sweeps_rows_for_its_samples_byte_for_byte() {
        let design = Design {
            samples: 6,
            t_end: 0.05,
            ..Design::default()
        };
        let whole = scratch("whole");
        let opened = FmuDir::at(packaged()).open().unwrap();
        crate::sweep::run::sweep(&opened.fmus, &design, &whole, &ProgressBar::hidden()).unwrap();
        // Samples 4 and 1, in that order, in a folder of their own with the same design.json.
        let chunk = scratch("chunk");
        std::fs::create_dir_all(&chunk).unwrap();
        std::fs::copy(whole.join("design.json"), chunk.join("design.json")).unwrap();
        let text = std::fs::read_to_string(whole.join("samples.csv")).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        let picked = [lines[0], lines[5], lines[2]].join("\n") + "\n";
        std::fs::write(chunk.join("samples.csv"), picked).unwrap();
        samples_command(&chunk.join("samples.csv"), &chunk.join("results.csv")).unwrap();
        let [all, part] =
            [&whole, &chunk].map(|d| std::fs::read_to_string(d.join("results.csv")).unwrap());
        let all: Vec<&str> = all.lines().collect();
        // The header, then samples 1 and 4 (two controllers each) as the whole sweep wrote them.
        let expected = [all[0], all[3], all[4], all[9], all[10]].join("\n") + "\n";
        assert_eq!(part, expected);
        assert!(all[3].starts_with("1,adaptive,") && all[10].starts_with("4,pid,"));
        for dir in [whole, chunk] {
            std::fs::remove_dir_all(dir).unwrap();
        }
    }

    #[test]
    fn settings_round_trip_to_the_design_and_bad_columns_are_refused() {
        let design = Design::default();
        assert_eq!(super::design(&RunSettings::of(&design)).unwrap(), design);
        let dir = scratch("columns");
        let plan = design.plan().unwrap();
        let sample = Sample {
            index: 0,
            values: plan.sample(0).values,
        };
        crate::sweep::write_samples(&dir, &design, &plan, &[sample]).unwrap();
        let text = std::fs::read_to_string(dir.join("samples.csv")).unwrap();
        let renamed = text.replacen("sigma0", "sigma9", 1);
        std::fs::write(dir.join("samples.csv"), renamed).unwrap();
        let message = samples_command(&dir.join("samples.csv"), &dir.join("r.csv")).unwrap_err();
        assert!(
            message.contains("sigma9") && message.contains("design.json"),
            "{message}"
        );
        std::fs::remove_file(dir.join("design.json")).unwrap();
        let message = samples_command(&dir.join("samples.csv"), &dir.join("r.csv")).unwrap_err();
        assert!(message.contains("design.json"), "{message}");
        std::fs::remove_dir_all(dir).unwrap();
    }
}

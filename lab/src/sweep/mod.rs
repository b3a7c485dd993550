//! Robustness sweeps (issue 9): a sample design over named FMU parameters ([`design`]), the
//! files a sweep writes ([`records`]), its statistics ([`stats`]) and figures ([`figures`]).
//!
//! [`run`] is `cargo xtask sweep`: the samples through the FMUs on all cores; [`docs`] the
//! README's block.
//!
//! A sweep is: [`design::Design`] → [`design::Design::plan`] → [`design::Plan::sample`] for
//! each index (any order, any thread) → [`write_samples`] → per sample and controller the
//! master's `Metrics` as [`records::ResultRow::ok`] or a [`records::ResultRow::failed`] with the
//! FMU's message → [`write_results`] (results.csv, summary.json, the figures).
pub mod design;
pub mod docs;
pub mod figures;
pub mod records;
pub mod run;
pub mod samples;
pub mod stats;

use crate::plots::PlotError;
use design::{Design, Plan, Sample};
use records::{RecordError, ResultRow, RunSettings};
use stats::Summary;
use std::fmt;
use std::path::{Path, PathBuf};

/// Why a sweep's output could not be written.
#[derive(Debug)]
pub enum SweepError {
    Record(RecordError),
    Plot(PlotError),
}

impl fmt::Display for SweepError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Record(e) => e.fmt(f),
            Self::Plot(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for SweepError {}

impl From<RecordError> for SweepError {
    fn from(e: RecordError) -> Self {
        Self::Record(e)
    }
}

impl From<PlotError> for SweepError {
    fn from(e: PlotError) -> Self {
        Self::Plot(e)
    }
}

/// Creates `dir` and writes `samples.csv` and `design.json` into it: what
/// `examples/sweep_dask.py` reads.
pub fn write_samples(
    dir: &Path,
    design: &Design,
    plan: &Plan,
    samples: &[Sample],
) -> Result<(), SweepError> {
    std::fs::create_dir_all(dir).map_err(|source| RecordError::Io {
        path: dir.to_owned(),
        source,
    })?;
    Ok(records::write_samples(dir, design, plan, samples)?)
}

/// What [`write_results`] wrote.
#[derive(Debug)]
pub struct Written {
    pub summary: Summary,
    pub files: Vec<PathBuf>,
}

/// Writes `results.csv`, `summary.json` and the figures into `dir` (which [`write_samples`]
/// made), with `results` sorted by sample and controller so the files do not depend on the
/// order the runs finished in.
pub fn write_results(
    dir: &Path,
    settings: RunSettings,
    names: &[String],
    samples: &[Sample],
    mut results: Vec<ResultRow>,
) -> Result<Written, SweepError> {
    results.sort_by_key(|r| (r.sample, r.controller));
    let csv = dir.join("results.csv");
    records::write_results(&csv, &results)?;
    let summary = stats::summarise(settings, names, samples, &results);
    let json = dir.join("summary.json");
    let text = serde_json::to_string_pretty(&summary).map_err(|source| RecordError::Json {
        path: json.clone(),
        source,
    })?;
    std::fs::write(&json, text + "\n").map_err(|source| RecordError::Io {
        path: json.clone(),
        source,
    })?;
    let mut files = vec![csv, json];
    files.extend(figures::figures(dir, &summary, names, samples, &results)?);
    Ok(Written { summary, files })
}

#[cfg(test)]
mod tests {
    //! The writers end to end on made-up results (the runs themselves come with the master).

    use super::design::tests::design;
    use super::design::{Controller, Method};
    use super::*;
    use hdd_servo_fmu::closed_loop::Metrics;

    #[test]
    fn a_sweep_writes_its_files_and_figures_independent_of_the_run_order() {
        let dir = std::env::temp_dir().join(format!("sweep-files-{}", std::process::id()));
        let design = design(
            Method::LatinHypercube,
            40,
            &["m=±20%", "fc=±30%", "d_amp=0..0.3"],
        );
        let plan = design.plan().unwrap();
        let samples = plan.samples();
        write_samples(&dir, &design, &plan, &samples).unwrap();
        // A stand-in response: the error grows with the mass, the PID's tenfold; sample 7
        // "refused" by the plant.
        let mut results = Vec::new();
        for s in samples.iter().rev() {
            for c in [Controller::Pid, Controller::Adaptive] {
                if s.index == 7 {
                    results.push(ResultRow::failed(7, c, "parameter `fc` must be <= `fs`"));
                    continue;
                }
                let scale = if c == Controller::Pid { 10.0 } else { 1.0 };
                let m = Metrics {
                    rms_error: scale * 0.05 * s.values[0] * s.values[0],
                    rms_u: 18.0,
                    max_abs_u: 50.0,
                    ..Metrics::default()
                };
                results.push(ResultRow::ok(s.index, c, &m));
            }
        }
        let names: Vec<String> = plan.names().iter().map(|n| n.to_string()).collect();
        let settings = RunSettings::of(&design);
        let written =
            write_results(&dir, settings.clone(), &names, &samples, results.clone()).unwrap();
        let s = &written.summary;
        assert_eq!(s.controllers[0].failed, 1);
        assert_eq!(s.paired.unwrap().pairs, 39);
        assert_eq!(s.paired.unwrap().fraction, 1.0);
        let influential = s.most_influential.as_ref().unwrap();
        assert_eq!(influential.parameter, "m");
        assert_eq!(influential.spearman, 1.0);
        for f in &written.files {
            assert!(f.is_file(), "{}", f.display());
        }
        let png = std::fs::read(dir.join("sweep_rms_vs_parameter.png")).unwrap();
        assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"));
        let first = std::fs::read_to_string(dir.join("results.csv")).unwrap();
        let summary = std::fs::read_to_string(dir.join("summary.json")).unwrap();
        // The same rows in another order give the same files.
        results.reverse();
        write_results(&dir, settings, &names, &samples, results).unwrap();
        assert_eq!(
            std::fs::read_to_string(dir.join("results.csv")).unwrap(),
            first
        );
        assert_eq!(
            std::fs::read_to_string(dir.join("summary.json")).unwrap(),
            summary
        );
        assert!(
            first.lines().nth(1).unwrap().starts_with("0,adaptive,ok,"),
            "{first}"
        );
        if std::env::var_os("SWEEP_KEEP_FIGURES").is_none() {
            std::fs::remove_dir_all(&dir).unwrap();
        } else {
            println!("sweep files kept in {}", dir.display());
        }
    }
}

//! The sweep's files: `samples.csv`, `design.json`, `results.csv` (serde records written with
//! the `csv` crate), and their readers.

use super::design::{Controller, Design, Method, Plan, Sample};
use hdd_servo_fmu::closed_loop::Metrics;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::{Path, PathBuf};

/// Why a sweep file could not be written or read.
#[derive(Debug)]
pub enum RecordError {
    Csv {
        path: PathBuf,
        source: csv::Error,
    },
    Json {
        path: PathBuf,
        source: serde_json::Error,
    },
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// `samples.csv` whose header is not `sample` and the parameter names.
    Header {
        path: PathBuf,
        found: Vec<String>,
    },
}

impl fmt::Display for RecordError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Csv { path, source } => write!(f, "{}: {source}", path.display()),
            Self::Json { path, source } => write!(f, "{}: {source}", path.display()),
            Self::Io { path, source } => write!(f, "{}: {source}", path.display()),
            Self::Header { path, found } => write!(
                f,
                "{}: expected a header `sample,<parameter>,…`, found {found:?}",
                path.display()
            ),
        }
    }
}

impl std::error::Error for RecordError {}

fn csv_error(path: &Path) -> impl Fn(csv::Error) -> RecordError + '_ {
    move |source| RecordError::Csv {
        path: path.to_owned(),
        source,
    }
}

/// The run settings that travel beside `samples.csv` for `examples/sweep_dask.py`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSettings {
    pub t_end: f64,
    pub step: f64,
    pub controllers: Vec<Controller>,
    pub lambda: f64,
    pub seed: u64,
    pub method: Method,
    pub samples: usize,
    /// The `NAME=SPREAD` of each column of `samples.csv`, in column order.
    pub spread: Vec<String>,
}

impl RunSettings {
    pub fn of(design: &Design) -> Self {
        Self {
            t_end: design.t_end,
            step: design.step,
            controllers: design.controllers.clone(),
            lambda: design.lambda,
            seed: design.seed,
            method: design.method,
            samples: design.samples,
            spread: design.spread.iter().map(|s| s.arg()).collect(),
        }
    }
}

/// Writes `samples.csv` (`sample,<name>,…`, one row per sample) and `design.json` into `dir`.
pub fn write_samples(
    dir: &Path,
    design: &Design,
    plan: &Plan,
    samples: &[Sample],
) -> Result<(), RecordError> {
    let path = dir.join("samples.csv");
    let mut writer = csv::Writer::from_path(&path).map_err(csv_error(&path))?;
    let header = std::iter::once("sample").chain(plan.names());
    writer.write_record(header).map_err(csv_error(&path))?;
    for s in samples {
        let row = std::iter::once(s.index.to_string()).chain(s.values.iter().map(f64::to_string));
        writer.write_record(row).map_err(csv_error(&path))?;
    }
    writer.flush().map_err(|source| RecordError::Io {
        path: path.clone(),
        source,
    })?;
    let json = dir.join("design.json");
    let text = serde_json::to_string_pretty(&RunSettings::of(design)).map_err(|source| {
        RecordError::Json {
            path: json.clone(),
            source,
        }
    })?;
    std::fs::write(&json, text + "\n").map_err(|source| RecordError::Io { path: json, source })
}

/// `samples.csv` read back: the parameter names and the samples (`lab sweep-samples` reads a
/// chunk of one).
pub fn read_samples(path: &Path) -> Result<(Vec<String>, Vec<Sample>), RecordError> {
    let mut reader = csv::Reader::from_path(path).map_err(csv_error(path))?;
    let header: Vec<String> = reader
        .headers()
        .map_err(csv_error(path))?
        .iter()
        .map(str::to_owned)
        .collect();
    let Some(("sample", names)) = header.split_first().map(|(f, r)| (f.as_str(), r)) else {
        return Err(RecordError::Header {
            path: path.to_owned(),
            found: header,
        });
    };
    let names = names.to_vec();
    let mut samples = Vec::new();
    for row in reader.deserialize() {
        let (index, values): (usize, Vec<f64>) = row.map_err(csv_error(path))?;
        samples.push(Sample { index, values });
    }
    Ok((names, samples))
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    Ok,
    Failed,
}

/// One row of `results.csv`: one sample under one controller. Metrics are empty on a failed
/// run, and the estimates on the PID's (it has none).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResultRow {
    pub sample: usize,
    pub controller: Controller,
    pub status: Status,
    pub rms_error: Option<f64>,
    /// Over `t ≥ 5 s`, as [`hdd_servo_fmu::closed_loop::Recorder`] takes it (NaN for t_end < 5).
    pub rms_error_after_5s: Option<f64>,
    pub max_abs_error_after_2s: Option<f64>,
    pub rms_u: Option<f64>,
    pub max_abs_u: Option<f64>,
    #[serde(rename = "final_W_norm")]
    pub final_w_norm: Option<f64>,
    pub final_sigma_hat: Option<f64>,
    pub final_m_hat: Option<f64>,
    pub final_phi_hat: Option<f64>,
    /// Why the run failed (the FMU's logged message when it refused); empty when it ran.
    pub reason: String,
}

impl ResultRow {
    /// A finished run.
    pub fn ok(sample: usize, controller: Controller, m: &Metrics) -> Self {
        let estimate = |v: f64| (controller == Controller::Adaptive).then_some(v);
        Self {
            sample,
            controller,
            status: Status::Ok,
            rms_error: Some(m.rms_error),
            rms_error_after_5s: Some(m.rms_error_after_5s),
            max_abs_error_after_2s: Some(m.max_abs_error_after_2s),
            rms_u: Some(m.rms_u),
            max_abs_u: Some(m.max_abs_u),
            final_w_norm: estimate(m.final_w_norm),
            final_sigma_hat: estimate(m.final_sigma_hat),
            final_m_hat: estimate(m.final_m_hat),
            final_phi_hat: estimate(m.final_phi_hat),
            reason: String::new(),
        }
    }

    /// A run that failed with `reason`.
    pub fn failed(sample: usize, controller: Controller, reason: impl Into<String>) -> Self {
        Self {
            sample,
            controller,
            status: Status::Failed,
            rms_error: None,
            rms_error_after_5s: None,
            max_abs_error_after_2s: None,
            rms_u: None,
            max_abs_u: None,
            final_w_norm: None,
            final_sigma_hat: None,
            final_m_hat: None,
            final_phi_hat: None,
            reason: reason.into(),
        }
    }
}

/// Writes `rows` to `path` (header from the field names).
pub fn write_results(path: &Path, rows: &[ResultRow]) -> Result<(), RecordError> {
    let mut writer = csv::Writer::from_path(path).map_err(csv_error(path))?;
    for row in rows {
        writer.serialize(row).map_err(csv_error(path))?;
    }
    writer.flush().map_err(|source| RecordError::Io {
        path: path.to_owned(),
        source,
    })
}

/// `results.csv` read back (also the one `examples/sweep_dask.py` writes; the tests' reader).
#[cfg(test)]
pub fn read_results(path: &Path) -> Result<Vec<ResultRow>, RecordError> {
    let mut reader = csv::Reader::from_path(path).map_err(csv_error(path))?;
    reader
        .deserialize()
        .collect::<Result<_, _>>()
        .map_err(csv_error(path))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::design::tests::design;

    pub(crate) fn temp_dir(test: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("sweep-{test}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn samples_and_results_read_back_as_written() {
        let dir = temp_dir("records");
        let design = design(Method::LatinHypercube, 5, &["m=±20%", "d_amp=0..0.3"]);
        let plan = design.plan().unwrap();
        let samples = plan.samples();
        write_samples(&dir, &design, &plan, &samples).unwrap();
        let (names, read) = read_samples(&dir.join("samples.csv")).unwrap();
        assert_eq!(names, ["m", "d_amp"]);
        // Rust's shortest round-trip formatting: the values come back bit for bit.
        assert_eq!(read, samples);
        let text = std::fs::read_to_string(dir.join("samples.csv")).unwrap();
        assert!(text.starts_with("sample,m,d_amp\n0,"), "{text}");
        let settings: RunSettings =
            serde_json::from_str(&std::fs::read_to_string(dir.join("design.json")).unwrap())
                .unwrap();
        assert_eq!(settings, RunSettings::of(&design));
        let json = std::fs::read_to_string(dir.join("design.json")).unwrap();
        assert!(
            json.contains("\"controllers\": [\n    \"adaptive\",\n    \"pid\""),
            "{json}"
        );

        let metrics = Metrics {
            rms_error: 0.056,
            rms_error_after_5s: f64::NAN,
            final_w_norm: 0.03,
            ..Metrics::default()
        };
        let rows = vec![
            ResultRow::ok(0, Controller::Adaptive, &metrics),
            ResultRow::ok(0, Controller::Pid, &metrics),
            ResultRow::failed(
                1,
                Controller::Adaptive,
                "parameter `fc` = 1.2 must be <= `fs`, \"quoted\"",
            ),
        ];
        let path = dir.join("results.csv");
        write_results(&path, &rows).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let header = text.lines().next().unwrap();
        assert_eq!(
            header,
            "sample,controller,status,rms_error,rms_error_after_5s,max_abs_error_after_2s,\
             rms_u,max_abs_u,final_W_norm,final_sigma_hat,final_m_hat,final_phi_hat,reason"
        );
        let back = read_results(&path).unwrap();
        // Compared through Debug, where NaN equals NaN.
        assert_eq!(format!("{back:?}"), format!("{rows:?}"));
        // NaN is written as `NaN` and reads back as NaN; the PID's estimates are empty.
        assert!(back[0].rms_error_after_5s.unwrap().is_nan());
        assert_eq!(back[1].final_w_norm, None);
        assert!(
            text.lines()
                .nth(2)
                .unwrap()
                .starts_with("0,pid,ok,0.056,NaN,"),
            "{text}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_samples_file_without_the_sample_column_is_refused() {
        let dir = temp_dir("header");
        let path = dir.join("samples.csv");
        std::fs::write(&path, "index,m\n0,1.0\n").unwrap();
        assert!(matches!(
            read_samples(&path),
            Err(RecordError::Header { .. })
        ));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

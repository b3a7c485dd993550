//! What `reproduce` writes: `summary.json`, one CSV trace per run, and the printed table.

use hdd_servo_fmu::closed_loop::{Metrics, Sample};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

/// Which controller a run used, with the adaptive law's `λ`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RunKind {
    Adaptive { lambda: f64 },
    Pid,
}

impl RunKind {
    pub fn controller(&self) -> &'static str {
        match self {
            Self::Adaptive { .. } => "adaptive",
            Self::Pid => "pid",
        }
    }

    /// `λ` for adaptive runs; the PID has none.
    pub fn lambda(&self) -> Option<f64> {
        match *self {
            Self::Adaptive { lambda } => Some(lambda),
            Self::Pid => None,
        }
    }

    /// Short name, also the trace's file stem: `adaptive_lambda1`, `adaptive_lambda0.1`, `pid`.
    pub fn label(&self) -> String {
        match self {
            Self::Adaptive { lambda } => format!("adaptive_lambda{lambda}"),
            Self::Pid => "pid".to_owned(),
        }
    }

    pub fn trace_file(&self) -> String {
        format!("{}.csv", self.label())
    }
}

/// A finished run as it goes into the report.
#[derive(Debug, Clone)]
pub struct RunRecord {
    pub kind: RunKind,
    pub through: &'static str,
    pub step: f64,
    pub t_end: f64,
    pub metrics: Metrics,
    pub trace: Vec<Sample>,
}

/// One entry of `summary.json`'s `runs`.
#[derive(Debug, Serialize)]
struct RunSummary<'a> {
    controller: &'static str,
    /// `null` for the PID.
    lambda: Option<f64>,
    through: &'static str,
    step: f64,
    t_end: f64,
    trace: String,
    #[serde(flatten)]
    metrics: &'a Metrics,
}

#[derive(Debug, Serialize)]
struct Summary<'a> {
    /// `--param` values that differ from the defaults of SPEC §1–§3.
    parameters: BTreeMap<String, f64>,
    runs: Vec<RunSummary<'a>>,
}

/// Writes `summary.json` into `dir`.
pub fn write_summary(
    dir: &Path,
    runs: &[RunRecord],
    parameters: BTreeMap<String, f64>,
) -> io::Result<()> {
    let summary = Summary {
        parameters,
        runs: runs
            .iter()
            .map(|r| RunSummary {
                controller: r.kind.controller(),
                lambda: r.kind.lambda(),
                through: r.through,
                step: r.step,
                t_end: r.t_end,
                trace: r.kind.trace_file(),
                metrics: &r.metrics,
            })
            .collect(),
    };
    let mut out = BufWriter::new(File::create(dir.join("summary.json"))?);
    serde_json::to_writer_pretty(&mut out, &summary)?;
    writeln!(out)?;
    out.flush()
}

/// Writes the run's trace as `<label>.csv` into `dir`; floats at full (round-trip) precision.
pub fn write_trace(dir: &Path, run: &RunRecord) -> io::Result<()> {
    let mut out = BufWriter::new(File::create(dir.join(run.kind.trace_file()))?);
    writeln!(out, "{}", Sample::CSV_HEADER)?;
    for s in &run.trace {
        writeln!(out, "{}", s.csv_row())?;
    }
    out.flush()
}

/// One line per run, for the console while the runs finish.
pub fn one_line(run: &RunRecord) -> String {
    let m = &run.metrics;
    format!(
        "{:<20} RMS e {:.5}  max|e| after 2 s {:.5}  max|u| {:.3}",
        run.kind.label(),
        m.rms_error,
        m.max_abs_error_after_2s,
        m.max_abs_u
    )
}

/// The results table (columns as in `summary.json`; estimates blank for the PID).
pub fn table(runs: &[RunRecord]) -> String {
    const HEADER: [&str; 11] = [
        "controller",
        "lambda",
        "RMS e",
        "RMS e t>=5",
        "max|e| t>=2",
        "RMS u",
        "max|u|",
        "|W| end",
        "sigma^ end",
        "m^ end",
        "phi^ end",
    ];
    let mut rows = vec![HEADER.map(str::to_owned).to_vec()];
    for r in runs {
        let m = &r.metrics;
        let estimate = |v: f64| match r.kind {
            RunKind::Adaptive { .. } => format!("{v:.4}"),
            RunKind::Pid => "-".to_owned(),
        };
        rows.push(vec![
            r.kind.controller().to_owned(),
            r.kind.lambda().map_or("-".to_owned(), |l| l.to_string()),
            format!("{:.5}", m.rms_error),
            format!("{:.5}", m.rms_error_after_5s),
            format!("{:.5}", m.max_abs_error_after_2s),
            format!("{:.4}", m.rms_u),
            format!("{:.4}", m.max_abs_u),
            estimate(m.final_w_norm),
            estimate(m.final_sigma_hat),
            estimate(m.final_m_hat),
            estimate(m.final_phi_hat),
        ]);
    }
    let widths: Vec<usize> = (0..HEADER.len())
        .map(|c| rows.iter().map(|row| row[c].len()).max().unwrap_or(0))
        .collect();
    let mut text = String::new();
    for (i, row) in rows.iter().enumerate() {
        let cells: Vec<String> = row
            .iter()
            .zip(&widths)
            .enumerate()
            // Names left, numbers right.
            .map(|(c, (cell, w))| match c {
                0 => format!("{cell:<w$}"),
                _ => format!("{cell:>w$}"),
            })
            .collect();
        let _ = writeln!(text, "{}", cells.join("  ").trim_end());
        if i == 0 {
            let rule: usize = widths.iter().sum::<usize>() + 2 * (widths.len() - 1);
            let _ = writeln!(text, "{}", "-".repeat(rule));
        }
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(kind: RunKind, rms_error: f64) -> RunRecord {
        let trace = (0..3)
            .map(|k| Sample {
                t: k as f64 * 0.1,
                e: 1.0 / 3.0,
                u: -50.0,
                ..Sample::default()
            })
            .collect();
        RunRecord {
            kind,
            through: "native",
            step: 1e-4,
            t_end: 10.0,
            metrics: Metrics {
                rms_error,
                ..Metrics::default()
            },
            trace,
        }
    }

    #[test]
    fn labels_name_the_trace_files() {
        assert_eq!(
            RunKind::Adaptive { lambda: 1.0 }.trace_file(),
            "adaptive_lambda1.csv"
        );
        assert_eq!(
            RunKind::Adaptive { lambda: 0.1 }.trace_file(),
            "adaptive_lambda0.1.csv"
        );
        assert_eq!(RunKind::Pid.trace_file(), "pid.csv");
    }

    #[test]
    fn summary_and_traces_round_trip_through_the_files() {
        let dir = std::env::temp_dir().join(format!("reproduce-report-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let runs = [
            record(RunKind::Adaptive { lambda: 5.0 }, 0.25),
            record(RunKind::Pid, 0.5),
        ];
        write_summary(&dir, &runs, BTreeMap::from([("kp".to_owned(), 50.0)])).unwrap();
        for r in &runs {
            write_trace(&dir, r).unwrap();
        }
        let text = std::fs::read_to_string(dir.join("summary.json")).unwrap();
        let json: serde_json::Value = serde_json::from_str(&text).unwrap();
        let listed = json["runs"].as_array().unwrap();
        assert_eq!(listed.len(), 2);
        assert_eq!(listed[0]["controller"], "adaptive");
        assert_eq!(listed[0]["lambda"], 5.0);
        assert_eq!(listed[0]["rms_error"], 0.25);
        assert_eq!(listed[0]["through"], "native");
        assert!(listed[0]["final_W_norm"].is_number());
        assert!(listed[1]["lambda"].is_null());
        assert_eq!(json["parameters"]["kp"], 50.0);

        let csv = std::fs::read_to_string(dir.join("pid.csv")).unwrap();
        let mut lines = csv.lines();
        assert_eq!(lines.next(), Some(Sample::CSV_HEADER));
        let row: Vec<f64> = lines
            .next()
            .unwrap()
            .split(',')
            .map(|c| c.parse().unwrap())
            .collect();
        // Full precision: 1/3 comes back bit for bit.
        assert_eq!(row[3], 1.0 / 3.0);
        assert_eq!(csv.lines().count(), 4);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_table_has_a_row_per_run_and_no_estimates_for_the_pid() {
        let text = table(&[
            record(RunKind::Adaptive { lambda: 1.0 }, 0.056),
            record(RunKind::Pid, 0.329),
        ]);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 4);
        assert!(lines[2].starts_with("adaptive") && lines[2].contains("0.05600"));
        assert!(lines[3].starts_with("pid") && lines[3].trim_end().ends_with('-'));
    }
}

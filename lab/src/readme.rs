//! The README's results: the block between [`BEGIN`] and [`END`] and its figures in `docs/`,
//! written by `cargo xtask reproduce --update-docs`; a test fails when the committed block is
//! stale.
//!
//! The block is rendered from the runs' metrics only, so the native loop (which agrees with the
//! FMU loop to ~1e-11, far below the printed digits) can check what the FMU runs wrote.

use crate::report::{self, RunRecord};
use crate::workspace::root;
use hdd_fmi_master::experiment::{Experiment, RunKind, PAPER_LAMBDAS, PAPER_PID_GAIN};
use std::fmt::{self, Write as _};
use std::io;
use std::path::{Path, PathBuf};

/// The line that opens the generated block.
pub const BEGIN: &str = "<!-- results:begin -->";
/// The line that closes the generated block.
pub const END: &str = "<!-- results:end -->";

/// The PID gains beside the paper's (SPEC §6: higher gains track better at a much larger
/// peak |u|, which the README must say).
pub const HIGH_PID_GAINS: [f64; 3] = [30.0, 100.0, 1000.0];

/// The figures the README shows, copied from the run's output folder to `docs/`.
pub const FIGURES: [&str; 2] = ["fig1_tracking.png", "fig5_lambda.png"];

/// Significant digits of the numbers in the prose (the table has its own).
const DIGITS: usize = 4;

/// Why the README could not be updated.
#[derive(Debug)]
pub enum ReadmeError {
    Io {
        path: PathBuf,
        source: io::Error,
    },
    /// The README lacks the marker lines, or has them out of order.
    Markers {
        path: PathBuf,
    },
}

impl fmt::Display for ReadmeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io { path, source } => write!(f, "{}: {source}", path.display()),
            Self::Markers { path } => write!(
                f,
                "{}: expected a line `{BEGIN}` and, after it, a line `{END}`",
                path.display()
            ),
        }
    }
}

impl std::error::Error for ReadmeError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Io { source, .. } => Some(source),
            Self::Markers { .. } => None,
        }
    }
}

fn io_error(path: &Path) -> impl FnOnce(io::Error) -> ReadmeError + '_ {
    move |source| ReadmeError::Io {
        path: path.to_owned(),
        source,
    }
}

/// The runs the README reports: the paper's experiment (the λ study and the PID baseline)
/// and the high-gain PIDs, all at SPEC §5's reference, disturbance and step.
pub fn plan() -> Vec<Experiment> {
    let adaptive = PAPER_LAMBDAS
        .iter()
        .map(|&lambda| RunKind::Adaptive { lambda });
    let pids = std::iter::once(PAPER_PID_GAIN)
        .chain(HIGH_PID_GAINS)
        .map(|gain| RunKind::Pid { gain });
    adaptive.chain(pids).map(Experiment::paper).collect()
}

/// `a` against `b` as a factor: `5.9× smaller`, `10× larger`.
fn factor(a: f64, b: f64) -> String {
    if a <= b {
        format!("{}× smaller", report::significant(b / a, 2))
    } else {
        format!("{}× larger", report::significant(a / b, 2))
    }
}

fn number(value: f64) -> String {
    report::significant(value, DIGITS)
}

/// The findings of SPEC §5's three claims and the high-gain PIDs, one bullet each, worded from
/// the metrics; a bullet whose runs are missing is left out.
fn findings(runs: &[RunRecord]) -> Vec<String> {
    let find = |kind: RunKind| runs.iter().find(|r| r.kind == kind);
    let adaptive = find(RunKind::Adaptive { lambda: 1.0 });
    let pid = find(RunKind::PAPER_PID);
    let mut bullets = Vec::new();
    if let (Some(a), Some(p)) = (adaptive, pid) {
        let (a, p) = (&a.metrics, &p.metrics);
        bullets.push(format!(
            "**Tracking (Fig. 1).** At the same feedback gain the adaptive NN law (λ = 1) tracks \
             with an RMS error of {} m against the PID's {} m ({}), and of {} m against {} m \
             over [5, 10 s].",
            number(a.rms_error),
            number(p.rms_error),
            factor(a.rms_error, p.rms_error),
            number(a.rms_error_after_5s),
            number(p.rms_error_after_5s),
        ));
        let (peak_a, peak_p) = (number(a.max_abs_u), number(p.max_abs_u));
        let peaks = if peak_a == peak_p {
            format!("{peak_a} N for both")
        } else {
            format!("{peak_a} N for the adaptive law and {peak_p} N for the PID")
        };
        bullets.push(format!(
            "**Boundedness (Figs. 2–4).** Peak |u| is {peaks}; over the whole run ‖Ŵ‖ stays \
             below {}, |σ̂| below {} N·s/m, |m̂| below {} kg and |φ̂| below {} N.",
            number(a.max_w_norm),
            number(a.max_abs_sigma_hat),
            number(a.max_abs_m_hat),
            number(a.max_abs_phi_hat),
        ));
    }
    let study: Vec<&RunRecord> = PAPER_LAMBDAS
        .iter()
        .filter_map(|&lambda| find(RunKind::Adaptive { lambda }))
        .collect();
    if let (Some(first), Some(last)) = (study.first(), study.last()) {
        let falls = study
            .windows(2)
            .all(|w| w[1].metrics.rms_error < w[0].metrics.rms_error);
        let errors: Vec<String> = study
            .iter()
            .map(|r| format!("{} ({})", number(r.metrics.rms_error), r.kind.setting()))
            .collect();
        bullets.push(format!(
            "**Larger λ (Fig. 5).** The RMS error {} as λ grows: {} m; peak |u| goes from {} N \
             to {} N.",
            if falls {
                "falls"
            } else {
                "does not fall steadily"
            },
            errors.join(", "),
            number(first.metrics.max_abs_u),
            number(last.metrics.max_abs_u),
        ));
    }
    let high: Vec<&RunRecord> = HIGH_PID_GAINS
        .iter()
        .filter_map(|&gain| find(RunKind::Pid { gain }))
        .collect();
    if let (Some(a), Some(strongest)) = (adaptive, high.last()) {
        let a = &a.metrics;
        let sentence = match high.iter().find(|r| r.metrics.rms_error <= a.rms_error) {
            Some(matching) => {
                let m = &matching.metrics;
                format!(
                    "{} is the lowest gain tried at which the PID's RMS error is no larger than \
                     the adaptive law's at λ = 1 ({} m against {} m), at a peak |u| of {} N \
                     against {} N, and over [5, 10 s] its error is {} ({} m against {} m)",
                    matching.kind.setting(),
                    number(m.rms_error),
                    number(a.rms_error),
                    number(m.max_abs_u),
                    number(a.max_abs_u),
                    factor(m.rms_error_after_5s, a.rms_error_after_5s),
                    number(m.rms_error_after_5s),
                    number(a.rms_error_after_5s),
                )
            }
            None => format!(
                "Up to {} the PID's RMS error stays above the adaptive law's at λ = 1 ({} m)",
                strongest.kind.setting(),
                number(a.rms_error)
            ),
        };
        // SPEC §6's remark, said only while the runs bear it out.
        let sweep: Vec<&RunRecord> = pid.into_iter().chain(high.iter().copied()).collect();
        let trade = sweep.windows(2).all(|w| {
            w[1].metrics.rms_error < w[0].metrics.rms_error
                && w[1].metrics.max_abs_u > w[0].metrics.max_abs_u
        });
        let lead = if trade {
            "**Higher-gain PIDs** track better, at a larger peak |u| with every step up in gain:"
        } else {
            "**Higher-gain PIDs.**"
        };
        bullets.push(format!(
            "{lead} {sentence}; {} reaches {} m at a peak |u| of {} N.",
            strongest.kind.setting(),
            number(strongest.metrics.rms_error),
            number(strongest.metrics.max_abs_u),
        ));
    }
    bullets
}

/// The text between the marker lines, each line ending in a newline.
pub fn block(runs: &[RunRecord]) -> String {
    let mut text = String::new();
    let _ = writeln!(
        text,
        "_Generated by `cargo xtask reproduce --update-docs` from runs through the packaged \
         FMUs; do not edit by hand (a test fails when this block is stale)._"
    );
    let _ = writeln!(text);
    let _ = writeln!(
        text,
        "SPEC §5's closed loop: t ∈ [0, 10] s at a 10⁻⁴ s communication step, reference \
         x_d = sin(5t), disturbance 0.1·sin(20t), every other parameter at the paper's value. \
         The paper's PID has no stated gains; ours has Kp = Ki = Kd = 10, the feedback gain of \
         the adaptive law's −k·r at λ = 1 (SPEC §6). The last three rows are higher-gain PIDs \
         for scale. Estimates are their values at t = 10 s."
    );
    let _ = writeln!(text);
    text.push_str(&report::markdown_table(runs));
    let _ = writeln!(text);
    for bullet in findings(runs) {
        let _ = writeln!(text, "- {bullet}");
    }
    let _ = writeln!(text);
    let _ = writeln!(
        text,
        "![Fig. 1: position and tracking error, adaptive NN (λ = 1) and PID](docs/{})",
        FIGURES[0]
    );
    let _ = writeln!(text);
    let _ = writeln!(
        text,
        "![Fig. 5: tracking error of the adaptive NN law for each λ](docs/{})",
        FIGURES[1]
    );
    let _ = writeln!(text);
    let _ = writeln!(
        text,
        "Figs. 2–4, every trace (CSV) and `summary.json` are written to `target/paper/` by \
         `cargo xtask reproduce`."
    );
    text
}

/// Byte range of the text between the lines `begin_marker` and `end_marker` of `readme`.
pub fn between_markers(
    readme: &str,
    begin_marker: &str,
    end_marker: &str,
) -> Option<std::ops::Range<usize>> {
    let begin = readme.find(&format!("{begin_marker}\n"))? + begin_marker.len() + 1;
    let end = begin + readme[begin..].find(&format!("{end_marker}\n"))?;
    // The end marker must start a line.
    (end == begin || readme[..end].ends_with('\n')).then_some(begin..end)
}

/// `readme` with the text between its marker lines replaced by `block`.
pub fn splice_markers(
    readme: &str,
    begin_marker: &str,
    end_marker: &str,
    block: &str,
) -> Option<String> {
    let range = between_markers(readme, begin_marker, end_marker)?;
    Some(format!(
        "{}{block}{}",
        &readme[..range.start],
        &readme[range.end..]
    ))
}

/// `readme` with the results block replaced by `block`.
fn splice(readme: &str, block: &str) -> Option<String> {
    splice_markers(readme, BEGIN, END, block)
}

/// The README the docs are generated into.
fn readme_path() -> PathBuf {
    root().join("README.md")
}

/// Copies [`FIGURES`] from `out` to `docs/` and rewrites the README's block from `runs`;
/// returns the files written.
pub fn update(out: &Path, runs: &[RunRecord]) -> Result<Vec<PathBuf>, ReadmeError> {
    let docs = root().join("docs");
    std::fs::create_dir_all(&docs).map_err(io_error(&docs))?;
    let mut written = Vec::new();
    for name in FIGURES {
        let (from, to) = (out.join(name), docs.join(name));
        std::fs::copy(&from, &to).map_err(io_error(&from))?;
        written.push(to);
    }
    let path = readme_path();
    let readme = std::fs::read_to_string(&path).map_err(io_error(&path))?;
    let updated =
        splice(&readme, &block(runs)).ok_or_else(|| ReadmeError::Markers { path: path.clone() })?;
    std::fs::write(&path, updated).map_err(io_error(&path))?;
    written.push(path);
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::run_one;
    use hdd_fmi_master::experiment::NativeLoop;

    #[test]
    fn the_plan_is_the_paper_experiment_plus_the_high_gain_pids() {
        let kinds: Vec<RunKind> = plan().iter().map(|e| e.kind).collect();
        assert_eq!(kinds.len(), 9);
        assert_eq!(kinds[5], RunKind::PAPER_PID);
        assert_eq!(kinds[8], RunKind::Pid { gain: 1000.0 });
        for e in plan() {
            assert_eq!(e, Experiment::paper(e.kind));
            assert!(e.parameters.is_empty());
        }
    }

    #[test]
    fn splicing_replaces_only_the_text_between_the_markers() {
        let readme = format!("# T\n\n{BEGIN}\nold\nlines\n{END}\n\n## Next\n");
        let updated = splice(&readme, "new\n").unwrap();
        assert_eq!(updated, format!("# T\n\n{BEGIN}\nnew\n{END}\n\n## Next\n"));
        // Idempotent, and an empty block is allowed.
        assert_eq!(splice(&updated, "new\n").unwrap(), updated);
        let empty = splice(&readme, "").unwrap();
        assert_eq!(between_markers(&empty, BEGIN, END).unwrap().len(), 0);
        for broken in [
            "no markers\n".to_owned(),
            format!("{END}\n{BEGIN}\n"),
            format!("{BEGIN}\nx {END}\n"),
            format!("{BEGIN}\nunterminated\n"),
        ] {
            assert_eq!(splice(&broken, "new\n"), None, "{broken:?}");
        }
    }

    #[test]
    fn factors_name_the_direction() {
        assert_eq!(factor(0.056, 0.329), "5.9× smaller");
        assert_eq!(factor(0.0364, 0.00353), "10× larger");
    }

    /// Recomputes the block with the native loop and compares it with the committed README.
    #[test]
    fn the_readme_results_are_fresh() {
        let runs: Vec<RunRecord> = plan()
            .iter()
            .map(|e| run_one(&NativeLoop, e, &mut |_| {}).unwrap())
            .collect();
        let fresh = block(&runs);
        let readme = std::fs::read_to_string(readme_path()).unwrap();
        let committed = between_markers(&readme, BEGIN, END).map(|range| &readme[range]);
        if committed != Some(fresh.as_str()) {
            let first_difference = committed
                .unwrap_or("")
                .lines()
                .zip(fresh.lines())
                .find(|(a, b)| a != b);
            panic!(
                "README results are stale: run `cargo xtask reproduce --update-docs` and commit\n\
                 first differing line (committed, fresh): {first_difference:#?}\n\
                 fresh block:\n{fresh}"
            );
        }
        for name in FIGURES {
            let figure = root().join("docs").join(name);
            assert!(
                figure.is_file(),
                "{} is missing: run `cargo xtask reproduce --update-docs` and commit",
                figure.display()
            );
        }
    }
}

//! The README's "Robustness across drives" block, between [`BEGIN`] and [`END`]: rendered from
//! a sweep's `summary.json` alone. `cargo xtask sweep --update-docs` copies that file to
//! [`SUMMARY`] with the figures and rewrites the block; a test checks that the committed block
//! is the rendering of the committed summary and that the summary is the default design's, so a
//! stale block fails without rerunning the 1000 drives.

use super::records::RunSettings;
use super::stats::{MetricSummary, Summary};
use crate::readme::splice_markers;
use crate::workspace::root;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::error::Error;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

pub const BEGIN: &str = "<!-- sweep:begin -->";
pub const END: &str = "<!-- sweep:end -->";

/// The committed summary of the README's sweep, relative to the workspace root.
pub const SUMMARY: &str = "docs/sweep_summary.json";

/// The figures the README shows, copied from the sweep's folder to `docs/`.
pub const FIGURES: [&str; 2] = ["sweep_rms_ecdf.png", "sweep_rms_vs_parameter.png"];

/// The metrics of the table, with their labels.
const ROWS: [(&str, &str); 4] = [
    ("rms_error", "RMS e (m)"),
    ("rms_error_after_5s", "RMS e, t ≥ 5 s (m)"),
    ("max_abs_error_after_2s", "max \\|e\\|, t ≥ 2 s (m)"),
    ("max_abs_u", "max \\|u\\| (N)"),
];

#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct DocController {
    pub controller: String,
    pub runs: usize,
    pub failed: usize,
    pub metrics: BTreeMap<String, MetricSummary>,
    pub rank_correlation: BTreeMap<String, Option<f64>>,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct DocPaired {
    pub pairs: usize,
    pub adaptive_better: usize,
    pub fraction: f64,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct DocInfluential {
    pub parameter: String,
    pub controller: String,
    pub spearman: f64,
}

/// What the block shows of `summary.json`, read back from the file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct DocSummary {
    pub settings: RunSettings,
    pub controllers: Vec<DocController>,
    pub paired: Option<DocPaired>,
    pub most_influential: Option<DocInfluential>,
}

impl DocSummary {
    /// The summary as its JSON file reads back (so the block from a run and from the
    /// committed file are the same text).
    pub fn of(summary: &Summary) -> Result<Self, serde_json::Error> {
        serde_json::from_value(serde_json::to_value(summary)?)
    }

    pub fn load(path: &Path) -> Result<Self, Box<dyn Error>> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?)
    }
}

fn label(controller: &str) -> &str {
    match controller {
        "adaptive" => "adaptive NN",
        "pid" => "PID",
        other => other,
    }
}

/// Four significant digits.
fn number(value: f64) -> String {
    if value == 0.0 || !value.is_finite() {
        return format!("{value}");
    }
    let digits = (3 - value.abs().log10().floor() as i32).max(0) as usize;
    format!("{value:.digits$}")
}

/// The summary table: per metric and controller mean, p5, p50, p95 and max over the drives.
pub fn table(s: &DocSummary) -> String {
    let mut text = String::new();
    let _ = writeln!(
        text,
        "| metric | controller | runs (failed) | mean | p5 | p50 | p95 | max |"
    );
    let _ = writeln!(text, "|---|---|---|---|---|---|---|---|");
    for (metric, name) in ROWS {
        for c in &s.controllers {
            let Some(m) = c.metrics.get(metric) else {
                continue;
            };
            let _ = writeln!(
                text,
                "| {name} | {} | {} ({}) | {} | {} | {} | {} | {} |",
                label(&c.controller),
                c.runs,
                c.failed,
                number(m.mean),
                number(m.p5),
                number(m.p50),
                number(m.p95),
                number(m.max)
            );
        }
    }
    text
}

/// The README block: the design in one sentence, the table, the paired comparison, the most
/// influential parameter and the figures.
pub fn block(s: &DocSummary) -> String {
    let settings = &s.settings;
    let mut text = String::new();
    let _ = writeln!(
        text,
        "{} drives ({}, seed {}; {}), {} s at h = {} s, λ = {}, through the packaged FMUs:",
        settings.samples,
        match settings.method {
            super::design::Method::MonteCarlo => "Monte Carlo",
            super::design::Method::LatinHypercube => "Latin hypercube",
        },
        settings.seed,
        settings
            .spread
            .iter()
            .map(|s| format!("`{s}`"))
            .collect::<Vec<_>>()
            .join(", "),
        settings.t_end,
        settings.step,
        settings.lambda
    );
    let _ = writeln!(text);
    text.push_str(&table(s));
    let _ = writeln!(text);
    if let Some(p) = &s.paired {
        let _ = writeln!(
            text,
            "The adaptive law has the smaller RMS error on {} of the {} drives both controllers \
             ran ({:.1} %).",
            p.adaptive_better,
            p.pairs,
            100.0 * p.fraction
        );
    }
    if let Some(i) = &s.most_influential {
        let rho: Vec<String> = s
            .controllers
            .iter()
            .filter_map(|c| {
                let r = c.rank_correlation.get(&i.parameter).copied().flatten()?;
                Some(format!("{} ρ = {:+.3}", label(&c.controller), r))
            })
            .collect();
        let _ = writeln!(
            text,
            "The most influential parameter is `{}` (Spearman's rank correlation with the RMS \
             error: {}).",
            i.parameter,
            rho.join(", ")
        );
    }
    let _ = writeln!(text);
    let _ = writeln!(
        text,
        "![ECDF of the RMS error over the drives](docs/{})",
        FIGURES[0]
    );
    let _ = writeln!(
        text,
        "![RMS error against the most influential parameter](docs/{})",
        FIGURES[1]
    );
    text
}

/// Copies `summary.json` and [`FIGURES`] from `out` to `docs/` and rewrites the README block.
pub fn update(out: &Path) -> Result<Vec<PathBuf>, Box<dyn Error>> {
    let docs = root().join("docs");
    std::fs::create_dir_all(&docs)?;
    let mut written = Vec::new();
    for (from, to) in FIGURES
        .iter()
        .map(|name| (out.join(name), docs.join(name)))
        .chain([(out.join("summary.json"), root().join(SUMMARY))])
    {
        std::fs::copy(&from, &to).map_err(|e| format!("{}: {e}", from.display()))?;
        written.push(to);
    }
    let summary = DocSummary::load(&root().join(SUMMARY))?;
    let path = root().join("README.md");
    let readme = std::fs::read_to_string(&path)?;
    let updated = splice_markers(&readme, BEGIN, END, &block(&summary))
        .ok_or_else(|| format!("{}: no `{BEGIN}` … `{END}` lines", path.display()))?;
    std::fs::write(&path, updated)?;
    written.push(path);
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::readme::between_markers;
    use crate::sweep::design::Design;

    #[test]
    fn the_readme_sweep_block_is_the_committed_default_summary() {
        let summary = DocSummary::load(&root().join(SUMMARY)).unwrap();
        assert_eq!(
            summary.settings,
            RunSettings::of(&Design::default()),
            "{SUMMARY} is not the default design's: run `cargo xtask sweep --update-docs`"
        );
        let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
        let committed = between_markers(&readme, BEGIN, END).map(|range| &readme[range]);
        let fresh = block(&summary);
        assert_eq!(
            committed,
            Some(fresh.as_str()),
            "the README's sweep block is stale against {SUMMARY}: run `cargo xtask sweep \
             --update-docs` and commit"
        );
        for name in FIGURES {
            assert!(root().join("docs").join(name).is_file(), "docs/{name}");
        }
    }

    #[test]
    fn numbers_keep_four_significant_digits() {
        assert_eq!(number(0.056_123), "0.05612");
        assert_eq!(number(49.99), "49.99");
        assert_eq!(number(1234.5), "1234");
        assert_eq!(number(0.0), "0");
    }
}

//! `cargo xtask sweep --variant full,no-network,pid-tuned` (issue 20): the ablation's runs
//! ([`Variant`]) over a sweep's population of drives, every variant on the same drives
//! (paired), with the share of drives on which each beats each other one.
//!
//! The tuned PIDs take the gains of the committed ablation ([`crate::ablation::SUMMARY`],
//! searched on the nominal drive), as a designer would: tuned once, then run on every drive.
//! Output in the sweep's folder: `variants.csv` (one row per drive and variant),
//! `variants.json` ([`VariantSummary`]) and `variants_rms_ecdf.png`.

use crate::ablation::{self, Summary, Variant};
use crate::plots::{PlotError, ADAPTIVE, LAMBDA_COLORS, PID};
use crate::sweep::design::{Controller, Design, Plan, Sample};
use crate::sweep::figures::draw_error_ecdfs;
use crate::sweep::run::experiment;
use crate::sweep::stats::MetricSummary;
use crate::tune::Gains;
use crate::workspace::root;
use hdd_fmi_master::experiment::LoopRunner;
use hdd_servo_fmu::closed_loop::Metrics;
use plotters::style::RGBColor;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::error::Error;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The figure of the variants' RMS errors over the drives.
pub const FIGURE: &str = "variants_rms_ecdf.png";
/// The README's copies of `variants.json` and the figure, relative to the workspace root.
pub const DOC_SUMMARY: &str = "docs/sweep_variants.json";
pub const DOC_FIGURE: &str = "sweep_variants_rms_ecdf.png";
/// The lines around the README's generated block.
pub const BEGIN: &str = "<!-- variants:begin -->";
pub const END: &str = "<!-- variants:end -->";

/// One drive under one variant: its metrics, or why it failed.
#[derive(Debug, Clone, PartialEq)]
pub struct VariantRun {
    pub sample: usize,
    pub variant: Variant,
    pub result: Result<Metrics, String>,
}

/// One variant over the drives.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VariantStats {
    pub variant: Variant,
    pub runs: usize,
    pub failed: usize,
    pub rms_error: Option<MetricSummary>,
    pub rms_error_after_5s: Option<MetricSummary>,
    pub max_abs_u: Option<MetricSummary>,
}

/// On how many of the drives both ran `variant`'s RMS error is below `other`'s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Beats {
    pub variant: Variant,
    pub other: Variant,
    pub pairs: usize,
    pub wins: usize,
    pub share: f64,
}

impl std::fmt::Display for Beats {
    /// `` `full` has a smaller RMS error than `pid` on 941 of 941 drives (100.0 %)``.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "`{}` has a smaller RMS error than `{}` on {} of {} drives ({:.1} %)",
            self.variant.name(),
            self.other.name(),
            self.wins,
            self.pairs,
            100.0 * self.share
        )
    }
}

/// `variants.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VariantSummary {
    pub samples: usize,
    pub seed: u64,
    pub step: f64,
    pub t_end: f64,
    pub lambda: f64,
    /// The tuned PIDs' gains, from the committed ablation.
    pub gains: Vec<(Variant, Gains)>,
    pub effort_bound: f64,
    pub variants: Vec<VariantStats>,
    pub beats: Vec<Beats>,
}

/// The gains a variant runs with: the tuned ones from `tuned`, the paper's for `pid`.
fn gains_of(variant: Variant, tuned: &Summary) -> Result<Option<Gains>, String> {
    if variant.search(tuned.effort_bound).is_none() {
        return Ok(variant.is_pid().then_some(Gains::PAPER));
    }
    tuned
        .row(variant)
        .and_then(|r| r.gains)
        .map(Some)
        .ok_or_else(|| format!("{} has no `{}` row", ablation::SUMMARY, variant.name()))
}

/// Runs every sample under every variant on the current rayon pool; rows in sample and
/// variant order.
pub fn run_variants<R: LoopRunner>(
    runner: &R,
    design: &Design,
    plan: &Plan,
    samples: &[Sample],
    variants: &[Variant],
    tuned: &Summary,
) -> Result<Vec<VariantRun>, String> {
    let gains: Vec<Option<Gains>> = variants
        .iter()
        .map(|&v| gains_of(v, tuned))
        .collect::<Result<_, _>>()?;
    Ok(samples
        .par_iter()
        .flat_map_iter(|sample| {
            let base = experiment(design, plan, sample, Controller::Adaptive);
            variants
                .iter()
                .zip(&gains)
                .map(|(&variant, &gains)| {
                    let run = variant.experiment(&base, tuned.effort_bound, gains);
                    VariantRun {
                        sample: sample.index,
                        variant,
                        result: runner
                            .run(&run, &mut |_| {})
                            .map(|r| r.metrics)
                            .map_err(|e| e.to_string()),
                    }
                })
                .collect::<Vec<_>>()
        })
        .collect())
}

/// The finished RMS errors of `variant`, by sample, in sample order.
fn errors(runs: &[VariantRun], variant: Variant) -> Vec<(usize, f64)> {
    runs.iter()
        .filter(|r| r.variant == variant)
        .filter_map(|r| Some((r.sample, r.result.as_ref().ok()?.rms_error)))
        .filter(|(_, e)| e.is_finite())
        .collect()
}

/// Per-variant statistics and the pairwise shares.
pub fn summarise(
    design: &Design,
    variants: &[Variant],
    tuned: &Summary,
    runs: &[VariantRun],
) -> VariantSummary {
    let stats = variants
        .iter()
        .map(|&variant| {
            let ok: Vec<&Metrics> = runs
                .iter()
                .filter(|r| r.variant == variant)
                .filter_map(|r| r.result.as_ref().ok())
                .collect();
            let all = runs.iter().filter(|r| r.variant == variant).count();
            let of = |f: fn(&Metrics) -> f64| MetricSummary::of(ok.iter().map(|m| f(m)));
            VariantStats {
                variant,
                runs: all,
                failed: all - ok.len(),
                rms_error: of(|m| m.rms_error),
                rms_error_after_5s: of(|m| m.rms_error_after_5s),
                max_abs_u: of(|m| m.max_abs_u),
            }
        })
        .collect();
    let mut beats = Vec::new();
    for &variant in variants {
        for &other in variants.iter().filter(|&&o| o != variant) {
            let theirs: std::collections::BTreeMap<usize, f64> =
                errors(runs, other).into_iter().collect();
            let pairs: Vec<(f64, f64)> = errors(runs, variant)
                .into_iter()
                .filter_map(|(sample, e)| Some((e, *theirs.get(&sample)?)))
                .collect();
            let wins = pairs.iter().filter(|(a, b)| a < b).count();
            beats.push(Beats {
                variant,
                other,
                pairs: pairs.len(),
                wins,
                share: wins as f64 / pairs.len() as f64,
            });
        }
    }
    VariantSummary {
        samples: design.samples,
        seed: design.seed,
        step: design.step,
        t_end: design.t_end,
        lambda: design.lambda,
        gains: variants
            .iter()
            .filter_map(|&v| Some((v, gains_of(v, tuned).ok()??)))
            .collect(),
        effort_bound: tuned.effort_bound,
        variants: stats,
        beats,
    }
}

/// The colour of each variant in the figure: the paper figures' blue and red for the full law
/// and the PIDs, others from a fixed list.
fn color(variant: Variant, index: usize) -> RGBColor {
    match variant {
        Variant::Full => ADAPTIVE,
        Variant::PidTuned => PID,
        Variant::Pid => RGBColor(150, 20, 20),
        _ => LAMBDA_COLORS[index % LAMBDA_COLORS.len()],
    }
}

/// One ECDF of the RMS error over the drives per variant.
fn figure(path: &Path, variants: &[Variant], runs: &[VariantRun]) -> Result<(), PlotError> {
    crate::plots::register_fonts()?;
    let curves: Vec<(String, RGBColor, Vec<f64>)> = variants
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            let values: Vec<f64> = errors(runs, v).into_iter().map(|(_, e)| e).collect();
            let name = format!("{}: {} ({} drives)", v.name(), v.what(), values.len());
            (name, color(v, i), values)
        })
        .collect();
    draw_error_ecdfs(
        path,
        "RMS tracking error across the sampled drives, per variant (ECDF)",
        &curves,
    )
}

/// The table for the console: per variant the RMS error's p50 and p95, then the shares.
pub fn table(s: &VariantSummary) -> String {
    let mut text = String::new();
    for v in &s.variants {
        let q = |m: &Option<MetricSummary>| {
            m.map_or("-".to_owned(), |m| {
                format!(
                    "p50 {} p95 {}",
                    crate::report::significant(m.p50, 4),
                    crate::report::significant(m.p95, 4)
                )
            })
        };
        let _ = writeln!(
            text,
            "{:<18} {} runs ({} failed)  RMS e {}",
            v.variant.name(),
            v.runs,
            v.failed,
            q(&v.rms_error)
        );
    }
    for b in &s.beats {
        let _ = writeln!(text, "{b}");
    }
    text
}

/// The README's block between [`BEGIN`] and [`END`], rendered from [`DOC_SUMMARY`]: per variant
/// the RMS error's median, p95 and largest value over the drives, then who beats whom.
pub fn block(s: &VariantSummary) -> String {
    let n = |v: f64| crate::report::significant(v, 4);
    let mut text = String::new();
    let _ = writeln!(
        text,
        "_Generated by `cargo xtask sweep --variant {} --update-docs` from `{DOC_SUMMARY}`; do \
         not edit by hand (a test fails when this block is stale)._",
        s.variants
            .iter()
            .map(|v| v.variant.name())
            .collect::<Vec<_>>()
            .join(",")
    );
    let _ = writeln!(text);
    let _ = writeln!(
        text,
        "{} drives of the sweep's default design (seed {}, {} s at {} s, λ = {}); the tuned PID \
         keeps the gains searched on the nominal drive ({}).",
        s.samples,
        s.seed,
        s.t_end,
        s.step,
        s.lambda,
        s.gains
            .iter()
            .map(|(v, g)| format!("`{}`: {}", v.name(), g.setting()))
            .collect::<Vec<_>>()
            .join("; ")
    );
    let _ = writeln!(text);
    let header = [
        "run",
        "drives (failed)",
        "RMS e p50 (m)",
        "RMS e p95 (m)",
        "RMS e max (m)",
    ]
    .map(str::to_owned);
    let rows = s.variants.iter().map(|v| {
        let q =
            |f: fn(&MetricSummary) -> f64| v.rms_error.as_ref().map_or("-".to_owned(), |m| n(f(m)));
        vec![
            format!("`{}`: {}", v.variant.name(), v.variant.what()),
            format!("{} ({})", v.runs, v.failed),
            q(|m| m.p50),
            q(|m| m.p95),
            q(|m| m.max),
        ]
    });
    text.push_str(&crate::report::markdown(&header, rows));
    let _ = writeln!(text);
    for b in &s.beats {
        let _ = writeln!(text, "- {b}.");
    }
    let _ = writeln!(text);
    let _ = writeln!(
        text,
        "![RMS tracking error over the drives, per run](docs/{DOC_FIGURE})"
    );
    text
}

/// Writes `variants.csv`, `variants.json` and the figure into `dir`; returns the files.
fn write(
    dir: &Path,
    summary: &VariantSummary,
    variants: &[Variant],
    runs: &[VariantRun],
) -> Result<Vec<PathBuf>, Box<dyn Error>> {
    std::fs::create_dir_all(dir)?;
    let csv = dir.join("variants.csv");
    let mut text =
        String::from("sample,variant,status,rms_error,rms_error_after_5s,max_abs_u,reason\n");
    for r in runs {
        let _ = match &r.result {
            Ok(m) => writeln!(
                text,
                "{},{},ok,{},{},{},",
                r.sample,
                r.variant.name(),
                m.rms_error,
                m.rms_error_after_5s,
                m.max_abs_u
            ),
            Err(reason) => writeln!(
                text,
                "{},{},failed,,,,\"{}\"",
                r.sample,
                r.variant.name(),
                reason.replace('"', "'")
            ),
        };
    }
    std::fs::write(&csv, text)?;
    let json = dir.join("variants.json");
    std::fs::write(&json, serde_json::to_string_pretty(summary)? + "\n")?;
    let png = dir.join(FIGURE);
    figure(&png, variants, runs)?;
    Ok(vec![csv, json, png])
}

/// `cargo xtask sweep --variant …`: `design`'s drives under each of `variants` through
/// `runner` into `out`; returns the summary and the files written.
pub fn sweep_variants<R: LoopRunner>(
    runner: &R,
    design: &Design,
    variants: &[Variant],
    out: &Path,
) -> Result<(VariantSummary, Vec<PathBuf>), Box<dyn Error>> {
    let tuned = Summary::load(&root().join(ablation::SUMMARY))?;
    let plan = design.plan()?;
    let samples = plan.samples();
    let runs = run_variants(runner, design, &plan, &samples, variants, &tuned)?;
    let summary = summarise(design, variants, &tuned, &runs);
    let files = write(out, &summary, variants, &runs)?;
    Ok((summary, files))
}

/// `cargo xtask sweep --variant …`: opens the packaged FMUs, runs, prints the table; with
/// `update_docs` copies `variants.json` to `docs/sweep_variants.json` and the figure to `docs/`.
pub fn run(
    design: &Design,
    variants: &[Variant],
    out: &Path,
    update_docs: bool,
    fmu_dir: &crate::workspace::FmuDir,
) -> Result<(), Box<dyn Error>> {
    let opened = fmu_dir.open()?;
    let fmus = &opened.fmus;
    println!(
        "sweep: {} samples × {} variants, {} s at {} s, {} threads",
        design.samples,
        variants.len(),
        design.t_end,
        design.step,
        rayon::current_num_threads()
    );
    let started = std::time::Instant::now();
    let (summary, files) = sweep_variants(fmus, design, variants, out)?;
    let wall = started.elapsed().as_secs_f64();
    print!("{}", table(&summary));
    println!(
        "{} runs in {wall:.1} s: {:.2} runs/s",
        design.samples * variants.len(),
        (design.samples * variants.len()) as f64 / wall
    );
    for f in &files {
        println!("wrote {}", f.display());
    }
    if update_docs {
        std::fs::copy(out.join("variants.json"), root().join(DOC_SUMMARY))?;
        std::fs::copy(out.join(FIGURE), root().join("docs").join(DOC_FIGURE))?;
        let path = root().join("README.md");
        let readme = std::fs::read_to_string(&path)?;
        let updated = crate::readme::splice_markers(&readme, BEGIN, END, &block(&summary))
            .ok_or_else(|| format!("{}: no `{BEGIN}` … `{END}` lines", path.display()))?;
        std::fs::write(&path, updated)?;
        println!("updated {DOC_SUMMARY}, docs/{DOC_FIGURE}, README.md");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::records::Status;
    use crate::sweep::run::run_samples;
    use indicatif::ProgressBar;

    /// The README's block is the rendering of the committed summary, which is the default
    /// design's with the committed ablation's gains.
    #[test]
    fn the_readme_block_is_the_committed_variant_summary() {
        let text = std::fs::read_to_string(root().join(DOC_SUMMARY)).unwrap();
        let summary: VariantSummary = serde_json::from_str(&text).unwrap();
        let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
        let range = crate::readme::between_markers(&readme, BEGIN, END).unwrap();
        let fresh = block(&summary);
        assert!(
            readme[range] == fresh,
            "README's variants block is stale: run `cargo xtask sweep --variant \
             full,no-network,pid-tuned --update-docs`\nfresh block:\n{fresh}"
        );
        let design = Design::default();
        assert_eq!(
            (
                summary.samples,
                summary.seed,
                summary.step,
                summary.t_end,
                summary.lambda
            ),
            (
                design.samples,
                design.seed,
                design.step,
                design.t_end,
                design.lambda
            )
        );
        let tuned = Summary::load(&root().join(ablation::SUMMARY)).unwrap();
        for (variant, gains) in &summary.gains {
            assert_eq!(gains_of(*variant, &tuned).unwrap(), Some(*gains));
        }
        assert_eq!(summary.effort_bound, tuned.effort_bound);
        assert!(root().join("docs").join(DOC_FIGURE).is_file());
    }

    /// A short paired sweep through the FMUs: the full law and the paper's PID come out as
    /// the sweep's own two controllers on the same drives, bit for bit, and the shares add up.
    #[test]
    fn a_short_variant_sweep_pairs_the_variants_on_the_sweeps_drives() {
        let opened = crate::workspace::FmuDir::at(crate::workspace::tests::packaged())
            .open()
            .unwrap();
        let fmus = &opened.fmus;
        let design = Design {
            samples: 8,
            t_end: 0.5,
            ..Design::default()
        };
        let variants = [
            Variant::Full,
            Variant::NoNetwork,
            Variant::Pid,
            Variant::PidTuned,
        ];
        let dir = std::env::temp_dir().join(format!("variants-{}", std::process::id()));
        let (summary, files) = sweep_variants(fmus, &design, &variants, &dir).unwrap();
        assert!(files.iter().all(|f| f.is_file()));
        let text = std::fs::read_to_string(dir.join("variants.csv")).unwrap();
        assert_eq!(text.lines().count(), 1 + 8 * variants.len());

        let plan = design.plan().unwrap();
        let samples = plan.samples();
        let own = run_samples(fmus, &design, &plan, &samples, &ProgressBar::hidden());
        let tuned = Summary::load(&root().join(ablation::SUMMARY)).unwrap();
        let runs = run_variants(fmus, &design, &plan, &samples, &variants, &tuned).unwrap();
        for row in own.iter().filter(|r| r.status == Status::Ok) {
            let variant = match row.controller {
                Controller::Adaptive => Variant::Full,
                Controller::Pid => Variant::Pid,
            };
            let run = runs
                .iter()
                .find(|r| r.sample == row.sample && r.variant == variant)
                .unwrap();
            let m = run.result.as_ref().unwrap();
            assert_eq!(Some(m.rms_error), row.rms_error, "{row:?}");
        }
        for b in &summary.beats {
            let back = summary
                .beats
                .iter()
                .find(|o| o.variant == b.other && o.other == b.variant)
                .unwrap();
            assert_eq!(b.pairs, back.pairs);
            assert!(b.wins + back.wins <= b.pairs);
        }
        let beats = |a, b| {
            summary
                .beats
                .iter()
                .find(|x| x.variant == a && x.other == b)
                .unwrap()
                .share
        };
        // The paper's PID loses to the full law on every drive (its error is ~6× on the nominal one).
        assert_eq!(beats(Variant::Full, Variant::Pid), 1.0);
        assert_eq!(summary.variants.len(), variants.len());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

//! `cargo xtask ablation` (issue 20): which part of the adaptive law (15)–(21) earns its
//! advantage, and how the PID compares at its best under the same effort.
//!
//! The paper's run (SPEC §5, λ = 1) through the packaged FMUs, with one part of the law
//! switched off at a time through the controller FMU's own parameters ([`Variant::switches`]):
//! the network, the viscous estimate σ̂, the mass feed-forward m̂·ẍ_r, the robust term
//! φ̂·sgn(r), the σ-modifications. Beside them: the paper's PID, the PID with gains searched by
//! [`crate::tune`] at no more effort than the full law spends (its peak |u|), the same search
//! under that peak as the PID's `u_max`, and the full law with the same `u_max`.
//!
//! Output in `--out` (default `target/ablation/`): `ablation.json` ([`Summary`]), one trace per
//! run `<variant>.csv`, and `ablation_errors.png`. `--update-docs` runs the README's settings
//! and copies the JSON and the figure to `docs/`, then rewrites the README's block, which a test
//! re-renders from the committed JSON.

use crate::plots::{self, Line, Panel, PlotError, ADAPTIVE, PID};
use crate::readme::splice_markers;
use crate::report::{markdown, run_one, significant, write_trace_named};
use crate::reproduce::{default_out, positive};
use crate::tune::{self, Budget, Effort, Gains, TuneError, Tuned};
use crate::workspace::{root, FmuDir};
use hdd_fmi_master::experiment::{Experiment, LoopRunner, RunKind};
use hdd_fmi_master::overrides::Override;
use hdd_servo_fmu::closed_loop::{Metrics, Sample};
use plotters::style::RGBColor;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::error::Error;
use std::fmt::{self, Write as _};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The line that opens the README's generated block.
pub const BEGIN: &str = "<!-- ablation:begin -->";
/// The line that closes it.
pub const END: &str = "<!-- ablation:end -->";
/// The committed summary the block is rendered from, relative to the workspace root.
pub const SUMMARY: &str = "docs/ablation.json";
/// The figure the README shows.
pub const FIGURE: &str = "ablation_errors.png";

/// The search budget of a full ablation: 125 grid runs and up to 60 Nelder–Mead iterations
/// per search (about 200 runs of 10 s each).
pub const BUDGET: Budget = Budget {
    grid: 5,
    iterations: 60,
};

/// One run of the ablation.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    PartialOrd,
    Ord,
    Hash,
    clap::ValueEnum,
    Serialize,
    Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum Variant {
    /// The paper's law (15)–(21), every part on
    Full,
    /// Without the network: Γ = 0 with Ŵ(0) = 0
    NoNetwork,
    /// Without the viscous estimate σ̂·ẋ: k_σ = 0 with σ̂(0) = 0
    NoSigmaHat,
    /// Without the mass feed-forward m̂·ẍ_r: k_m = 0 with m̂(0) = 0
    NoMHat,
    /// Without the robust term φ̂·sgn(r): k_φ = 0 with φ̂(0) = 0
    NoPhiHat,
    /// Without the σ-modifications: σ_σ = σ_m = σ_φ = σ_w = 0
    NoSigmaMod,
    /// The full law with u_max at the full law's peak |u|
    FullLimited,
    /// The paper's PID, Kp = Ki = Kd = 10
    Pid,
    /// The PID with gains searched under peak |u| ≤ the full law's, no actuator limit
    PidTuned,
    /// The PID with gains searched under u_max = the full law's peak |u|
    PidTunedLimited,
}

impl Variant {
    pub const ALL: [Self; 10] = [
        Self::Full,
        Self::NoNetwork,
        Self::NoSigmaHat,
        Self::NoMHat,
        Self::NoPhiHat,
        Self::NoSigmaMod,
        Self::FullLimited,
        Self::Pid,
        Self::PidTuned,
        Self::PidTunedLimited,
    ];

    /// The parts of the law that can be switched off, in the order of eq. 15.
    pub const PARTS: [Self; 5] = [
        Self::NoNetwork,
        Self::NoSigmaHat,
        Self::NoMHat,
        Self::NoPhiHat,
        Self::NoSigmaMod,
    ];

    /// The name on the command line, in the JSON and of the trace: `no-network`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Full => "full",
            Self::NoNetwork => "no-network",
            Self::NoSigmaHat => "no-sigma-hat",
            Self::NoMHat => "no-m-hat",
            Self::NoPhiHat => "no-phi-hat",
            Self::NoSigmaMod => "no-sigma-mod",
            Self::FullLimited => "full-limited",
            Self::Pid => "pid",
            Self::PidTuned => "pid-tuned",
            Self::PidTunedLimited => "pid-tuned-limited",
        }
    }

    /// What the run is, as the table says it.
    pub fn what(self) -> &'static str {
        match self {
            Self::Full => "adaptive NN, full law",
            Self::NoNetwork => "without the network Ŵᵀ·S",
            Self::NoSigmaHat => "without σ̂·ẋ",
            Self::NoMHat => "without m̂·ẍ_r",
            Self::NoPhiHat => "without φ̂·sgn(r)",
            Self::NoSigmaMod => "without the σ-modifications",
            Self::FullLimited => "adaptive NN, full law, u_max",
            Self::Pid => "PID, the paper's gains",
            Self::PidTuned => "PID, tuned to the peak",
            Self::PidTunedLimited => "PID, tuned under u_max",
        }
    }

    /// The part of the law a switched-off run lacks, by name: `the mass feed-forward m̂·ẍ_r`.
    pub fn part(self) -> &'static str {
        match self {
            Self::NoNetwork => "the network Ŵᵀ·S",
            Self::NoSigmaHat => "the viscous estimate σ̂·ẋ",
            Self::NoMHat => "the mass feed-forward m̂·ẍ_r",
            Self::NoPhiHat => "the robust term φ̂·sgn(r)",
            Self::NoSigmaMod => "the σ-modifications",
            _ => "nothing",
        }
    }

    /// The controller FMU's parameters that switch the part off (none for the other runs).
    pub fn switches(self) -> &'static [(&'static str, f64)] {
        match self {
            Self::NoNetwork => &[("gamma", 0.0), ("W0", 0.0)],
            Self::NoSigmaHat => &[("k_sigma", 0.0), ("sigma_hat0", 0.0)],
            Self::NoMHat => &[("k_m", 0.0), ("m_hat0", 0.0)],
            Self::NoPhiHat => &[("k_phi", 0.0), ("phi_hat0", 0.0)],
            Self::NoSigmaMod => &[
                ("sigma_sigma", 0.0),
                ("sigma_m", 0.0),
                ("sigma_phi", 0.0),
                ("sigma_w", 0.0),
            ],
            _ => &[],
        }
    }

    /// The search whose gains the run takes, at the effort `bound` (the full law's peak |u|).
    pub fn search(self, bound: f64) -> Option<Effort> {
        match self {
            Self::PidTuned => Some(Effort::PeakAtMost(bound)),
            Self::PidTunedLimited => Some(Effort::ActuatorLimit(bound)),
            _ => None,
        }
    }

    pub fn is_pid(self) -> bool {
        matches!(self, Self::Pid | Self::PidTuned | Self::PidTunedLimited)
    }

    /// The run: `base`'s timing, `--param` values and (for the law) λ, then the switches, or the
    /// PID's gains
    /// (`gains`, for the tuned runs) and the actuator limit `bound`.
    pub fn experiment(self, base: &Experiment, bound: f64, gains: Option<Gains>) -> Experiment {
        if let Some(effort) = self.search(bound) {
            return effort.experiment(base, gains.unwrap_or(Gains::PAPER));
        }
        let mut parameters = base.parameters.clone();
        parameters.extend(self.switches().iter().map(|&(name, value)| Override {
            name: name.to_owned(),
            value,
        }));
        if self == Self::FullLimited {
            parameters.push(Override {
                name: "u_max".to_owned(),
                value: bound,
            });
        }
        let kind = if self.is_pid() {
            RunKind::PAPER_PID
        } else {
            base.kind
        };
        Experiment {
            kind,
            parameters,
            ..base.clone()
        }
    }
}

/// The runs' common settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Settings {
    pub step: f64,
    pub t_end: f64,
    /// `--param` values, applied to every run before its switches or gains.
    pub parameters: BTreeMap<String, f64>,
    pub budget: Budget,
}

impl Settings {
    /// SPEC §5's run with the full search: what the README reports.
    pub fn paper() -> Self {
        let paper = Experiment::paper(RunKind::Adaptive { lambda: 1.0 });
        Self {
            step: paper.step,
            t_end: paper.t_end,
            parameters: BTreeMap::new(),
            budget: BUDGET,
        }
    }

    /// The full law's run, which the others vary.
    pub fn base(&self) -> Experiment {
        Experiment {
            step: self.step,
            t_end: self.t_end,
            parameters: self
                .parameters
                .iter()
                .map(|(name, &value)| Override {
                    name: name.clone(),
                    value,
                })
                .collect(),
            ..Experiment::paper(RunKind::Adaptive { lambda: 1.0 })
        }
    }
}

/// One row of the table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    pub variant: Variant,
    /// The PID's gains; `null` for the adaptive runs.
    pub gains: Option<Gains>,
    pub metrics: Metrics,
}

/// `ablation.json`: what the README's block is rendered from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub settings: Settings,
    /// The full law's peak |u|: the PID searches' effort bound and the `u_max` of the limited
    /// runs.
    pub effort_bound: f64,
    pub searches: Vec<Tuned>,
    pub rows: Vec<Row>,
}

impl Summary {
    pub fn row(&self, variant: Variant) -> Option<&Row> {
        self.rows.iter().find(|r| r.variant == variant)
    }

    /// The summary as its JSON file reads back, so that a run's block and the committed
    /// file's are the same text.
    fn reread(&self) -> Result<Self, serde_json::Error> {
        serde_json::from_str(&serde_json::to_string(self)?)
    }

    pub fn load(path: &Path) -> Result<Self, Box<dyn Error>> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?)
    }
}

/// A finished ablation: the summary and each run's trace.
#[derive(Debug, Clone)]
pub struct Ablation {
    pub summary: Summary,
    pub traces: Vec<(Variant, Vec<Sample>)>,
}

/// Why an ablation failed.
#[derive(Debug)]
pub enum AblationError<E> {
    Run { variant: Variant, source: E },
    Tune(TuneError<E>),
}

impl<E: fmt::Display> fmt::Display for AblationError<E> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Run { variant, source } => {
                write!(f, "the `{}` run failed: {source}", variant.name())
            }
            Self::Tune(e) => e.fmt(f),
        }
    }
}

impl<E: Error> Error for AblationError<E> {}

/// Runs every [`Variant`] through `runner`: the fixed runs first (all cores), which give the
/// effort bound, then the two PID searches, then the runs that use the bound.
pub fn ablate<R: LoopRunner>(
    runner: &R,
    settings: &Settings,
) -> Result<Ablation, AblationError<R::Error>> {
    let base = settings.base();
    let run = |variant: Variant, bound: f64, gains: Option<Gains>| {
        let experiment = variant.experiment(&base, bound, gains);
        run_one(runner, &experiment, &mut |_| {})
            .map(|record| (variant, gains, record.metrics, record.trace))
            .map_err(|source| AblationError::Run { variant, source })
    };
    let fixed: Vec<Variant> = Variant::ALL
        .into_iter()
        .filter(|v| v.search(0.0).is_none() && *v != Variant::FullLimited)
        .collect();
    let mut runs = fixed
        .par_iter()
        .map(|&v| run(v, f64::NAN, None))
        .collect::<Result<Vec<_>, _>>()?;
    let bound = runs
        .iter()
        .find(|r| r.0 == Variant::Full)
        .map_or(f64::NAN, |r| r.2.max_abs_u);
    let mut searches = Vec::new();
    for variant in [Variant::PidTuned, Variant::PidTunedLimited] {
        let effort = variant.search(bound).expect("a tuned variant");
        let tuned =
            tune::tune(runner, &base, effort, settings.budget).map_err(AblationError::Tune)?;
        runs.push(run(variant, bound, Some(tuned.gains))?);
        searches.push(tuned);
    }
    runs.push(run(Variant::FullLimited, bound, None)?);
    runs.sort_by_key(|r| r.0);
    let rows = runs
        .iter()
        .map(|(variant, gains, metrics, _)| Row {
            variant: *variant,
            gains: gains.or(variant.is_pid().then_some(Gains::PAPER)),
            metrics: *metrics,
        })
        .collect();
    Ok(Ablation {
        summary: Summary {
            settings: settings.clone(),
            effort_bound: bound,
            searches,
            rows,
        },
        traces: runs
            .into_iter()
            .map(|(v, _, _, trace)| (v, trace))
            .collect(),
    })
}

// ---------------------------------------------------------------------------------------------
// The table, the findings and the README block.

fn number(value: f64) -> String {
    significant(value, 4)
}

/// `a` against `b`: `5.9× smaller`, `10× larger`, within 10 % as a percentage (`1.1 %
/// smaller`), within 0.05 % `the same to 0.05 %`.
fn factor(a: f64, b: f64) -> String {
    let ratio = a / b;
    if (ratio - 1.0).abs() < 5e-4 {
        "the same to 0.05 %".to_owned()
    } else if (0.9..=1.1).contains(&ratio) {
        let percent = format!("{:.1}", (ratio - 1.0).abs() * 100.0);
        let direction = if ratio < 1.0 { "smaller" } else { "larger" };
        format!("{percent} % {direction}")
    } else if a < b {
        format!("{}× smaller", significant(b / a, 2))
    } else {
        format!("{}× larger", significant(ratio, 2))
    }
}

/// `a`'s RMS errors against `b`'s, whole run and from 5 s on: `0.05541 m against the full
/// law's 0.05602 m (1.1 % smaller), and … over [5, 10 s] (…)`.
fn versus(a: &Metrics, b: &Metrics, whose: &str, t_end: f64) -> String {
    format!(
        "{} m against {whose} {} m ({}), and {} m against {} m over [5, {t_end} s] ({})",
        number(a.rms_error),
        number(b.rms_error),
        factor(a.rms_error, b.rms_error),
        number(a.rms_error_after_5s),
        number(b.rms_error_after_5s),
        factor(a.rms_error_after_5s, b.rms_error_after_5s),
    )
}

/// The switched parameters or the gains of a row, as the table's second column.
fn setting(row: &Row, bound: f64) -> String {
    if let Some(gains) = row.gains {
        let limit = match row.variant {
            Variant::PidTunedLimited => format!(", u_max = {} N", number(bound)),
            _ => String::new(),
        };
        return format!("{}{limit}", gains.setting());
    }
    if row.variant == Variant::FullLimited {
        return format!("u_max = {} N", number(bound));
    }
    let switches: Vec<String> = row
        .variant
        .switches()
        .iter()
        .map(|(name, value)| format!("{name} = {value}"))
        .collect();
    if switches.is_empty() {
        "-".to_owned()
    } else {
        switches.join(", ")
    }
}

/// The table as GitHub markdown.
pub fn markdown_table(s: &Summary) -> String {
    let t_end = s.settings.t_end;
    let header = [
        "run".to_owned(),
        "switched off / gains".to_owned(),
        format!("RMS e [0, {t_end} s] (m)"),
        format!("RMS e [5, {t_end} s] (m)"),
        "max \\|e\\| after 2 s (m)".to_owned(),
        "RMS u (N)".to_owned(),
        "peak \\|u\\| (N)".to_owned(),
    ];
    let rows = s.rows.iter().map(|row| {
        let m = &row.metrics;
        vec![
            format!("`{}`: {}", row.variant.name(), row.variant.what()),
            setting(row, s.effort_bound),
            number(m.rms_error),
            number(m.rms_error_after_5s),
            number(m.max_abs_error_after_2s),
            number(m.rms_u),
            number(m.max_abs_u),
        ]
    });
    markdown(&header, rows)
}

/// The table for the console: the markdown without its pipes' escapes.
fn console_table(s: &Summary) -> String {
    markdown_table(s).replace("\\|", "|")
}

/// The findings, worded from the numbers, one bullet each; a bullet whose rows are missing is
/// left out.
fn findings(s: &Summary) -> Vec<String> {
    let metrics = |v: Variant| s.row(v).map(|r| r.metrics);
    let t_end = s.settings.t_end;
    let mut bullets = Vec::new();
    let Some(full) = metrics(Variant::Full) else {
        return bullets;
    };
    // The network counts as contributing when switching it off moves the late error by more
    // than 5 %.
    let network = metrics(Variant::NoNetwork).map(|plain| {
        let late = plain.rms_error_after_5s / full.rms_error_after_5s;
        let verdict = if (0.95..=1.05).contains(&late) {
            "the network contributes next to nothing to the tracking"
        } else if late > 1.0 {
            "the network earns part of the law's accuracy"
        } else {
            "the law tracks better without its network"
        };
        bullets.push(format!(
            "**The network.** Without it (Γ = 0, Ŵ(0) = 0) the RMS error is {}: {verdict}.",
            versus(&plain, &full, "the full law's", t_end),
        ));
        late
    });
    let parts: Vec<(Variant, Metrics)> = Variant::PARTS
        .iter()
        .filter_map(|&v| metrics(v).map(|m| (v, m)))
        .collect();
    let worst = parts
        .iter()
        .max_by(|a, b| a.1.rms_error_after_5s.total_cmp(&b.1.rms_error_after_5s))
        .map(|(v, m)| (*v, *m));
    if let Some((worst, m)) = worst {
        let each: Vec<String> = parts
            .iter()
            .map(|(v, m)| {
                format!(
                    "{} {}",
                    v.what(),
                    factor(m.rms_error_after_5s, full.rms_error_after_5s)
                )
            })
            .collect();
        bullets.push(format!(
            "**Part by part**, the RMS error over [5, {t_end} s] against the full law's {} m: \
             {}. The part that does the most work is {}: without it the late error is {} m.",
            number(full.rms_error_after_5s),
            each.join(", "),
            worst.part(),
            number(m.rms_error_after_5s),
        ));
    }
    let tuned = s
        .row(Variant::PidTuned)
        .and_then(|r| Some((r.metrics, r.gains?)));
    if let Some((m, gains)) = tuned {
        let paper = metrics(Variant::Pid)
            .map(|p| format!(" The paper's PID: {} m.", number(p.rms_error)))
            .unwrap_or_default();
        // Both gains at the bottom of the grid or below: the search ran them down.
        let floor = 10f64.powf(tune::LOG_RANGE.0);
        let derivative = if gains.kp <= floor && gains.ki <= floor {
            " The search drives Kp and Ki down to the bottom of its range: within the bound, \
             derivative action alone does best."
        } else {
            ""
        };
        // SPEC §5's start: e(0) = 0, ė(0) = −A·ω = −5 m/s.
        let start = if s.settings.parameters.is_empty() {
            " Its peak is at t = 0, where u = 5·Kd, so the bound holds Kd to 10 at most."
        } else {
            ""
        };
        bullets.push(format!(
            "**The PID at the same effort.** The best PID found under peak |u| ≤ {} N ({}) \
             reaches an RMS error of {}.{paper}{start}{derivative}",
            number(s.effort_bound),
            gains.setting(),
            versus(&m, &full, "the full law's", t_end),
        ));
    }
    let limited = s
        .row(Variant::PidTunedLimited)
        .and_then(|r| Some((r.metrics, r.gains?)));
    let law = metrics(Variant::FullLimited);
    if let (Some((m, gains)), Some(law)) = (limited, law) {
        let binds = if law == full {
            " (the limit never binds on the law, whose peak is the bound itself, so its row is \
             the full law's)"
        } else {
            ""
        };
        bullets.push(format!(
            "**The same actuator.** With u_max = {} N on both{binds}, the best PID found ({}) \
             reaches {}, at an RMS u of {} N against {} N.",
            number(s.effort_bound),
            gains.setting(),
            versus(&m, &law, "the law's", t_end),
            number(m.rms_u),
            number(law.rms_u),
        ));
    }
    // What it means, from the same comparisons.
    if let (Some(late), Some((worst, _)), Some((pid, _)), Some((pid_limited, _)), Some(law)) =
        (network, worst, tuned, limited, law)
    {
        let source = if (0.95..=1.05).contains(&late) {
            format!(
                "In this run the adaptive law's lead over the PID does not come from its RBF \
                 network, whatever the paper credits it with: the law without the network \
                 tracks as well. It comes from {}.",
                worst.part()
            )
        } else if late > 1.0 {
            format!(
                "The network earns part of the adaptive law's lead; {} earns the most.",
                worst.part()
            )
        } else {
            format!(
                "The network costs accuracy in this run; the lead comes from {}.",
                worst.part()
            )
        };
        let peak = if full.rms_error < pid.rms_error {
            "Held to the law's peak effort with no actuator limit, no PID the search found comes \
             near the law."
        } else {
            "Held to the law's peak effort with no actuator limit, the PID the search found \
             matches or beats the law."
        };
        let actuator = if pid_limited.rms_error < law.rms_error {
            "Given the same saturating actuator instead, a PID with gains far above the paper's \
             tracks better than the law: the paper's comparison at Kp = Ki = Kd = 10 measures \
             those gains more than it measures PID control."
        } else {
            "Given the same saturating actuator instead, the law still beats the best PID found."
        };
        bullets.push(format!("**What it means.** {source} {peak} {actuator}"));
    }
    bullets
}

/// How the PID's gains were searched, from the summary's searches.
fn search_note(s: &Summary) -> String {
    let evaluations: Vec<String> = s
        .searches
        .iter()
        .map(|t| t.evaluations.to_string())
        .collect();
    let budget = s.settings.budget;
    format!(
        "The tuned PIDs' gains come from a search that minimises the RMS error of this run: a \
         grid of {g}³ log-spaced points over Kp, Ki, Kd ∈ [0.1, 1000], then at most {i} \
         Nelder–Mead iterations (argmin) from the grid's best point, in log10 of the gains \
         ({e} runs). `pid-tuned` is searched under the constraint peak |u| ≤ {b} N with no \
         actuator limit, the conditions the full law's own peak is measured under: the PID may \
         spend exactly the law's effort and stays the linear PID the paper compares with. \
         `pid-tuned-limited` is searched with the PID's u_max = {b} N and any gains, so both \
         laws work through the same saturating actuator (`full-limited`).",
        g = budget.grid,
        i = budget.iterations,
        e = evaluations.join(" and "),
        b = number(s.effort_bound),
    )
}

/// The text between the README's markers, each line ending in a newline.
pub fn block(s: &Summary) -> String {
    let mut text = String::new();
    let _ = writeln!(
        text,
        "_Generated by `cargo xtask ablation --update-docs` from runs through the packaged \
         FMUs, rendered from `{SUMMARY}`; do not edit by hand (a test fails when this block is \
         stale)._"
    );
    let _ = writeln!(text);
    let _ = writeln!(
        text,
        "The paper's run (SPEC §5, λ = 1, {} s at a {} s step) with one part of eq. 15 \
         switched off at a time through `HddAdaptiveController`'s own parameters, beside PIDs \
         held to the full law's effort: its peak |u|, {} N at t = 0 with no actuator limit.",
        s.settings.t_end,
        s.settings.step,
        number(s.effort_bound)
    );
    let _ = writeln!(text);
    text.push_str(&markdown_table(s));
    let _ = writeln!(text);
    let _ = writeln!(text, "{}", search_note(s));
    let _ = writeln!(text);
    for bullet in findings(s) {
        let _ = writeln!(text, "- {bullet}");
    }
    let _ = writeln!(text);
    let _ = writeln!(
        text,
        "![Tracking error of the full law, the law without the network and the tuned PID](docs/{FIGURE})"
    );
    text
}

// ---------------------------------------------------------------------------------------------
// Files.

/// The colour of the law without its network in the figure.
const NO_NETWORK: RGBColor = RGBColor(230, 159, 0);

/// The error traces of the full law, the law without the network (dashed: the two overlap)
/// and the tuned PID over the whole run; below it the two adaptive ones alone from 5 s on, at
/// their own scale.
fn figure(dir: &Path, ablation: &Ablation) -> Result<Option<PathBuf>, PlotError> {
    let line = |variant: Variant, color: RGBColor| {
        ablation
            .traces
            .iter()
            .find(|(v, _)| *v == variant)
            .map(|(_, trace)| {
                let name = format!("{}: {}", variant.name(), variant.what());
                let line = Line::new(name, color, trace, |s| s.e);
                if variant == Variant::NoNetwork {
                    line.dashed()
                } else {
                    line
                }
            })
    };
    let adaptive = || -> Option<Vec<Line>> {
        Some(vec![
            line(Variant::Full, ADAPTIVE)?,
            line(Variant::NoNetwork, NO_NETWORK)?,
        ])
    };
    let (Some(mut whole), Some(pid)) = (adaptive(), line(Variant::PidTuned, PID)) else {
        return Ok(None);
    };
    whole.push(pid);
    plots::register_fonts()?;
    let panels = plots::with_zoom(
        Panel::new("Whole run", "e = x − x_d [m]", whole),
        || {
            Panel::new(
                "The adaptive laws from 5 s on",
                "e [m]",
                adaptive().unwrap_or_default(),
            )
        },
        5.0,
        ablation.summary.settings.t_end,
    );
    let path = dir.join(FIGURE);
    plots::draw_figure(
        &path,
        "Tracking error: the full law, without its network, and the tuned PID",
        &panels,
    )?;
    Ok(Some(path))
}

/// Writes `ablation.json`, the traces and (with `figures`) the figure into `dir`; returns the
/// files written.
pub fn write(
    dir: &Path,
    ablation: &Ablation,
    figures: bool,
) -> Result<Vec<PathBuf>, Box<dyn Error>> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let json = dir.join("ablation.json");
    let text = serde_json::to_string_pretty(&ablation.summary)?;
    std::fs::write(&json, text + "\n").map_err(|e| format!("{}: {e}", json.display()))?;
    let mut written = vec![json];
    for (variant, trace) in &ablation.traces {
        let name = format!("{}.csv", variant.name());
        write_trace_named(dir, &name, trace)?;
        written.push(dir.join(name));
    }
    if figures {
        written.extend(figure(dir, ablation)?);
    }
    Ok(written)
}

/// Copies the summary and the figure to `docs/` and rewrites the README's block.
fn update_docs(dir: &Path, summary: &Summary) -> Result<Vec<PathBuf>, Box<dyn Error>> {
    let docs = root().join("docs");
    let copies = [
        (dir.join("ablation.json"), root().join(SUMMARY)),
        (dir.join(FIGURE), docs.join(FIGURE)),
    ];
    for (from, to) in &copies {
        std::fs::copy(from, to).map_err(|e| format!("{}: {e}", from.display()))?;
    }
    let path = root().join("README.md");
    let readme = std::fs::read_to_string(&path)?;
    let updated = splice_markers(&readme, BEGIN, END, &block(&summary.reread()?))
        .ok_or_else(|| format!("{}: no `{BEGIN}` … `{END}` lines", path.display()))?;
    std::fs::write(&path, updated)?;
    let mut written: Vec<PathBuf> = copies.into_iter().map(|(_, to)| to).collect();
    written.push(path);
    Ok(written)
}

/// `cargo xtask ablation`'s command line.
#[derive(Debug, Clone, clap::Args)]
#[command(
    about = "Which part of the adaptive law does the work: the paper's run with each part switched off, and the PID at its best at the same effort",
    long_about = "Runs the paper's experiment (SPEC §5, λ = 1) through the packaged FMUs with \
each part of the adaptive law switched off in turn through the controller FMU's parameters \
(the network, σ̂, m̂, φ̂, the σ-modifications), the full law, the paper's PID, and PIDs whose \
gains are searched (grid, then Nelder–Mead) for the smallest RMS error at no more effort than \
the full law spends: under peak |u| ≤ its peak, and under u_max = its peak (beside the full law \
with the same u_max). Prints the table and writes ablation.json, <variant>.csv traces and \
ablation_errors.png."
)]
pub struct AblationArgs {
    /// Output folder [default: target/ablation/ in the workspace]
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Communication step (s) [default: 1e-4]
    #[arg(long, value_name = "H", value_parser = positive, allow_negative_numbers = true)]
    step: Option<f64>,
    /// End time (s) [default: 10]
    #[arg(long, value_name = "T", value_parser = positive, allow_negative_numbers = true)]
    t_end: Option<f64>,
    /// Set a plant or controller parameter of every run by its FMU variable name, before the
    /// switches and the gains (repeatable), as `reproduce --param` does
    #[arg(long, value_name = "NAME=VALUE", value_parser = Override::parse)]
    param: Vec<Override>,
    /// Grid points per gain of the PID searches [default: 5]
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=12))]
    grid: Option<u64>,
    /// Nelder–Mead iterations of each PID search [default: 60]
    #[arg(long, value_name = "N")]
    iterations: Option<u64>,
    /// Skip the PNG
    #[arg(long)]
    no_figures: bool,
    /// Run the README's settings (the defaults), copy ablation.json and the figure to docs/ and
    /// rewrite README.md's block; only --out may be combined with it
    #[arg(long)]
    update_docs: bool,
    #[command(flatten)]
    fmus: FmuDir,
}

impl AblationArgs {
    fn settings(&self) -> Result<Settings, String> {
        if self.update_docs {
            let given = [
                ("--step", self.step.is_some()),
                ("--t-end", self.t_end.is_some()),
                ("--param", !self.param.is_empty()),
                ("--grid", self.grid.is_some()),
                ("--iterations", self.iterations.is_some()),
                ("--no-figures", self.no_figures),
            ];
            if let Some((option, _)) = given.iter().find(|(_, given)| *given) {
                return Err(format!(
                    "`{option}` cannot be combined with `--update-docs`, which runs the README's \
                     settings (only `--out` may be given)"
                ));
            }
        }
        let paper = Settings::paper();
        Ok(Settings {
            step: self.step.unwrap_or(paper.step),
            t_end: self.t_end.unwrap_or(paper.t_end),
            parameters: self
                .param
                .iter()
                .map(|o| (o.name.clone(), o.value))
                .collect(),
            budget: Budget {
                grid: self.grid.map_or(BUDGET.grid, |g| g as usize),
                iterations: self.iterations.unwrap_or(BUDGET.iterations),
            },
        })
    }
}

pub fn run(args: AblationArgs) -> Result<(), Box<dyn Error>> {
    let settings = args.settings()?;
    let out = args.out.clone().unwrap_or_else(|| default_out("ablation"));
    let opened = args.fmus.open()?;
    let fmus = &opened.fmus;
    fmus.check(&settings.base())?;
    println!(
        "ablation: {} runs and two PID searches ({}³ grid, ≤ {} Nelder–Mead iterations each), \
         step {} s, t_end {} s, through the FMUs",
        Variant::ALL.len(),
        settings.budget.grid,
        settings.budget.iterations,
        settings.step,
        settings.t_end
    );
    let started = Instant::now();
    let ablation = ablate(fmus, &settings)?;
    let simulated = started.elapsed();
    let written = write(&out, &ablation, !args.no_figures)?;
    println!();
    print!("{}", console_table(&ablation.summary));
    println!();
    for t in &ablation.summary.searches {
        println!(
            "search {:?}: {} runs, grid best {}, found {}",
            t.effort,
            t.evaluations,
            t.grid_gains.setting(),
            t.gains.setting()
        );
    }
    if args.update_docs {
        for path in update_docs(&out, &ablation.summary)? {
            println!("updated {}", path.display());
        }
    }
    println!(
        "wrote {} files to {} (simulation {:.1} s)",
        written.len(),
        out.display(),
        simulated.as_secs_f64()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::readme::between_markers;
    use hdd_fmi_master::experiment::NativeLoop;

    /// The short ablation the test suite runs through the FMUs: 5.5 s (past the 5 s the late
    /// error starts at) at a 5·10⁻⁴ s step, a 3³ grid and 8 Nelder–Mead iterations per search.
    fn short() -> Settings {
        Settings {
            t_end: 5.5,
            step: 5e-4,
            budget: Budget {
                grid: 3,
                iterations: 8,
            },
            ..Settings::paper()
        }
    }

    /// What every ablation must show, whatever the numbers: each part's switch holds its
    /// estimate at zero while the full law adapts it, the searches never do worse than the
    /// paper's gains (both grids hold them) and keep to the effort bound.
    fn check(s: &Summary) {
        let m = |v: Variant| s.row(v).unwrap_or_else(|| panic!("no {v:?} row")).metrics;
        let full = m(Variant::Full);
        assert!(full.max_w_norm > 0.0 && full.max_abs_sigma_hat > 0.0);
        assert!(full.max_abs_m_hat > 0.0 && full.max_abs_phi_hat > 0.0);
        assert_eq!(m(Variant::NoNetwork).max_w_norm, 0.0);
        assert_eq!(m(Variant::NoSigmaHat).max_abs_sigma_hat, 0.0);
        assert_eq!(m(Variant::NoMHat).max_abs_m_hat, 0.0);
        assert_eq!(m(Variant::NoPhiHat).max_abs_phi_hat, 0.0);
        // Without leakage the estimates only integrate: the run differs from the full law's.
        assert_ne!(m(Variant::NoSigmaMod).rms_error, full.rms_error);
        // u(0) = −k·r(0) = 50 N for the law; u(0) = 5·Kd for the PID.
        assert_eq!(s.effort_bound, full.max_abs_u);
        assert_eq!(full.max_abs_u, 50.0);
        assert!(m(Variant::FullLimited).max_abs_u <= s.effort_bound);
        let paper_pid = m(Variant::Pid);
        for tuned in [Variant::PidTuned, Variant::PidTunedLimited] {
            let t = m(tuned);
            assert!(t.rms_error <= paper_pid.rms_error, "{tuned:?}");
            assert!(t.max_abs_u <= s.effort_bound, "{tuned:?}: {}", t.max_abs_u);
        }
        assert_eq!(s.rows.len(), Variant::ALL.len());
        assert_eq!(s.searches.len(), 2);
        assert!(s
            .searches
            .iter()
            .all(|t| t.evaluations > t.budget.grid.pow(3)));
    }

    #[test]
    fn a_short_ablation_through_the_fmus_switches_each_part_off_and_tunes_the_pid() {
        let opened = FmuDir::at(crate::workspace::tests::packaged())
            .open()
            .unwrap();
        let ablation = ablate(&opened.fmus, &short()).unwrap();
        check(&ablation.summary);
        // The FMUs against the plain-Rust loop on every row (they agree to ~1e-11).
        let base = ablation.summary.settings.base();
        for row in &ablation.summary.rows {
            let experiment =
                row.variant
                    .experiment(&base, ablation.summary.effort_bound, row.gains);
            let native = run_one(&NativeLoop, &experiment, &mut |_| {})
                .unwrap()
                .metrics;
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs().max(1e-12);
            assert!(
                close(row.metrics.rms_error, native.rms_error)
                    && close(row.metrics.max_abs_u, native.max_abs_u),
                "{:?}: {:?} vs {native:?}",
                row.variant,
                row.metrics
            );
        }
        let dir = std::env::temp_dir().join(format!("ablation-files-{}", std::process::id()));
        let written = write(&dir, &ablation, true).unwrap();
        assert_eq!(written.len(), 2 + Variant::ALL.len());
        let back = Summary::load(&dir.join("ablation.json")).unwrap();
        assert_eq!(block(&back), block(&ablation.summary.reread().unwrap()));
        let png = std::fs::read(dir.join(FIGURE)).unwrap();
        assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// The committed summary: the README's block is its rendering, it holds the README's
    /// settings and passes [`check`], and every row is what the plain-Rust loop gives for the
    /// same run today (so a change to the law or the plant makes it stale).
    #[test]
    fn the_readme_block_is_the_committed_summary_and_the_summary_is_fresh() {
        let summary = Summary::load(&root().join(SUMMARY)).unwrap();
        let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
        let committed = between_markers(&readme, BEGIN, END).map(|range| &readme[range]);
        let fresh = block(&summary);
        assert!(
            committed == Some(fresh.as_str()),
            "README's ablation block is stale: run `cargo xtask ablation --update-docs` and \
             commit\nfresh block:\n{fresh}"
        );
        assert_eq!(summary.settings, Settings::paper());
        check(&summary);
        let base = summary.settings.base();
        let runs: Vec<(Variant, Metrics, Metrics)> = summary
            .rows
            .par_iter()
            .map(|row| {
                let experiment = row
                    .variant
                    .experiment(&base, summary.effort_bound, row.gains);
                let native = run_one(&NativeLoop, &experiment, &mut |_| {}).unwrap();
                (row.variant, row.metrics, native.metrics)
            })
            .collect();
        for (variant, committed, native) in runs {
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs().max(1e-12);
            assert!(
                close(committed.rms_error, native.rms_error)
                    && close(committed.rms_error_after_5s, native.rms_error_after_5s)
                    && close(committed.max_abs_u, native.max_abs_u),
                "{variant:?}: committed {committed:?}, native {native:?}: run `cargo xtask \
                 ablation --update-docs`"
            );
        }
        assert!(root().join("docs").join(FIGURE).is_file());
    }

    #[test]
    fn variants_name_their_switches_and_runs() {
        let base = Settings::paper().base();
        let run = Variant::NoNetwork.experiment(&base, 50.0, None);
        assert_eq!(run.kind, RunKind::Adaptive { lambda: 1.0 });
        let config = run.loop_config().unwrap();
        let hdd_servo_fmu::closed_loop::ControllerConfig::Adaptive(p) = config.controller else {
            panic!("an adaptive run without the law");
        };
        assert_eq!((p.gamma, config.initial_estimates.weight), (0.0, 0.0));
        let limited = Variant::FullLimited.experiment(&base, 50.0, None);
        assert!(matches!(
            limited.loop_config().unwrap().controller,
            hdd_servo_fmu::closed_loop::ControllerConfig::Adaptive(p) if p.u_max == 50.0
        ));
        for v in Variant::ALL {
            let json = serde_json::to_string(&v).unwrap();
            assert_eq!(json, format!("\"{}\"", v.name()));
            let value = <Variant as clap::ValueEnum>::to_possible_value(&v).unwrap();
            assert_eq!(value.get_name(), v.name());
            // Every switch is a parameter the native loop and the FMUs know.
            for &(name, value) in v.switches() {
                Override {
                    name: name.to_owned(),
                    value,
                }
                .apply(&mut base.loop_config().unwrap())
                .unwrap();
            }
        }
    }
}

//! Sample designs over named FMU parameters: Monte Carlo or Latin hypercube, each parameter
//! uniform around its nominal value, uniform over an absolute range, or normal truncated to the
//! range the FMU accepts.
//!
//! Nominal values and valid ranges are the FMUs' own: the start value and the setter of the
//! parameter's row in the model's variable table (the rule `fmi2SetReal` applies). Cross rules
//! between parameters (the plant's `fc ≤ fs`, checked at `fmi2ExitInitializationMode`) are not
//! applied here: a sample that breaks one is generated as drawn, and the sweep reports the FMU's
//! refusal as a failure row.
//!
//! Every value comes from the seed and the sample's index alone (and, for a Latin hypercube, the
//! design's size): ChaCha8 keyed by the seed, one stream per sample, one 64-bit word per
//! dimension, so samples can be drawn in any order on any number of threads.

use hdd_fmi_master::overrides::{settable, Override, OverrideError};
use hdd_servo_fmu::fmi::model::{Access, Causality, Model, ModelError};
use hdd_servo_fmu::models::{adaptive::AdaptiveFmu, pid::PidFmu, plant::PlantFmu};
use hdd_servo_fmu::params::{ParameterError, Rule, MAGNITUDE_MAX};
use rand_chacha::rand_core::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use statrs::function::erf::{erfc, erfc_inv};
use std::fmt;
use std::path::{Path, PathBuf};

/// How the sample points are placed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Independent draws.
    MonteCarlo,
    /// One sample in each of `samples` equal-probability strata of every parameter.
    LatinHypercube,
}

/// A controller the sweep runs on every sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Controller {
    Adaptive,
    Pid,
}

/// A width given relative to the nominal value (`30%`) or in the parameter's unit (`0.05`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Amount {
    /// Fraction of |nominal| (30 % is 0.3).
    Relative(f64),
    Absolute(f64),
}

impl Amount {
    fn of(self, nominal: f64) -> f64 {
        match self {
            Self::Relative(fraction) => fraction * nominal.abs(),
            Self::Absolute(value) => value,
        }
    }
}

/// How one parameter varies, as `--spread NAME=SPREAD` gives it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Spread {
    /// `±30%` (or `+-30%`, `±0.1`): uniform over nominal ± half-width.
    Uniform { half_width: Amount },
    /// `normal:σ=10%` (or `sigma=`, an absolute `σ=0.05`): normal around the nominal value,
    /// truncated to the parameter's valid range.
    Normal { sigma: Amount },
    /// `0..0.3`: uniform over an absolute range.
    Range { lo: f64, hi: f64 },
}

/// Why a `--spread` argument was refused.
#[derive(Debug, Clone, PartialEq)]
pub enum SpreadError {
    /// Not `NAME=SPREAD`, or an empty name.
    Syntax(String),
    /// The part after `=` is none of `±W`, `normal:σ=W`, `LO..HI`.
    UnknownForm {
        name: String,
        text: String,
    },
    NotANumber {
        name: String,
        text: String,
    },
    /// A half-width or σ that is not finite and > 0.
    NotPositive {
        name: String,
        value: f64,
    },
    /// `LO..HI` with `LO ≥ HI` or a bound that is not finite.
    EmptyRange {
        name: String,
        lo: f64,
        hi: f64,
    },
}

impl fmt::Display for SpreadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Syntax(arg) => write!(f, "`--spread {arg}`: expected NAME=SPREAD"),
            Self::UnknownForm { name, text } => write!(
                f,
                "spread of `{name}`: `{text}` is none of `±30%`, `±0.1`, `normal:σ=10%`, \
                 `normal:σ=0.05`, `0..0.3`"
            ),
            Self::NotANumber { name, text } => {
                write!(f, "spread of `{name}`: `{text}` is not a number")
            }
            Self::NotPositive { name, value } => {
                write!(
                    f,
                    "spread of `{name}`: width {value} must be finite and > 0"
                )
            }
            Self::EmptyRange { name, lo, hi } => {
                write!(
                    f,
                    "spread of `{name}`: range {lo}..{hi} must be finite with LO < HI"
                )
            }
        }
    }
}

impl std::error::Error for SpreadError {}

/// One parameter and its spread, as given.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamSpread {
    pub name: String,
    pub spread: Spread,
    /// The text it was parsed from (kept for `design.json` and the summary).
    pub text: String,
}

impl ParamSpread {
    /// Parses `NAME=±30%`, `NAME=normal:σ=10%`, `NAME=LO..HI` (spaces around parts allowed).
    pub fn parse(arg: &str) -> Result<Self, SpreadError> {
        let (name, text) = arg
            .split_once('=')
            .ok_or_else(|| SpreadError::Syntax(arg.to_owned()))?;
        let (name, text) = (name.trim(), text.trim());
        if name.is_empty() {
            return Err(SpreadError::Syntax(arg.to_owned()));
        }
        let unknown = || SpreadError::UnknownForm {
            name: name.to_owned(),
            text: text.to_owned(),
        };
        let number = |t: &str| -> Result<f64, SpreadError> {
            t.trim().parse().map_err(|_| SpreadError::NotANumber {
                name: name.to_owned(),
                text: t.trim().to_owned(),
            })
        };
        let amount = |t: &str| -> Result<Amount, SpreadError> {
            let t = t.trim();
            let (value, relative) = match t.strip_suffix('%') {
                Some(percent) => (number(percent)? / 100.0, true),
                None => (number(t)?, false),
            };
            if !(value.is_finite() && value > 0.0) {
                return Err(SpreadError::NotPositive {
                    name: name.to_owned(),
                    value,
                });
            }
            Ok(if relative {
                Amount::Relative(value)
            } else {
                Amount::Absolute(value)
            })
        };
        let spread = if let Some(width) = text.strip_prefix('±').or(text.strip_prefix("+-")) {
            Spread::Uniform {
                half_width: amount(width)?,
            }
        } else if let Some(rest) = text.strip_prefix("normal:") {
            let (key, width) = rest.split_once('=').ok_or_else(unknown)?;
            if !matches!(key.trim(), "σ" | "sigma") {
                return Err(unknown());
            }
            Spread::Normal {
                sigma: amount(width)?,
            }
        } else if let Some((lo, hi)) = text.split_once("..") {
            let (lo, hi) = (number(lo)?, number(hi)?);
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(SpreadError::EmptyRange {
                    name: name.to_owned(),
                    lo,
                    hi,
                });
            }
            Spread::Range { lo, hi }
        } else {
            return Err(unknown());
        };
        Ok(Self {
            name: name.to_owned(),
            spread,
            text: text.to_owned(),
        })
    }

    /// `NAME=SPREAD` again.
    pub fn arg(&self) -> String {
        format!("{}={}", self.name, self.text)
    }
}

impl Serialize for ParamSpread {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(&self.arg())
    }
}

impl<'de> Deserialize<'de> for ParamSpread {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let text = String::deserialize(deserializer)?;
        Self::parse(&text).map_err(serde::de::Error::custom)
    }
}

/// The set of values a parameter's FMU setter accepts, from its [`Rule`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValidRange {
    pub lo: f64,
    pub hi: f64,
    /// Whether `lo` itself is refused (`> 0`).
    pub lo_open: bool,
}

impl ValidRange {
    fn of(rule: Option<Rule>) -> Self {
        let (lo, hi, lo_open) = match rule {
            Some(Rule::Positive | Rule::WholePeriods(_)) => (0.0, f64::INFINITY, true),
            Some(Rule::NonNegative) => (0.0, f64::INFINITY, false),
            Some(Rule::Within(lo, hi)) => (lo, hi, false),
            Some(Rule::Magnitude) => (-MAGNITUDE_MAX, MAGNITUDE_MAX, false),
            // Finite only (cross rules such as `AtMost` are checked at initialization).
            Some(Rule::Finite | Rule::AtMost(_)) | None => {
                (f64::NEG_INFINITY, f64::INFINITY, false)
            }
        };
        Self { lo, hi, lo_open }
    }

    /// Whether `[lo, hi]` lies inside the range (an open lower end may be touched: draws never
    /// reach the ends of a uniform range).
    fn covers(&self, lo: f64, hi: f64) -> bool {
        lo >= self.lo && hi <= self.hi
    }
}

impl fmt::Display for ValidRange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let open = if self.lo_open { '(' } else { '[' };
        let close = if self.hi.is_finite() { ']' } else { ')' };
        write!(f, "{open}{}, {}{close}", self.lo, self.hi)
    }
}

/// What the FMUs' variable tables say about one Real parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParameterInfo {
    /// The start value.
    pub nominal: f64,
    pub valid: ValidRange,
}

/// Why a name cannot be swept.
#[derive(Debug, Clone, PartialEq)]
pub enum LookupError {
    /// No parameter of that name in any of the three FMUs.
    Unknown(String),
    /// A parameter, but Integer or Boolean.
    NotReal {
        name: String,
        type_name: &'static str,
    },
}

/// A Real parameter of one of the FMUs: its start value and the check its setter applies.
struct RealParameter {
    nominal: f64,
    check: Box<dyn Fn(f64) -> Result<(), ModelError>>,
}

fn real_parameter_of<M: Model>(name: &str) -> Option<Result<RealParameter, LookupError>> {
    let variable = M::variables()
        .iter()
        .find(|v| v.name == name && v.causality == Causality::Parameter)?;
    let Access::Real {
        get,
        set: Some(set),
    } = variable.access
    else {
        return Some(Err(LookupError::NotReal {
            name: name.to_owned(),
            type_name: variable.type_name(),
        }));
    };
    Some(Ok(RealParameter {
        nominal: get(&M::new()),
        check: Box::new(move |value| set(&mut M::new(), value)),
    }))
}

/// The Real parameter `name` of the plant, else of the adaptive, else of the PID controller.
fn real_parameter(name: &str) -> Result<RealParameter, LookupError> {
    real_parameter_of::<PlantFmu>(name)
        .or_else(|| real_parameter_of::<AdaptiveFmu>(name))
        .or_else(|| real_parameter_of::<PidFmu>(name))
        .unwrap_or_else(|| Err(LookupError::Unknown(name.to_owned())))
}

/// The nominal value and valid range of the Real parameter `name`. The range is the rule its
/// setter reports when offered the most negative and the largest finite value (a setter that
/// takes both has only the finiteness rule).
pub fn parameter_info(name: &str) -> Result<ParameterInfo, LookupError> {
    let parameter = real_parameter(name)?;
    let rule = [-f64::MAX, f64::MAX]
        .into_iter()
        .find_map(|probe| match (parameter.check)(probe) {
            Err(ModelError::Parameter(ParameterError { rule, .. })) => Some(rule),
            _ => None,
        });
    Ok(ParameterInfo {
        nominal: parameter.nominal,
        valid: ValidRange::of(rule),
    })
}

/// One swept parameter, resolved: the distribution its values are drawn from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Distribution {
    Uniform {
        lo: f64,
        hi: f64,
    },
    /// Normal `N(mean, sigma²)` conditioned on `[lo, hi]` (either may be infinite).
    TruncatedNormal {
        mean: f64,
        sigma: f64,
        lo: f64,
        hi: f64,
    },
}

/// `Φ(z)`, the standard normal CDF.
fn phi(z: f64) -> f64 {
    0.5 * erfc(-z / std::f64::consts::SQRT_2)
}

/// `Φ⁻¹(p)` for `p ∈ (0, 1)`.
fn phi_inv(p: f64) -> f64 {
    -std::f64::consts::SQRT_2 * erfc_inv(2.0 * p)
}

impl Distribution {
    /// The value at probability `u ∈ (0, 1)`: the inverse CDF.
    pub fn quantile(&self, u: f64) -> f64 {
        match *self {
            Self::Uniform { lo, hi } => lo + u * (hi - lo),
            Self::TruncatedNormal {
                mean,
                sigma,
                lo,
                hi,
            } => {
                let (alpha, beta) = ((lo - mean) / sigma, (hi - mean) / sigma);
                if alpha > 0.0 {
                    // Both ends in the upper tail, where 1 − Φ loses digits: mirror about the mean.
                    let mirrored = Self::TruncatedNormal {
                        mean,
                        sigma,
                        lo: 2.0 * mean - hi,
                        hi: 2.0 * mean - lo,
                    };
                    return 2.0 * mean - mirrored.quantile(1.0 - u);
                }
                let (p_lo, p_hi) = (phi(alpha), phi(beta));
                let p = p_lo + u * (p_hi - p_lo);
                (mean + sigma * phi_inv(p)).clamp(lo, hi)
            }
        }
    }
}

/// A swept parameter with its resolved distribution.
#[derive(Debug, Clone, PartialEq)]
pub struct Dimension {
    pub name: String,
    pub info: ParameterInfo,
    pub distribution: Distribution,
}

/// Why a design cannot be used.
#[derive(Debug)]
pub enum DesignError {
    Spread(SpreadError),
    Lookup(LookupError),
    /// `lambda` and other names with their own option.
    UseOption(OverrideError),
    Duplicate(String),
    /// A uniform spread reaching outside the values the FMU accepts.
    OutsideValidRange {
        name: String,
        lo: f64,
        hi: f64,
        valid: ValidRange,
    },
    /// A relative width around a nominal value of 0.
    ZeroNominal(String),
    /// `samples`, `t_end`, `step`, `controllers` or `lambda` out of range.
    Setting {
        name: &'static str,
        reason: String,
    },
    Toml {
        path: PathBuf,
        source: toml::de::Error,
    },
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

impl fmt::Display for DesignError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Spread(e) => e.fmt(f),
            Self::Lookup(LookupError::Unknown(name)) => {
                write!(f, "`{name}` is no parameter of the FMUs")
            }
            Self::Lookup(LookupError::NotReal { name, type_name }) => {
                write!(
                    f,
                    "`{name}` is an {type_name} parameter; only Real ones are swept"
                )
            }
            Self::UseOption(e) => e.fmt(f),
            Self::Duplicate(name) => write!(f, "`{name}` is given two spreads"),
            Self::OutsideValidRange {
                name,
                lo,
                hi,
                valid,
            } => write!(
                f,
                "spread of `{name}` covers [{lo}, {hi}], outside the valid range {valid}"
            ),
            Self::ZeroNominal(name) => write!(
                f,
                "`{name}` has a nominal value of 0: give its width in units, not in %"
            ),
            Self::Setting { name, reason } => write!(f, "`{name}`: {reason}"),
            Self::Toml { path, source } => write!(f, "{}: {source}", path.display()),
            Self::Io { path, source } => write!(f, "{}: {source}", path.display()),
        }
    }
}

impl std::error::Error for DesignError {}

impl From<SpreadError> for DesignError {
    fn from(e: SpreadError) -> Self {
        Self::Spread(e)
    }
}

impl Dimension {
    /// Resolves `spread` against the FMUs' tables.
    pub fn resolve(spread: &ParamSpread) -> Result<Self, DesignError> {
        let name = spread.name.clone();
        if !settable(&name) {
            let refused = Override::parse(&format!("{name}=0"));
            if let Err(e) = refused {
                return Err(DesignError::UseOption(e));
            }
        }
        let info = parameter_info(&name).map_err(DesignError::Lookup)?;
        let nominal = info.nominal;
        let width = |amount: Amount| {
            let w = amount.of(nominal);
            if w > 0.0 {
                Ok(w)
            } else {
                Err(DesignError::ZeroNominal(name.clone()))
            }
        };
        let uniform = |lo: f64, hi: f64| {
            if info.valid.covers(lo, hi) {
                Ok(Distribution::Uniform { lo, hi })
            } else {
                Err(DesignError::OutsideValidRange {
                    name: name.clone(),
                    lo,
                    hi,
                    valid: info.valid,
                })
            }
        };
        let distribution = match spread.spread {
            Spread::Uniform { half_width } => {
                let w = width(half_width)?;
                uniform(nominal - w, nominal + w)?
            }
            Spread::Range { lo, hi } => uniform(lo, hi)?,
            Spread::Normal { sigma } => Distribution::TruncatedNormal {
                mean: nominal,
                sigma: width(sigma)?,
                lo: info.valid.lo,
                hi: info.valid.hi,
            },
        };
        Ok(Self {
            name,
            info,
            distribution,
        })
    }
}

/// A sweep's settings: what `--spread`, `--samples`, … or a TOML file give.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Design {
    pub method: Method,
    pub samples: usize,
    pub seed: u64,
    pub t_end: f64,
    pub step: f64,
    pub controllers: Vec<Controller>,
    /// `λ` of the adaptive law.
    pub lambda: f64,
    /// `NAME=SPREAD`, in the order the dimensions are drawn.
    pub spread: Vec<ParamSpread>,
}

/// The default design's spreads (README, "Robustness across drives").
pub const DEFAULT_SPREADS: [&str; 8] = [
    "sigma0=±30%",
    "sigma1=±30%",
    "sigma2=±30%",
    "fc=±30%",
    "fs=±30%",
    "vs=±30%",
    "m=±20%",
    "d_amp=0..0.3",
];

impl Default for Design {
    /// Pivot friction ±30 %, mass ±20 %, disturbance amplitude 0–0.3 N, uniform, Latin
    /// hypercube, 1000 drives, both controllers, the paper's 10 s at 10⁻⁴ s and λ = 1.
    fn default() -> Self {
        Self {
            method: Method::LatinHypercube,
            samples: 1000,
            seed: 1,
            t_end: 10.0,
            step: 1e-4,
            controllers: vec![Controller::Adaptive, Controller::Pid],
            lambda: 1.0,
            spread: DEFAULT_SPREADS
                .iter()
                .map(|s| ParamSpread::parse(s).expect("the default spreads parse"))
                .collect(),
        }
    }
}

impl Design {
    /// Reads a TOML design; keys left out take the default design's values, except that a
    /// file's `spread` list replaces the default one.
    pub fn load(path: &Path) -> Result<Self, DesignError> {
        let text = std::fs::read_to_string(path).map_err(|source| DesignError::Io {
            path: path.to_owned(),
            source,
        })?;
        Self::from_toml(&text).map_err(|source| DesignError::Toml {
            path: path.to_owned(),
            source,
        })
    }

    pub fn from_toml(text: &str) -> Result<Self, toml::de::Error> {
        /// The file's keys, each optional.
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct File {
            method: Option<Method>,
            samples: Option<usize>,
            seed: Option<u64>,
            t_end: Option<f64>,
            step: Option<f64>,
            controllers: Option<Vec<Controller>>,
            lambda: Option<f64>,
            spread: Option<Vec<ParamSpread>>,
        }
        let file: File = toml::from_str(text)?;
        let d = Self::default();
        Ok(Self {
            method: file.method.unwrap_or(d.method),
            samples: file.samples.unwrap_or(d.samples),
            seed: file.seed.unwrap_or(d.seed),
            t_end: file.t_end.unwrap_or(d.t_end),
            step: file.step.unwrap_or(d.step),
            controllers: file.controllers.unwrap_or(d.controllers),
            lambda: file.lambda.unwrap_or(d.lambda),
            spread: file.spread.unwrap_or(d.spread),
        })
    }

    #[cfg(test)]
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a design is plain data")
    }

    /// Checks the settings and resolves every spread: the plan samples are drawn from.
    pub fn plan(&self) -> Result<Plan, DesignError> {
        let setting = |name, reason: &str| {
            Err(DesignError::Setting {
                name,
                reason: reason.to_owned(),
            })
        };
        if self.samples == 0 || self.samples > u32::MAX as usize {
            return setting("samples", "must be between 1 and 2^32 - 1");
        }
        if !(self.step.is_finite() && self.step > 0.0) {
            return setting("step", "must be finite and > 0");
        }
        // At least one whole step, as the loops round t_end to whole steps.
        if !(self.t_end.is_finite() && self.t_end >= self.step / 2.0) {
            return setting("t_end", "must be finite and at least half a step");
        }
        let mut controllers = self.controllers.clone();
        controllers.sort_unstable();
        controllers.dedup();
        if controllers.is_empty() || controllers.len() != self.controllers.len() {
            return setting(
                "controllers",
                "must name each controller at most once, and one at least",
            );
        }
        let lambda = real_parameter("lambda").map(|p| (p.check)(self.lambda));
        if let Ok(Err(e)) = lambda {
            return setting("lambda", &e.to_string());
        }
        let mut dimensions: Vec<Dimension> = Vec::with_capacity(self.spread.len());
        for spread in &self.spread {
            if dimensions.iter().any(|d| d.name == spread.name) {
                return Err(DesignError::Duplicate(spread.name.clone()));
            }
            dimensions.push(Dimension::resolve(spread)?);
        }
        let strata = match self.method {
            Method::MonteCarlo => None,
            Method::LatinHypercube => Some(
                (0..dimensions.len())
                    .map(|d| permutation(self.seed, d as u64, self.samples))
                    .collect(),
            ),
        };
        Ok(Plan {
            dimensions,
            samples: self.samples,
            seed: self.seed,
            strata,
        })
    }
}

/// Stream numbers at and above this are the Latin hypercube's permutations (one per
/// dimension); below it, one per sample.
const PERMUTATION_STREAMS: u64 = 1 << 63;

/// The generator of one stream: ChaCha8 keyed by the seed (little-endian, zero-padded).
fn stream(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    let mut rng = ChaCha8Rng::from_seed(key);
    rng.set_stream(stream);
    rng
}

/// A uniform double in the open interval (0, 1): 53 random bits, offset by half a unit.
fn open_unit(word: u64) -> f64 {
    ((word >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64)
}

/// An unbiased integer in `0..n` (rejection of the top partial block). Written out rather than
/// taken from `rand`, whose value stability is not promised across versions.
fn below(rng: &mut ChaCha8Rng, n: u64) -> u64 {
    let zone = u64::MAX - (u64::MAX % n);
    loop {
        let word = rng.next_u64();
        if word < zone {
            return word % n;
        }
    }
}

/// Dimension `d`'s strata, `strata[i]` for sample `i`: a Fisher–Yates shuffle of `0..n`.
fn permutation(seed: u64, d: u64, n: usize) -> Vec<u32> {
    let mut rng = stream(seed, PERMUTATION_STREAMS + d);
    // n ≤ u32::MAX, checked by `Design::plan`.
    let mut strata: Vec<u32> = (0..n as u32).collect();
    for i in (1..n).rev() {
        let j = below(&mut rng, i as u64 + 1) as usize;
        strata.swap(i, j);
    }
    strata
}

/// A resolved design, ready to draw samples from in any order.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub dimensions: Vec<Dimension>,
    pub samples: usize,
    pub seed: u64,
    /// Latin hypercube: per dimension, the stratum of each sample.
    strata: Option<Vec<Vec<u32>>>,
}

/// One drive: its index in the design and one value per dimension.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    pub index: usize,
    pub values: Vec<f64>,
}

impl Plan {
    /// The probability `u ∈ (0, 1)` of sample `index` in dimension `d`, given `word`.
    fn probability(&self, index: usize, d: usize, word: u64) -> f64 {
        let u = open_unit(word);
        match &self.strata {
            None => u,
            Some(strata) => (f64::from(strata[d][index]) + u) / self.samples as f64,
        }
    }

    /// Sample `index` (< `samples`), from the seed and the index alone.
    pub fn sample(&self, index: usize) -> Sample {
        assert!(index < self.samples, "sample {index} of {}", self.samples);
        let mut rng = stream(self.seed, index as u64);
        let values = self
            .dimensions
            .iter()
            .enumerate()
            .map(|(d, dim)| {
                let word = rng.next_u64();
                dim.distribution.quantile(self.probability(index, d, word))
            })
            .collect();
        Sample { index, values }
    }

    /// Every sample, in index order.
    pub fn samples(&self) -> Vec<Sample> {
        (0..self.samples).map(|i| self.sample(i)).collect()
    }

    pub fn names(&self) -> Vec<&str> {
        self.dimensions.iter().map(|d| d.name.as_str()).collect()
    }

    /// The sample as the `--param` values the master applies to both FMUs.
    pub fn overrides(&self, sample: &Sample) -> Vec<Override> {
        self.dimensions
            .iter()
            .zip(&sample.values)
            .map(|(d, &value)| Override {
                name: d.name.clone(),
                value,
            })
            .collect()
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// The default design with another method, size and spreads (shared by the sweep's tests).
    pub(crate) fn design(method: Method, samples: usize, spread: &[&str]) -> Design {
        Design {
            method,
            samples,
            spread: spread
                .iter()
                .map(|s| ParamSpread::parse(s).unwrap())
                .collect(),
            ..Design::default()
        }
    }

    #[test]
    fn spreads_parse_in_every_documented_form() {
        let parse = |s: &str| ParamSpread::parse(s).unwrap().spread;
        assert_eq!(
            parse("m=±20%"),
            Spread::Uniform {
                half_width: Amount::Relative(0.2)
            }
        );
        assert_eq!(
            parse(" fc = +-0.1 "),
            Spread::Uniform {
                half_width: Amount::Absolute(0.1)
            }
        );
        assert_eq!(
            parse("fs=normal:σ=10%"),
            Spread::Normal {
                sigma: Amount::Relative(0.1)
            }
        );
        assert_eq!(
            parse("fs=normal:sigma=0.05"),
            Spread::Normal {
                sigma: Amount::Absolute(0.05)
            }
        );
        assert_eq!(parse("d_amp=0..0.3"), Spread::Range { lo: 0.0, hi: 0.3 });
        assert_eq!(ParamSpread::parse("m = ±20%").unwrap().arg(), "m=±20%");
    }

    #[test]
    fn malformed_spreads_are_refused_with_a_typed_reason() {
        let err = |s: &str| ParamSpread::parse(s).unwrap_err();
        assert!(matches!(err("m"), SpreadError::Syntax(_)));
        assert!(matches!(err("=±3%"), SpreadError::Syntax(_)));
        assert!(matches!(err("m=30%"), SpreadError::UnknownForm { .. }));
        assert!(matches!(
            err("m=normal:mu=3"),
            SpreadError::UnknownForm { .. }
        ));
        assert!(matches!(err("m=normal:σ"), SpreadError::UnknownForm { .. }));
        assert!(matches!(err("m=±x%"), SpreadError::NotANumber { ref text, .. } if text == "x"));
        assert!(matches!(err("m=0..y"), SpreadError::NotANumber { .. }));
        assert!(matches!(err("m=±0%"), SpreadError::NotPositive { .. }));
        assert!(matches!(
            err("m=normal:σ=-1"),
            SpreadError::NotPositive { .. }
        ));
        assert!(matches!(err("m=±inf"), SpreadError::NotPositive { .. }));
        assert!(matches!(err("m=0.3..0"), SpreadError::EmptyRange { .. }));
        assert!(matches!(err("m=1..1"), SpreadError::EmptyRange { .. }));
        let text = err("sigma0=30%").to_string();
        assert!(
            text.contains("`sigma0`") && text.contains("normal:σ=10%"),
            "{text}"
        );
    }

    #[test]
    fn nominal_values_and_valid_ranges_are_the_fmus_own() {
        let m = parameter_info("m").unwrap();
        assert_eq!(m.nominal, 1.0);
        assert_eq!(
            m.valid,
            ValidRange {
                lo: 0.0,
                hi: f64::INFINITY,
                lo_open: true
            }
        );
        let sigma1 = parameter_info("sigma1").unwrap();
        assert_eq!(sigma1.nominal, 1e5_f64.sqrt());
        assert!(!sigma1.valid.lo_open && sigma1.valid.lo == 0.0);
        let d_amp = parameter_info("d_amp").unwrap();
        assert_eq!(d_amp.nominal, 0.1);
        // Finite and within the magnitude every Real parameter keeps (issue 16).
        assert_eq!(d_amp.valid.lo, -MAGNITUDE_MAX);
        // A controller parameter is found in its FMU.
        assert_eq!(parameter_info("kp").unwrap().nominal, 10.0);
        assert_eq!(
            parameter_info("bogus"),
            Err(LookupError::Unknown("bogus".into()))
        );
        assert!(matches!(
            parameter_info("rbf_nodes"),
            Err(LookupError::NotReal {
                type_name: "Integer",
                ..
            })
        ));
    }

    #[test]
    fn designs_that_cannot_run_are_refused() {
        let plan = |d: Design| d.plan().unwrap_err();
        assert!(matches!(
            plan(design(Method::MonteCarlo, 4, &["m=±150%"])),
            DesignError::OutsideValidRange { .. }
        ));
        assert!(matches!(
            plan(design(Method::MonteCarlo, 4, &["sigma2=-1..1"])),
            DesignError::OutsideValidRange { .. }
        ));
        assert!(matches!(
            plan(design(Method::MonteCarlo, 4, &["x0=±10%"])),
            DesignError::ZeroNominal(_)
        ));
        assert!(matches!(
            plan(design(Method::MonteCarlo, 4, &["lambda=±10%"])),
            DesignError::UseOption(_)
        ));
        assert!(matches!(
            plan(design(Method::MonteCarlo, 4, &["m=±1%", "m=±2%"])),
            DesignError::Duplicate(_)
        ));
        assert!(matches!(
            plan(design(Method::MonteCarlo, 4, &["x=±1%"])),
            DesignError::Lookup(LookupError::Unknown(_))
        ));
        assert!(matches!(
            plan(design(Method::MonteCarlo, 0, &[])),
            DesignError::Setting {
                name: "samples",
                ..
            }
        ));
        let bad_lambda = Design {
            lambda: -1.0,
            ..Design::default()
        };
        let e = plan(bad_lambda);
        assert!(
            matches!(e, DesignError::Setting { name: "lambda", ref reason } if reason.contains("-1")),
            "{e}"
        );
        let twice = Design {
            controllers: vec![Controller::Pid, Controller::Pid],
            ..Design::default()
        };
        assert!(matches!(
            plan(twice),
            DesignError::Setting {
                name: "controllers",
                ..
            }
        ));
    }

    #[test]
    fn a_toml_design_reads_back_and_defaults_what_it_leaves_out() {
        let d = Design::default();
        assert_eq!(Design::from_toml(&d.to_toml()).unwrap(), d);
        let file = r#"
            method = "monte-carlo"
            samples = 20
            spread = ["fs=normal:σ=10%", "d_amp=0..0.3"]
        "#;
        let read = Design::from_toml(file).unwrap();
        assert_eq!(read.method, Method::MonteCarlo);
        assert_eq!(read.samples, 20);
        assert_eq!(read.t_end, d.t_end);
        assert_eq!(read.spread.len(), 2);
        assert!(
            Design::from_toml("sample = 3").is_err(),
            "unknown keys are refused"
        );
        let bad = Design::from_toml("spread = [\"m=30%\"]").unwrap_err();
        assert!(bad.to_string().contains("`m`"), "{bad}");
    }

    #[test]
    fn the_example_design_file_is_the_default_design() {
        let path = crate::workspace::root().join("examples/sweep_design.toml");
        assert_eq!(Design::load(&path).unwrap(), Design::default());
        let missing = Design::load(Path::new("/nonexistent/design.toml")).unwrap_err();
        assert!(matches!(missing, DesignError::Io { .. }), "{missing}");
    }

    #[test]
    fn a_latin_hypercube_puts_one_sample_in_each_stratum_of_every_dimension() {
        let n = 257;
        let plan = design(Method::LatinHypercube, n, &DEFAULT_SPREADS)
            .plan()
            .unwrap();
        let samples = plan.samples();
        for (d, dim) in plan.dimensions.iter().enumerate() {
            let Distribution::Uniform { lo, hi } = dim.distribution else {
                panic!("the default design is uniform");
            };
            let mut count = vec![0; n];
            for s in &samples {
                let v = s.values[d];
                assert!(v > lo && v < hi, "{} = {v} in ({lo}, {hi})", dim.name);
                let stratum = ((v - lo) / (hi - lo) * n as f64).floor() as usize;
                count[stratum] += 1;
            }
            assert!(count.iter().all(|&c| c == 1), "{}: {count:?}", dim.name);
        }
    }

    #[test]
    fn monte_carlo_samples_are_not_stratified_but_uniform() {
        // A control for the test above: independent draws leave strata empty (for n = 257 the
        // chance that none is empty is n!/nⁿ ≈ 1e-110).
        let n = 257;
        let plan = design(Method::MonteCarlo, n, &["m=±20%"]).plan().unwrap();
        let mut count = vec![0; n];
        for s in plan.samples() {
            count[((s.values[0] - 0.8) / 0.4 * n as f64).floor() as usize] += 1;
        }
        assert!(count.contains(&0));
    }

    #[test]
    fn truncated_normal_samples_stay_valid_with_about_the_requested_sigma() {
        // fs = 1.5 with σ = 10 % (0.15): truncation at 0 is 10σ away and changes nothing
        // measurable, so the sample's standard deviation estimates 0.15. Its standard error is
        // σ/√(2n) ≈ 0.00075 at n = 20000; 5 of those is 0.0037.
        let n = 20_000;
        let plan = design(Method::MonteCarlo, n, &["fs=normal:σ=10%"])
            .plan()
            .unwrap();
        let values: Vec<f64> = plan.samples().iter().map(|s| s.values[0]).collect();
        let mean = values.iter().sum::<f64>() / n as f64;
        let sd = (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
        assert!(
            (mean - 1.5).abs() < 5.0 * 0.15 / (n as f64).sqrt(),
            "mean {mean}"
        );
        assert!((sd - 0.15).abs() < 0.0037, "sd {sd}");

        // σ = 100 % of m = 1: the normal would go negative a sixth of the time; truncated to
        // m > 0 every sample is valid, and the mean is that of the truncated normal,
        // 1 + φ(1)/Φ(1) = 1.2876 (standard error ≈ 0.6/√n = 0.0042 at n = 20000; 5 of them 0.021).
        let plan = design(Method::MonteCarlo, n, &["m=normal:σ=100%"])
            .plan()
            .unwrap();
        let values: Vec<f64> = plan.samples().iter().map(|s| s.values[0]).collect();
        assert!(values.iter().all(|&m| m > 0.0 && m.is_finite()));
        let mean = values.iter().sum::<f64>() / n as f64;
        let expected = 1.0 + (-0.5f64).exp() / (2.0 * std::f64::consts::PI).sqrt() / phi(1.0);
        assert!(
            (mean - expected).abs() < 0.021,
            "mean {mean}, expected {expected}"
        );
        // Every value passes the FMU's own setter.
        let m = real_parameter("m").unwrap();
        assert!(values.iter().all(|&v| (m.check)(v).is_ok()));
    }

    #[test]
    fn the_truncated_normal_quantile_respects_both_ends_and_the_upper_tail() {
        let d = Distribution::TruncatedNormal {
            mean: 0.0,
            sigma: 1.0,
            lo: 3.0,
            hi: 4.0,
        };
        let mut last = 3.0;
        for k in 1..100 {
            let x = d.quantile(k as f64 / 100.0);
            assert!((3.0..=4.0).contains(&x) && x >= last, "{x}");
            last = x;
        }
        // The median of N(0,1) on [3, 4], Φ(x) = (Φ(3) + Φ(4))/2: scipy's
        // `truncnorm.ppf(0.5, 3, 4)` gives 3.1984741317619534.
        assert!(
            (d.quantile(0.5) - 3.1984741317619534).abs() < 1e-9,
            "{}",
            d.quantile(0.5)
        );
    }

    #[test]
    fn a_sample_depends_only_on_the_seed_and_its_index() {
        for method in [Method::MonteCarlo, Method::LatinHypercube] {
            let plan = design(method, 300, &DEFAULT_SPREADS).plan().unwrap();
            let in_order = plan.samples();
            // Backwards, and strided across four threads as a parallel sweep would take them.
            let mut reversed: Vec<Sample> = (0..300).rev().map(|i| plan.sample(i)).collect();
            reversed.reverse();
            assert_eq!(reversed, in_order);
            let mut threaded: Vec<Sample> = std::thread::scope(|scope| {
                let handles: Vec<_> = (0..4)
                    .map(|t| {
                        let plan = &plan;
                        scope.spawn(move || {
                            (t..300)
                                .step_by(4)
                                .map(|i| plan.sample(i))
                                .collect::<Vec<_>>()
                        })
                    })
                    .collect();
                handles
                    .into_iter()
                    .flat_map(|h| h.join().unwrap())
                    .collect()
            });
            threaded.sort_by_key(|s| s.index);
            assert_eq!(threaded, in_order);
            // And a fresh plan from the same design draws the same, bit for bit.
            let again = design(method, 300, &DEFAULT_SPREADS).plan().unwrap();
            assert_eq!(again.samples(), in_order);
            let other_seed = Design {
                seed: 2,
                ..design(method, 300, &DEFAULT_SPREADS)
            };
            assert_ne!(other_seed.plan().unwrap().samples(), in_order);
        }
    }

    #[test]
    fn a_sample_breaking_fc_le_fs_is_kept_for_the_fmu_to_refuse() {
        // fc ∈ 1 ± 30 %, fs ∈ 1.5 ± 30 %: P(fc > fs) = (0.25²/2)/(0.6·0.9) = 5.8 %.
        let plan = design(Method::LatinHypercube, 2000, &DEFAULT_SPREADS)
            .plan()
            .unwrap();
        let names = plan.names();
        let (fc, fs) = (
            names.iter().position(|&n| n == "fc").unwrap(),
            names.iter().position(|&n| n == "fs").unwrap(),
        );
        let broken = plan
            .samples()
            .iter()
            .filter(|s| s.values[fc] > s.values[fs])
            .count();
        // Binomial standard deviation at n = 2000: √(2000·0.058·0.942) ≈ 10.5; allow 5 of them.
        assert!((broken as f64 - 0.0579 * 2000.0).abs() < 53.0, "{broken}");
    }

    #[test]
    fn overrides_name_every_swept_parameter() {
        let plan = design(Method::MonteCarlo, 3, &["m=±20%", "d_amp=0..0.3"])
            .plan()
            .unwrap();
        let s = plan.sample(2);
        let o = plan.overrides(&s);
        assert_eq!(o.len(), 2);
        assert_eq!((o[0].name.as_str(), o[0].value), ("m", s.values[0]));
        assert_eq!((o[1].name.as_str(), o[1].value), ("d_amp", s.values[1]));
    }
}

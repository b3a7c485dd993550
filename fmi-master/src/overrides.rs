//! `--param NAME=VALUE`: plant and controller parameters by their FMU variable names (SPEC §4).
//!
//! Parsing is the same for both loops; the native loop resolves names in the table below, the
//! FMU loop in the FMUs' own `modelDescription.xml` ([`crate::FmuLoop`]).

use hdd_servo_fmu::closed_loop::{ControllerConfig, LoopConfig};
use hdd_servo_fmu::reference::Reference;
use std::fmt;

/// One settable parameter of a closed-loop experiment.
struct Knob {
    name: &'static str,
    /// Writes the value into the config; only touches the parts the config has (e.g. `kp` skips
    /// adaptive runs).
    set: fn(&mut LoopConfig, f64),
    /// Whether the value must be a whole number (`rbf_nodes`).
    integer: bool,
}

macro_rules! plant {
    ($name:literal, $field:ident) => {
        Knob {
            name: $name,
            set: |c, v| c.plant.$field = v,
            integer: false,
        }
    };
}

macro_rules! initial {
    ($name:literal, $field:ident) => {
        Knob {
            name: $name,
            set: |c, v| c.initial_state.$field = v,
            integer: false,
        }
    };
}

macro_rules! adaptive {
    ($name:literal, $($field:ident).+) => {
        Knob {
            name: $name,
            set: |c, v| {
                if let ControllerConfig::Adaptive(p) = &mut c.controller {
                    p.$($field).+ = v;
                }
            },
            integer: false,
        }
    };
}

macro_rules! estimate {
    ($name:literal, $field:ident) => {
        Knob {
            name: $name,
            set: |c, v| {
                // The PID has no estimates; its config keeps the paper's zeros.
                if let ControllerConfig::Adaptive(_) = c.controller {
                    c.initial_estimates.$field = v;
                }
            },
            integer: false,
        }
    };
}

macro_rules! pid {
    ($name:literal, $field:ident) => {
        Knob {
            name: $name,
            set: |c, v| {
                if let ControllerConfig::Pid(p) = &mut c.controller {
                    p.$field = v;
                }
            },
            integer: false,
        }
    };
}

/// Every name `--param` accepts, in the order of SPEC §4's table.
const KNOBS: &[Knob] = &[
    plant!("m", mass),
    plant!("sigma0", sigma0),
    plant!("sigma1", sigma1),
    plant!("sigma2", sigma2),
    plant!("fc", coulomb),
    plant!("fs", stiction),
    plant!("vs", stribeck_velocity),
    plant!("kappa", kappa),
    plant!("d_amp", disturbance_amplitude),
    plant!("d_omega", disturbance_omega),
    initial!("x0", position),
    initial!("v0", velocity),
    initial!("z0", bristle_deflection),
    adaptive!("k", k),
    adaptive!("k_sigma", k_sigma),
    adaptive!("k_m", k_m),
    adaptive!("k_phi", k_phi),
    adaptive!("sigma_sigma", sigma_sigma),
    adaptive!("sigma_m", sigma_m),
    adaptive!("sigma_phi", sigma_phi),
    adaptive!("gamma", gamma),
    adaptive!("sigma_w", sigma_w),
    Knob {
        name: "rbf_nodes",
        set: |c, v| {
            if let ControllerConfig::Adaptive(p) = &mut c.controller {
                // Whole and non-negative by the `integer` check; the range is the lattice's own rule.
                p.lattice.nodes_per_axis = v as usize;
            }
        },
        integer: true,
    },
    adaptive!("rbf_x_span", lattice.x_span),
    adaptive!("rbf_v_span", lattice.v_span),
    adaptive!("rbf_width", lattice.width),
    adaptive!("boundary_layer", boundary_layer),
    estimate!("sigma_hat0", sigma_hat),
    estimate!("m_hat0", m_hat),
    estimate!("phi_hat0", phi_hat),
    estimate!("W0", weight),
    pid!("kp", kp),
    pid!("ki", ki),
    pid!("kd", kd),
    Knob {
        name: "u_max",
        set: |c, v| match &mut c.controller {
            ControllerConfig::Adaptive(p) => p.u_max = v,
            ControllerConfig::Pid(p) => p.u_max = v,
        },
        integer: false,
    },
    Knob {
        name: "ref_amplitude",
        set: |c, v| {
            if let Reference::Sine { amplitude, .. } = &mut c.reference {
                *amplitude = v;
            }
        },
        integer: false,
    },
    Knob {
        name: "ref_omega",
        set: |c, v| {
            if let Reference::Sine { omega, .. } = &mut c.reference {
                *omega = v;
            }
        },
        integer: false,
    },
];

/// Names that exist on the FMUs but are set another way here.
const ELSEWHERE: &[(&str, &str)] = &[("lambda", "--lambda")];

/// Names that exist on the FMUs but that `reproduce`'s experiment cannot honour, and why.
const UNSUPPORTED: &[(&str, &str)] = &[(
    "external_reference",
    "reproduce drives the controllers' internal reference A·sin(ω·t); the master feeds no \
     xd, vd, ad inputs",
)];

/// Why a `--param` argument was refused.
#[derive(Debug, Clone, PartialEq)]
pub enum OverrideError {
    /// Not of the form `NAME=VALUE`.
    Syntax(String),
    /// Not a name the native loop knows (the FMU loop resolves names in the FMUs instead).
    UnknownName(String),
    /// A name that has its own option.
    UseOption {
        name: String,
        option: &'static str,
    },
    /// A parameter the experiment cannot honour.
    Unsupported {
        name: String,
        reason: &'static str,
    },
    NotANumber {
        name: String,
        text: String,
    },
    NotWhole {
        name: String,
        value: f64,
    },
}

impl fmt::Display for OverrideError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Syntax(arg) => write!(f, "`--param {arg}`: expected NAME=VALUE"),
            Self::UnknownName(name) => {
                write!(
                    f,
                    "unknown parameter `{name}` for the native loop; known: {}",
                    known_names()
                )
            }
            Self::UseOption { name, option } => {
                write!(
                    f,
                    "parameter `{name}` is set with `{option}`, not `--param`"
                )
            }
            Self::Unsupported { name, reason } => {
                write!(f, "parameter `{name}` cannot be set: {reason}")
            }
            Self::NotANumber { name, text } => {
                write!(f, "parameter `{name}`: `{text}` is not a number")
            }
            Self::NotWhole { name, value } => {
                write!(f, "parameter `{name}` = {value} must be a whole number")
            }
        }
    }
}

impl std::error::Error for OverrideError {}

/// The names the native loop accepts, comma-separated.
pub fn known_names() -> String {
    KNOBS.iter().map(|k| k.name).collect::<Vec<_>>().join(", ")
}

/// Whether `--param` accepts `name` at all (`lambda` and `external_reference` it refuses).
pub fn settable(name: &str) -> bool {
    refusal(name).is_none()
}

/// Why `--param` refuses `name`, if it does.
fn refusal(name: &str) -> Option<OverrideError> {
    let name = name.to_owned();
    if let Some(&(_, option)) = ELSEWHERE.iter().find(|(n, _)| *n == name) {
        return Some(OverrideError::UseOption { name, option });
    }
    UNSUPPORTED
        .iter()
        .find(|(n, _)| *n == name)
        .map(|&(_, reason)| OverrideError::Unsupported { name, reason })
}

/// A parsed `NAME=VALUE`; the name is resolved by the loop it is applied to.
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    pub name: String,
    pub value: f64,
}

impl Override {
    /// Parses one `--param` argument.
    pub fn parse(arg: &str) -> Result<Self, OverrideError> {
        let (name, text) = arg
            .split_once('=')
            .ok_or_else(|| OverrideError::Syntax(arg.to_owned()))?;
        let (name, text) = (name.trim(), text.trim());
        if name.is_empty() {
            return Err(OverrideError::Syntax(arg.to_owned()));
        }
        if let Some(refused) = refusal(name) {
            return Err(refused);
        }
        let value: f64 = text.parse().map_err(|_| OverrideError::NotANumber {
            name: name.to_owned(),
            text: text.to_owned(),
        })?;
        Ok(Self {
            name: name.to_owned(),
            value,
        })
    }

    /// Writes the value into the native loop's `config` (range rules are checked when the
    /// loop starts).
    pub fn apply(&self, config: &mut LoopConfig) -> Result<(), OverrideError> {
        let knob = KNOBS
            .iter()
            .find(|k| k.name == self.name)
            .ok_or_else(|| OverrideError::UnknownName(self.name.clone()))?;
        if knob.integer && !(self.value >= 0.0 && self.value.fract() == 0.0) {
            return Err(OverrideError::NotWhole {
                name: self.name.clone(),
                value: self.value,
            });
        }
        (knob.set)(config, self.value);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hdd_servo_fmu::adaptive::AdaptiveParams;
    use hdd_servo_fmu::fmi::model::{Causality, Model};
    use hdd_servo_fmu::models::{adaptive::AdaptiveFmu, pid::PidFmu, plant::PlantFmu};
    use hdd_servo_fmu::pid::PidParams;
    use std::collections::BTreeSet;

    fn adaptive() -> LoopConfig {
        LoopConfig::paper(ControllerConfig::Adaptive(AdaptiveParams::default()))
    }

    #[test]
    fn names_are_unique() {
        let mut names: Vec<_> = KNOBS.iter().map(|k| k.name).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), KNOBS.len());
    }

    /// The parameter names of model `M`'s variable table.
    fn parameters_of<M: Model>() -> impl Iterator<Item = &'static str> {
        M::variables()
            .iter()
            .filter(|v| v.causality == Causality::Parameter)
            .map(|v| v.name)
    }

    #[test]
    fn the_lists_account_for_exactly_the_parameters_of_the_three_fmus() {
        let fmus: BTreeSet<&str> = parameters_of::<PlantFmu>()
            .chain(parameters_of::<AdaptiveFmu>())
            .chain(parameters_of::<PidFmu>())
            .collect();
        let listed: BTreeSet<&str> = KNOBS
            .iter()
            .map(|k| k.name)
            .chain(ELSEWHERE.iter().chain(UNSUPPORTED).map(|&(name, _)| name))
            .collect();
        let unknown: Vec<_> = fmus.difference(&listed).collect();
        assert!(
            unknown.is_empty(),
            "FMU parameters the native loop does not know: {unknown:?}; add a Knob to KNOBS, \
             or list them in ELSEWHERE or UNSUPPORTED"
        );
        let stale: Vec<_> = listed.difference(&fmus).collect();
        assert!(
            stale.is_empty(),
            "listed here but a parameter of no FMU: {stale:?}"
        );
        let mut names: Vec<_> = KNOBS.iter().map(|k| k.name).collect();
        names.extend(ELSEWHERE.iter().chain(UNSUPPORTED).map(|&(name, _)| name));
        assert_eq!(
            names.len(),
            listed.len(),
            "a name is listed twice: {names:?}"
        );
    }

    #[test]
    fn a_pid_gain_reaches_the_pid_and_leaves_an_adaptive_run_alone() {
        let kp = Override::parse("kp=50").unwrap();
        let mut pid = LoopConfig::paper(ControllerConfig::Pid(PidParams::default()));
        kp.apply(&mut pid).unwrap();
        assert!(matches!(pid.controller, ControllerConfig::Pid(p) if p.kp == 50.0));
        let mut config = adaptive();
        kp.apply(&mut config).unwrap();
        assert_eq!(config, adaptive());
    }

    #[test]
    fn plant_and_lattice_parameters_are_written_where_they_belong() {
        let mut config = adaptive();
        for arg in ["sigma2=0.5", " rbf_nodes = 7 ", "ref_omega=2"] {
            Override::parse(arg).unwrap().apply(&mut config).unwrap();
        }
        assert_eq!(config.plant.sigma2, 0.5);
        let ControllerConfig::Adaptive(p) = config.controller else {
            panic!("controller changed kind");
        };
        assert_eq!(p.lattice.nodes_per_axis, 7);
        assert!(matches!(config.reference, Reference::Sine { omega, .. } if omega == 2.0));
    }

    #[test]
    fn bad_arguments_are_refused_with_the_reason() {
        let mut config = adaptive();
        let unknown = Override::parse("kq=1").unwrap().apply(&mut config);
        assert_eq!(unknown, Err(OverrideError::UnknownName("kq".into())));
        let text = unknown.unwrap_err().to_string();
        assert!(text.contains("`kq`") && text.contains("kp") && text.contains("sigma0"));
        for syntax in ["kp", "=3"] {
            assert!(matches!(
                Override::parse(syntax),
                Err(OverrideError::Syntax(_))
            ));
        }
        assert!(matches!(
            Override::parse("kp=fast"),
            Err(OverrideError::NotANumber { .. })
        ));
        assert!(matches!(
            Override::parse("rbf_nodes=2.5").unwrap().apply(&mut config),
            Err(OverrideError::NotWhole { .. })
        ));
        assert_eq!(config, adaptive(), "a refused value changes nothing");
        let lambda = Override::parse("lambda=3").unwrap_err();
        assert!(matches!(lambda, OverrideError::UseOption { .. }));
        assert!(lambda.to_string().contains("--lambda"), "{lambda}");
        let external = Override::parse("external_reference=1").unwrap_err();
        assert!(matches!(external, OverrideError::Unsupported { .. }));
        let text = external.to_string();
        assert!(
            text.contains("`external_reference`") && text.contains("internal reference"),
            "{text}"
        );
        assert!(!settable("lambda") && !settable("external_reference") && settable("kp"));
    }

    #[test]
    fn initial_estimates_reach_the_adaptive_run_and_leave_a_pid_run_alone() {
        let mut config = adaptive();
        for arg in ["sigma_hat0=0.5", "m_hat0=2", "phi_hat0=0.25", "W0=0.1"] {
            Override::parse(arg).unwrap().apply(&mut config).unwrap();
        }
        let e = config.initial_estimates;
        assert_eq!(
            [e.sigma_hat, e.m_hat, e.phi_hat, e.weight],
            [0.5, 2.0, 0.25, 0.1]
        );
        let paper = LoopConfig::paper(ControllerConfig::Pid(PidParams::default()));
        let mut pid = paper;
        Override::parse("W0=0.1").unwrap().apply(&mut pid).unwrap();
        assert_eq!(pid, paper);
    }
}

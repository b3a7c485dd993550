//! Parameter validation shared by the plant and the controllers.

use std::fmt;

/// The rule a parameter value broke.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rule {
    /// Must be a finite number.
    Finite,
    /// Must be strictly greater than zero.
    Positive,
    /// Must be zero or greater.
    NonNegative,
    /// Must not exceed the named other parameter.
    AtMost(&'static str),
    /// Must lie in the closed range.
    Within(f64, f64),
    /// Must be zero or of a magnitude within [`MAGNITUDE_MIN`, `MAGNITUDE_MAX`].
    Magnitude,
}

/// The smallest non-zero magnitude a parameter may have: its reciprocal, and its products
/// with a few others, stay far from overflow (a denormal's reciprocal is infinite).
pub const MAGNITUDE_MIN: f64 = 1e-50;
/// The largest magnitude a parameter may have: a product of six such values is finite.
pub const MAGNITUDE_MAX: f64 = 1e50;

/// The magnitude rule as the variables' descriptions state it.
pub const MAGNITUDE_RULE: &str = "zero or of a magnitude within [1e-50, 1e50]";

/// A parameter value that the model cannot run with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParameterError {
    pub name: &'static str,
    pub value: f64,
    pub rule: Rule,
}

impl fmt::Display for ParameterError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let Self { name, value, rule } = self;
        match rule {
            Rule::Finite => write!(f, "parameter `{name}` = {value} must be finite"),
            Rule::Positive => write!(f, "parameter `{name}` = {value} must be > 0"),
            Rule::NonNegative => write!(f, "parameter `{name}` = {value} must be >= 0"),
            Rule::AtMost(other) => write!(f, "parameter `{name}` = {value} must be <= `{other}`"),
            Rule::Within(lo, hi) => {
                write!(f, "parameter `{name}` = {value} must lie in [{lo}, {hi}]")
            }
            Rule::Magnitude => write!(
                f,
                "parameter `{name}` = {value:e} must be {MAGNITUDE_RULE} (beyond it the \
                 model's arithmetic overflows)"
            ),
        }
    }
}

impl std::error::Error for ParameterError {}

/// Checks one value against one rule (finiteness is always checked first).
pub fn check(name: &'static str, value: f64, rule: Rule) -> Result<(), ParameterError> {
    let err = |rule| Err(ParameterError { name, value, rule });
    if !value.is_finite() {
        return err(Rule::Finite);
    }
    let ok = match rule {
        Rule::Finite | Rule::AtMost(_) => true,
        Rule::Positive => value > 0.0,
        Rule::NonNegative => value >= 0.0,
        Rule::Within(lo, hi) => (lo..=hi).contains(&value),
        Rule::Magnitude => value == 0.0 || (MAGNITUDE_MIN..=MAGNITUDE_MAX).contains(&value.abs()),
    };
    if ok {
        Ok(())
    } else {
        err(rule)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_is_reported_as_not_finite_whatever_the_rule() {
        let e = check("m", f64::NAN, Rule::Positive).unwrap_err();
        assert_eq!(e.rule, Rule::Finite);
        assert!(e.to_string().contains("`m`"));
    }

    #[test]
    fn rules_accept_and_reject_at_their_edges() {
        assert!(check("a", 0.0, Rule::NonNegative).is_ok());
        assert!(check("a", 0.0, Rule::Positive).is_err());
        assert!(check("a", -1e-300, Rule::NonNegative).is_err());
        assert!(check("a", 2.0, Rule::Within(1.0, 2.0)).is_ok());
        assert!(check("a", 2.0000001, Rule::Within(1.0, 2.0)).is_err());
        for ok in [0.0, -0.0, 1e-50, -1e-50, 1e50, -1e50, 1.0] {
            assert!(check("a", ok, Rule::Magnitude).is_ok(), "{ok}");
        }
        for bad in [1e-320, -1e-51, 1.1e50, -1e300, f64::MIN_POSITIVE] {
            let e = check("a", bad, Rule::Magnitude).unwrap_err();
            assert_eq!(e.rule, Rule::Magnitude, "{bad}");
            assert!(e.to_string().contains("[1e-50, 1e50]"), "{e}");
        }
    }
}

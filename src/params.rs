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
}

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
    }
}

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
    /// Must be a whole number (one or more) of the given period, to a relative 1e-9.
    WholePeriods(f64),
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
            Rule::WholePeriods(period) => write!(
                f,
                "parameter `{name}` = {value} must be a whole number of sampling periods of {period} s"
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
        Rule::WholePeriods(period) => whole_periods(value, period).is_some(),
    };
    if ok {
        Ok(())
    } else {
        err(rule)
    }
}

/// How many `period`s `span` is, if it is a whole number of them (at least one) to within a
/// relative 1e-9 (the rounding of `k·period` summed by an importer).
pub fn whole_periods(span: f64, period: f64) -> Option<u64> {
    let count = (span / period).round();
    let close = (count * period - span).abs() <= 1e-9 * span;
    (count >= 1.0 && count < u64::MAX as f64 && close).then_some(count as u64)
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

    #[test]
    fn whole_periods_counts_spans_of_one_or_more_periods_and_nothing_else() {
        assert_eq!(whole_periods(1e-4, 1e-4), Some(1));
        assert_eq!(whole_periods(1e-3, 1e-4), Some(10));
        // 0.1 + 0.2 ≠ 0.3 in binary: a summed span is still whole.
        assert_eq!(whole_periods(0.1 + 0.2, 0.1), Some(3));
        assert_eq!(whole_periods(1.5e-4, 1e-4), None);
        assert_eq!(whole_periods(0.4e-4, 1e-4), None);
        assert_eq!(whole_periods(1e-3 * (1.0 + 1e-6), 1e-4), None);
        let e = check("h", 2.5e-4, Rule::WholePeriods(1e-4)).unwrap_err();
        assert!(
            e.to_string()
                .contains("whole number of sampling periods of 0.0001 s"),
            "{e}"
        );
    }
}

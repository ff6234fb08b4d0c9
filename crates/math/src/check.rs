//! The numeric field checks of every rumbo crate, spelt once: finite, positive,
//! non-negative, bounded, "0 means the default, otherwise positive".
//!
//! Each check takes the field's name (as the caller's contract spells it, e.g.
//! `params.mass`) and the value, and returns the value or an [`Invalid`] that carries the
//! field, the value and the [`Rule`] it broke. `Invalid` has one wording
//! ([`Invalid::message`]: `-1 must be finite and > 0`, `NaN is not finite`); each crate's
//! error type converts from it, so one rule reads the same in every service.
//!
//! The module depends on nothing but [`Real`], so domain crates that must build without
//! the transport (the pilot's laws, the curve library) use it as the services do.

use std::fmt;

use crate::Real;

/// A rule a number must satisfy. Every rule implies finite, except
/// [`Rule::PositiveOrUnlimited`], which also accepts +∞.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rule {
    /// Not NaN and not ±∞.
    Finite,
    /// Finite and > 0.
    Positive,
    /// Finite and ≥ 0.
    NonNegative,
    /// > 0, or +∞ for "no limit" (a cap such as a force limit).
    PositiveOrUnlimited,
    /// Finite and ≥ `min` (in `unit`).
    AtLeast {
        /// The smallest accepted value.
        min: Real,
        /// The unit of the bound (`"s"`, `"m"`; `""` when dimensionless).
        unit: &'static str,
    },
    /// Finite, > 0 and ≤ `max`: the interval (0, max].
    PositiveAtMost {
        /// The largest accepted value.
        max: Real,
        /// The unit of the bound (`""` when dimensionless).
        unit: &'static str,
    },
    /// Finite, ≥ 0 and ≤ `max`: the interval [0, max].
    NonNegativeAtMost {
        /// The largest accepted value.
        max: Real,
        /// The unit of the bound (`""` when dimensionless).
        unit: &'static str,
    },
    /// Finite, ≥ `min` and < `max`: the interval [min, max).
    HalfOpen {
        /// The smallest accepted value.
        min: Real,
        /// The bound every accepted value stays below.
        max: Real,
        /// The unit of the bounds (`""` when dimensionless).
        unit: &'static str,
    },
}

/// ` unit`, or nothing for a dimensionless bound.
struct Unit(&'static str);

impl fmt::Display for Unit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.0.is_empty() {
            Ok(())
        } else {
            write!(f, " {}", self.0)
        }
    }
}

impl Rule {
    /// Whether `value` satisfies the rule.
    pub fn admits(&self, value: Real) -> bool {
        match *self {
            Rule::Finite => value.is_finite(),
            Rule::Positive => value.is_finite() && value > 0.0,
            Rule::NonNegative => value.is_finite() && value >= 0.0,
            Rule::PositiveOrUnlimited => value > 0.0,
            Rule::AtLeast { min, .. } => value.is_finite() && value >= min,
            Rule::PositiveAtMost { max, .. } => value.is_finite() && value > 0.0 && value <= max,
            Rule::NonNegativeAtMost { max, .. } => {
                value.is_finite() && value >= 0.0 && value <= max
            }
            Rule::HalfOpen { min, max, .. } => value.is_finite() && value >= min && value < max,
        }
    }

    /// The requirement without its bounds, for error types that hold a `&'static str`
    /// (`finite and > 0`; `finite, > 0 and at most its maximum`). [`Rule`]'s `Display`
    /// gives the bounds.
    pub fn summary(&self) -> &'static str {
        match self {
            Rule::Finite => "finite",
            Rule::Positive => "finite and > 0",
            Rule::NonNegative => "finite and >= 0",
            Rule::PositiveOrUnlimited => "> 0 (+inf for no limit)",
            Rule::AtLeast { .. } => "finite and at least its minimum",
            Rule::PositiveAtMost { .. } => "finite, > 0 and at most its maximum",
            Rule::NonNegativeAtMost { .. } => "finite, >= 0 and at most its maximum",
            Rule::HalfOpen { .. } => "finite and within its range",
        }
    }
}

/// The requirement with its bounds: `finite and > 0`, `finite, > 0 and at most 10 s`.
impl fmt::Display for Rule {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Rule::Finite | Rule::Positive | Rule::NonNegative | Rule::PositiveOrUnlimited => {
                f.write_str(self.summary())
            }
            Rule::AtLeast { min, unit } => write!(f, "finite and at least {min}{}", Unit(unit)),
            Rule::PositiveAtMost { max, unit } => {
                write!(f, "finite, > 0 and at most {max}{}", Unit(unit))
            }
            Rule::NonNegativeAtMost { max, unit } => {
                write!(f, "finite, >= 0 and at most {max}{}", Unit(unit))
            }
            Rule::HalfOpen { min, max, unit } => {
                write!(f, "finite, at least {min} and below {max}{}", Unit(unit))
            }
        }
    }
}

/// A value that broke a [`Rule`]. Displays as `field: message`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Invalid<'a> {
    /// The field's name, as the caller's contract spells it (e.g. `params.mass`).
    pub field: &'a str,
    /// The offending value.
    pub value: Real,
    /// The rule it broke.
    pub rule: Rule,
    /// Whether 0 was accepted as well, standing for a default (the `*_or` checks).
    pub zero_is_default: bool,
}

impl Invalid<'_> {
    /// What is wrong, without the field: `NaN is not finite`, `-1 must be finite and > 0`,
    /// `-1 must be finite and > 0 (or 0 for the default)`.
    pub fn message(&self) -> String {
        let Self {
            value,
            rule,
            zero_is_default,
            ..
        } = *self;
        match rule {
            Rule::Finite => format!("{value} is not finite"),
            _ if zero_is_default => format!("{value} must be {rule} (or 0 for the default)"),
            _ => format!("{value} must be {rule}"),
        }
    }
}

impl fmt::Display for Invalid<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.field, self.message())
    }
}

impl std::error::Error for Invalid<'_> {}

/// `value` if it satisfies `rule`, otherwise the [`Invalid`] naming `field`.
pub fn rule(field: &str, value: Real, rule: Rule) -> Result<Real, Invalid<'_>> {
    if rule.admits(value) {
        Ok(value)
    } else {
        Err(Invalid {
            field,
            value,
            rule,
            zero_is_default: false,
        })
    }
}

/// `value` if it is finite ([`Rule::Finite`]).
pub fn finite(field: &str, value: Real) -> Result<Real, Invalid<'_>> {
    rule(field, value, Rule::Finite)
}

/// `value` if it is finite and > 0 ([`Rule::Positive`]).
pub fn positive(field: &str, value: Real) -> Result<Real, Invalid<'_>> {
    rule(field, value, Rule::Positive)
}

/// `value` if it is finite and ≥ 0 ([`Rule::NonNegative`]).
pub fn non_negative(field: &str, value: Real) -> Result<Real, Invalid<'_>> {
    rule(field, value, Rule::NonNegative)
}

/// `value` if it is > 0 or +∞ ([`Rule::PositiveOrUnlimited`]): a cap where +∞ means none.
pub fn positive_or_unlimited(field: &str, value: Real) -> Result<Real, Invalid<'_>> {
    rule(field, value, Rule::PositiveOrUnlimited)
}

/// `value` if it is finite and ≥ `min` ([`Rule::AtLeast`]); `unit` is the bound's.
pub fn at_least<'a>(
    field: &'a str,
    value: Real,
    min: Real,
    unit: &'static str,
) -> Result<Real, Invalid<'a>> {
    rule(field, value, Rule::AtLeast { min, unit })
}

/// `value` if it is in (0, `max`] ([`Rule::PositiveAtMost`]); `unit` is the bound's.
pub fn positive_at_most<'a>(
    field: &'a str,
    value: Real,
    max: Real,
    unit: &'static str,
) -> Result<Real, Invalid<'a>> {
    rule(field, value, Rule::PositiveAtMost { max, unit })
}

/// `value` if it is in [0, `max`] ([`Rule::NonNegativeAtMost`]); `unit` is the bound's.
pub fn non_negative_at_most<'a>(
    field: &'a str,
    value: Real,
    max: Real,
    unit: &'static str,
) -> Result<Real, Invalid<'a>> {
    rule(field, value, Rule::NonNegativeAtMost { max, unit })
}

/// `value` if it is in [`min`, `max`) ([`Rule::HalfOpen`]); `unit` is the bounds'.
pub fn half_open<'a>(
    field: &'a str,
    value: Real,
    min: Real,
    max: Real,
    unit: &'static str,
) -> Result<Real, Invalid<'a>> {
    rule(field, value, Rule::HalfOpen { min, max, unit })
}

/// "0 means unset": `None` for 0 (either sign), otherwise `check(value)` as `Some`. An
/// error says that 0 is accepted too ([`Invalid::zero_is_default`]).
pub fn unless_zero<'a>(
    value: Real,
    check: impl FnOnce(Real) -> Result<Real, Invalid<'a>>,
) -> Result<Option<Real>, Invalid<'a>> {
    if value == 0.0 {
        return Ok(None);
    }
    check(value).map(Some).map_err(|e| Invalid {
        zero_is_default: true,
        ..e
    })
}

/// "0 means the default, otherwise positive": `default` for 0, otherwise `value` if it is
/// finite and > 0.
pub fn positive_or(field: &str, value: Real, default: Real) -> Result<Real, Invalid<'_>> {
    Ok(unless_zero(value, |v| positive(field, v))?.unwrap_or(default))
}

/// "0 means the default, otherwise in (0, `max`]": `default` for 0, otherwise `value` if
/// it is finite, > 0 and ≤ `max`.
pub fn positive_at_most_or<'a>(
    field: &'a str,
    value: Real,
    default: Real,
    max: Real,
    unit: &'static str,
) -> Result<Real, Invalid<'a>> {
    Ok(unless_zero(value, |v| positive_at_most(field, v, max, unit))?.unwrap_or(default))
}

#[cfg(test)]
mod tests {
    use super::*;

    const NAN: Real = Real::NAN;

    /// The same number, bit for bit (the checks return their input unchanged).
    fn same(a: Real, b: Real) -> bool {
        a.to_bits() == b.to_bits()
    }
    const INF: Real = Real::INFINITY;

    /// Every value of `refused` is refused with `rule`, naming the field and the value.
    fn refuses(
        check: impl Fn(Real) -> Result<Real, Invalid<'static>>,
        rule: Rule,
        refused: &[Real],
    ) {
        for &v in refused {
            let err = check(v).unwrap_err();
            assert_eq!(err.field, "f", "{v}");
            assert_eq!(err.rule, rule, "{v}");
            assert!(same(err.value, v), "{v}: {err}");
            assert!(err.message().starts_with(&v.to_string()), "{err}");
        }
    }

    fn accepts(check: impl Fn(Real) -> Result<Real, Invalid<'static>>, accepted: &[Real]) {
        for &v in accepted {
            assert!(same(check(v).unwrap(), v), "{v}");
        }
    }

    #[test]
    fn finite() {
        accepts(
            |v| super::finite("f", v),
            &[0.0, -0.0, -1e300, 1e300, Real::MIN_POSITIVE],
        );
        refuses(|v| super::finite("f", v), Rule::Finite, &[NAN, INF, -INF]);
        assert_eq!(
            super::finite("pose.x", NAN).unwrap_err().to_string(),
            "pose.x: NaN is not finite"
        );
    }

    #[test]
    fn positive() {
        accepts(
            |v| super::positive("f", v),
            &[Real::MIN_POSITIVE, 1.0, Real::MAX],
        );
        refuses(
            |v| super::positive("f", v),
            Rule::Positive,
            &[0.0, -0.0, -1.0, NAN, INF, -INF],
        );
        assert_eq!(
            super::positive("params.mass", -1.0)
                .unwrap_err()
                .to_string(),
            "params.mass: -1 must be finite and > 0"
        );
    }

    #[test]
    fn non_negative() {
        accepts(|v| super::non_negative("f", v), &[0.0, -0.0, 1e-300, 2.0]);
        refuses(
            |v| super::non_negative("f", v),
            Rule::NonNegative,
            &[-Real::MIN_POSITIVE, -1.0, NAN, INF, -INF],
        );
        assert_eq!(
            super::non_negative("f", -0.1).unwrap_err().message(),
            "-0.1 must be finite and >= 0"
        );
    }

    #[test]
    fn positive_or_unlimited() {
        accepts(
            |v| super::positive_or_unlimited("f", v),
            &[1e-300, 1.4, INF],
        );
        refuses(
            |v| super::positive_or_unlimited("f", v),
            Rule::PositiveOrUnlimited,
            &[0.0, -0.0, -1.0, NAN, -INF],
        );
    }

    #[test]
    fn at_least() {
        let rule = Rule::AtLeast {
            min: 1e-6,
            unit: "",
        };
        accepts(|v| super::at_least("f", v, 1e-6, ""), &[1e-6, 1.0, 1e300]);
        refuses(
            |v| super::at_least("f", v, 1e-6, ""),
            rule,
            &[9.9e-7, 0.0, -1.0, NAN, INF, -INF],
        );
        assert_eq!(
            super::at_least("f", 0.5, 1.0, "m").unwrap_err().message(),
            "0.5 must be finite and at least 1 m"
        );
    }

    #[test]
    fn positive_at_most() {
        let rule = Rule::PositiveAtMost {
            max: 10.0,
            unit: "s",
        };
        let check = |v| super::positive_at_most("f", v, 10.0, "s");
        accepts(check, &[Real::MIN_POSITIVE, 5.0, 10.0]);
        refuses(check, rule, &[0.0, -0.0, -1.0, 10.000001, NAN, INF, -INF]);
        assert_eq!(
            check(11.0).unwrap_err().message(),
            "11 must be finite, > 0 and at most 10 s"
        );
    }

    #[test]
    fn non_negative_at_most() {
        let rule = Rule::NonNegativeAtMost {
            max: 100.0,
            unit: "m",
        };
        let check = |v| super::non_negative_at_most("f", v, 100.0, "m");
        accepts(check, &[0.0, -0.0, 50.0, 100.0]);
        refuses(check, rule, &[-1e-300, 100.00001, NAN, INF, -INF]);
        assert_eq!(
            check(1e12).unwrap_err().message(),
            "1000000000000 must be finite, >= 0 and at most 100 m"
        );
    }

    #[test]
    fn half_open() {
        let rule = Rule::HalfOpen {
            min: 0.0,
            max: 1.0,
            unit: "",
        };
        let check = |v| super::half_open("f", v, 0.0, 1.0, "");
        accepts(check, &[0.0, 0.5, 0.999_999]);
        refuses(check, rule, &[-1e-300, 1.0, 1.5, NAN, INF, -INF]);
        assert_eq!(
            check(1.0).unwrap_err().message(),
            "1 must be finite, at least 0 and below 1"
        );
    }

    #[test]
    fn zero_means_the_default() {
        assert!(same(super::positive_or("f", 0.0, 7.0).unwrap(), 7.0));
        assert!(same(super::positive_or("f", -0.0, 7.0).unwrap(), 7.0));
        assert!(same(super::positive_or("f", 2.0, 7.0).unwrap(), 2.0));
        for v in [-1.0, NAN, INF, -INF] {
            let err = super::positive_or("f", v, 7.0).unwrap_err();
            assert_eq!(err.rule, Rule::Positive, "{v}");
            assert!(err.zero_is_default, "{v}");
        }
        assert_eq!(
            super::positive_or("f", -1.0, 7.0).unwrap_err().message(),
            "-1 must be finite and > 0 (or 0 for the default)"
        );
        let check = |v| super::positive_at_most_or("f", v, 5.0, 3600.0, "s");
        assert!(same(check(0.0).unwrap(), 5.0));
        assert!(same(check(3600.0).unwrap(), 3600.0));
        for v in [-1.0, 3600.5, NAN, INF, -INF] {
            let err = check(v).unwrap_err();
            assert_eq!(
                err.rule,
                Rule::PositiveAtMost {
                    max: 3600.0,
                    unit: "s"
                },
                "{v}"
            );
            assert!(err.zero_is_default, "{v}");
        }
        assert_eq!(unless_zero(0.0, |v| super::positive("f", v)), Ok(None));
        assert_eq!(unless_zero(3.0, |v| super::positive("f", v)), Ok(Some(3.0)));
    }

    #[test]
    fn summaries_hold_no_bounds_and_name_the_rule() {
        for rule in [
            Rule::Finite,
            Rule::Positive,
            Rule::NonNegative,
            Rule::PositiveOrUnlimited,
        ] {
            assert_eq!(rule.to_string(), rule.summary());
        }
        let bounded = Rule::PositiveAtMost {
            max: 3.0,
            unit: "s",
        };
        assert!(!bounded.summary().contains('3'));
        assert!(bounded.to_string().contains("3 s"));
    }
}

//! Minimal interval arithmetic for the certified bounds of `peaks.rs`.
//!
//! Operations use round-to-nearest, not directed rounding: enclosures are exact up to a
//! few ulps, far below the tolerances (≥ 1e-12 relative) they are used with.

use rumbo_math::Real;

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Interval {
    pub lo: Real,
    pub hi: Real,
}

impl Interval {
    pub(crate) fn new(lo: Real, hi: Real) -> Self {
        Self { lo, hi }
    }

    pub(crate) fn point(x: Real) -> Self {
        Self { lo: x, hi: x }
    }

    pub(crate) fn add(self, o: Self) -> Self {
        Self::new(self.lo + o.lo, self.hi + o.hi)
    }

    pub(crate) fn sub(self, o: Self) -> Self {
        Self::new(self.lo - o.hi, self.hi - o.lo)
    }

    pub(crate) fn mul(self, o: Self) -> Self {
        let p = [
            self.lo * o.lo,
            self.lo * o.hi,
            self.hi * o.lo,
            self.hi * o.hi,
        ];
        Self::new(
            p.iter().copied().fold(Real::INFINITY, Real::min),
            p.iter().copied().fold(Real::NEG_INFINITY, Real::max),
        )
    }

    pub(crate) fn scale(self, k: Real) -> Self {
        if k >= 0.0 {
            Self::new(self.lo * k, self.hi * k)
        } else {
            Self::new(self.hi * k, self.lo * k)
        }
    }

    /// `self / o` for an `o` of positive lower bound; `None` otherwise.
    pub(crate) fn div_pos(self, o: Self) -> Option<Self> {
        (o.lo > 0.0).then(|| self.mul(Self::new(1.0 / o.hi, 1.0 / o.lo)))
    }

    /// √ of the non-negative part.
    pub(crate) fn sqrt(self) -> Self {
        Self::new(self.lo.max(0.0).sqrt(), self.hi.max(0.0).sqrt())
    }

    /// The largest absolute value in the interval.
    pub(crate) fn mag(self) -> Real {
        self.lo.abs().max(self.hi.abs())
    }

    /// An enclosure of the polynomial `c` (ascending powers) over `x`, by Horner's rule.
    pub(crate) fn poly(c: &[Real], x: Self) -> Self {
        c.iter()
            .rev()
            .fold(Self::point(0.0), |acc, &ck| acc.mul(x).add(Self::point(ck)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polynomial_enclosure_contains_samples() {
        let c = [0.3, -2.0, 1.5, 4.0];
        let x = Interval::new(-0.4, 0.7);
        let e = Interval::poly(&c, x);
        for i in 0..=100 {
            let t = -0.4 + 1.1 * i as Real / 100.0;
            let f = crate::poly::eval(&c, t);
            assert!(e.lo <= f && f <= e.hi);
        }
    }
}

//! Small dense polynomials in ascending powers, and their real roots on an interval.

use rumbo_math::Real;

/// `Σ c[k] x^k` by Horner's rule.
pub(crate) fn eval(c: &[Real], x: Real) -> Real {
    c.iter().rev().fold(0.0, |acc, &ck| acc * x + ck)
}

/// The coefficients of the derivative.
pub(crate) fn derivative(c: &[Real]) -> Vec<Real> {
    c.iter()
        .enumerate()
        .skip(1)
        .map(|(k, &ck)| k as Real * ck)
        .collect()
}

/// The product of two polynomials.
pub(crate) fn mul(a: &[Real], b: &[Real]) -> Vec<Real> {
    if a.is_empty() || b.is_empty() {
        return Vec::new();
    }
    let mut out = vec![0.0; a.len() + b.len() - 1];
    for (i, &ai) in a.iter().enumerate() {
        for (j, &bj) in b.iter().enumerate() {
            out[i + j] += ai * bj;
        }
    }
    out
}

/// `a + sign·b`.
pub(crate) fn add(a: &[Real], b: &[Real], sign: Real) -> Vec<Real> {
    let n = a.len().max(b.len());
    (0..n)
        .map(|k| a.get(k).copied().unwrap_or(0.0) + sign * b.get(k).copied().unwrap_or(0.0))
        .collect()
}

/// −1, 0 or 1 by the sign of `x` (exactly; 0 for NaN). Unlike `signum`, 0 for ±0.
fn sign(x: Real) -> i8 {
    match x.partial_cmp(&0.0) {
        Some(std::cmp::Ordering::Greater) => 1,
        Some(std::cmp::Ordering::Less) => -1,
        _ => 0,
    }
}

/// The coefficients without trailing (highest-power) exact zeros.
fn trimmed(c: &[Real]) -> &[Real] {
    let mut n = c.len();
    while n > 0 && sign(c[n - 1]) == 0 {
        n -= 1;
    }
    &c[..n]
}

/// The points of `[lo, hi]` where the polynomial changes sign (or is exactly zero),
/// ascending. Method: the critical points (roots of the derivative, found recursively)
/// split the interval into pieces on which the polynomial is monotone; each piece whose
/// ends differ in sign holds exactly one root, found by bisection to the last bit.
/// Cost O(d³·53) for degree d. Roots of even multiplicity that only touch zero are found
/// only where the floating-point value reaches zero; they are never extrema of an
/// antiderivative, which is what callers use this for.
pub(crate) fn roots_in(c: &[Real], lo: Real, hi: Real) -> Vec<Real> {
    let c = trimmed(c);
    if c.len() <= 1 {
        return Vec::new();
    }
    if c.len() == 2 {
        let r = -c[0] / c[1];
        return if (lo..=hi).contains(&r) {
            vec![r]
        } else {
            Vec::new()
        };
    }
    let mut breaks = vec![lo];
    breaks.extend(roots_in(&derivative(c), lo, hi));
    breaks.push(hi);
    let mut roots: Vec<Real> = Vec::new();
    for w in breaks.windows(2) {
        let (mut a, mut b) = (w[0], w[1]);
        let (sa, sb) = (sign(eval(c, a)), sign(eval(c, b)));
        if sa == 0 {
            roots.push(a);
            continue;
        }
        if sb == 0 || sa == sb {
            continue;
        }
        loop {
            let m = 0.5 * (a + b);
            if m <= a || m >= b {
                break;
            }
            let sm = sign(eval(c, m));
            if sm == 0 {
                a = m;
                b = m;
                break;
            }
            if sm == sa {
                a = m;
            } else {
                b = m;
            }
        }
        roots.push(0.5 * (a + b));
    }
    if sign(eval(c, hi)) == 0 {
        roots.push(hi);
    }
    roots.dedup_by(|x, y| (*x - *y).abs() <= 0.0);
    roots
}

/// The maximum of the polynomial on `[lo, hi]` and where it is attained: the largest value
/// among the ends and the roots of the derivative. Exact up to rounding.
pub(crate) fn max_on(c: &[Real], lo: Real, hi: Real) -> (Real, Real) {
    let mut best = (lo, eval(c, lo));
    let candidates = roots_in(&derivative(c), lo, hi);
    for x in candidates.into_iter().chain(std::iter::once(hi)) {
        let f = eval(c, x);
        if f > best.1 {
            best = (x, f);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn finds_the_roots_of_a_quintic() {
        // (x − 0.1)(x − 0.2)(x − 0.5)(x − 0.9)(x + 3)
        let mut c = vec![1.0];
        for r in [0.1, 0.2, 0.5, 0.9, -3.0] {
            c = mul(&c, &[-r, 1.0]);
        }
        let roots = roots_in(&c, 0.0, 1.0);
        assert_eq!(roots.len(), 4);
        for (got, want) in roots.iter().zip([0.1, 0.2, 0.5, 0.9]) {
            assert_relative_eq!(*got, want, epsilon = 1e-12);
        }
    }

    #[test]
    fn maximum_of_a_quartic() {
        // −(x − 0.3)² (x − 2)² + 1 has maxima 1 at 0.3 and 2 and a dip between.
        let q = mul(&[-0.3, 1.0], &[-2.0, 1.0]);
        let c = add(&[1.0], &mul(&q, &q), -1.0);
        let (x, f) = max_on(&c, 0.0, 1.0);
        assert_relative_eq!(x, 0.3, epsilon = 1e-7);
        assert_relative_eq!(f, 1.0, epsilon = 1e-14);
    }
}

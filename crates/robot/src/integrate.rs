//! Dormand–Prince 5(4) with adaptive steps, error control and dense output — the method of
//! MATLAB's `ode45`, which the thesis used for its simulations (chapters 3-4).
//!
//! On stack arrays `[Real; N]`, carrying the step size across calls and landing exactly on the
//! requested end time, so piecewise-constant inputs switch exactly at their boundaries. The
//! controller and dense output of Hairer, Nørsett & Wanner's DOPRI5; six evaluations per
//! accepted step. Why not `ode_solvers`, and the error norm: docs/robot.md, "The integrator".

use rumbo_math::Real;
use thiserror::Error;

/// Error tolerances of the step-size control: a step is accepted when the root mean
/// square of e_i / (atol + rtol·max(|y_i|, |y_new_i|)) is at most 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerances {
    /// Relative tolerance.
    pub rtol: Real,
    /// Absolute tolerance (in the states' units).
    pub atol: Real,
}

impl Tolerances {
    /// Tolerances `rtol` (relative) and `atol` (absolute).
    pub const fn new(rtol: Real, atol: Real) -> Self {
        Self { rtol, atol }
    }
}

impl Default for Tolerances {
    /// rtol 1e-8, atol 1e-10: far tighter than `ode45`'s defaults (1e-3, 1e-6), still
    /// cheap for this model.
    fn default() -> Self {
        Self::new(1e-8, 1e-10)
    }
}

/// Why an integration stopped early.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum IntegrateError {
    #[error("step size underflow at t = {t} (h = {h}): the problem is stiff or singular")]
    /// The step size became too small to advance (a stiff or singular problem).
    StepSizeUnderflow {
        /// Where (s).
        t: Real,
        /// The step size (s).
        h: Real,
    },
    /// The call needed more steps than allowed.
    #[error("more than {max_steps} steps between t = {t0} and t = {t_end}")]
    TooManySteps {
        /// The most steps allowed.
        max_steps: usize,
        /// Start of the span (s).
        t0: Real,
        /// End of the span (s).
        t_end: Real,
    },
    #[error("the derivative is not finite at t = {t}")]
    /// The right-hand side returned NaN or an infinity.
    NotFinite {
        /// Where (s).
        t: Real,
    },
    #[error("invalid span: t0 = {t0}, t_end = {t_end} (need finite t_end >= t0)")]
    /// The span is not finite or runs backwards.
    InvalidSpan {
        /// Start (s).
        t0: Real,
        /// End (s).
        t_end: Real,
    },
}

/// Counters of one or more integrations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Stats {
    /// Steps accepted.
    pub accepted: usize,
    /// Steps rejected by the error control.
    pub rejected: usize,
    /// Evaluations of the right-hand side.
    pub evaluations: usize,
}

// Dormand–Prince 5(4) tableau.
const C2: Real = 1.0 / 5.0;
const C3: Real = 3.0 / 10.0;
const C4: Real = 4.0 / 5.0;
const C5: Real = 8.0 / 9.0;
const A21: Real = 1.0 / 5.0;
const A31: Real = 3.0 / 40.0;
const A32: Real = 9.0 / 40.0;
const A41: Real = 44.0 / 45.0;
const A42: Real = -56.0 / 15.0;
const A43: Real = 32.0 / 9.0;
const A51: Real = 19372.0 / 6561.0;
const A52: Real = -25360.0 / 2187.0;
const A53: Real = 64448.0 / 6561.0;
const A54: Real = -212.0 / 729.0;
const A61: Real = 9017.0 / 3168.0;
const A62: Real = -355.0 / 33.0;
const A63: Real = 46732.0 / 5247.0;
const A64: Real = 49.0 / 176.0;
const A65: Real = -5103.0 / 18656.0;
// 5th-order weights (also row 7 of A: first same as last).
const B1: Real = 35.0 / 384.0;
const B3: Real = 500.0 / 1113.0;
const B4: Real = 125.0 / 192.0;
const B5: Real = -2187.0 / 6784.0;
const B6: Real = 11.0 / 84.0;
// Error weights: 5th-order minus 4th-order weights.
const E1: Real = 71.0 / 57600.0;
const E3: Real = -71.0 / 16695.0;
const E4: Real = 71.0 / 1920.0;
const E5: Real = -17253.0 / 339200.0;
const E6: Real = 22.0 / 525.0;
const E7: Real = -1.0 / 40.0;
// Dense output (Shampine), as in DOPRI5's CONTD5.
const D1: Real = -12715105075.0 / 11282082432.0;
const D3: Real = 87487479700.0 / 32700410799.0;
const D4: Real = -10690763975.0 / 1880347072.0;
const D5: Real = 701980252875.0 / 199316789632.0;
const D6: Real = -1453857185.0 / 822651844.0;
const D7: Real = 69997945.0 / 29380423.0;

// Step-size controller of DOPRI5 (PI control with beta = 0.04).
const SAFE: Real = 0.9;
const FAC_MIN: Real = 0.2;
const FAC_MAX: Real = 10.0;
const BETA: Real = 0.04;
const EXPO1: Real = 0.2 - BETA * 0.75;

/// One accepted step with its dense output: `eval(t)` for t in [t0, t1] is the 4th-order
/// continuous extension of DOPRI5; at t1 it returns the step's end state.
pub struct DenseStep<const N: usize> {
    /// Start of the step (s).
    pub t0: Real,
    /// End of the step (s).
    pub t1: Real,
    /// The state at `t1`.
    pub y1: [Real; N],
    h: Real,
    rcont: [[Real; N]; 5],
}

impl<const N: usize> DenseStep<N> {
    /// The interpolated state at `t` (clamped to [t0, t1]).
    pub fn eval(&self, t: Real) -> [Real; N] {
        if t >= self.t1 {
            return self.y1;
        }
        let theta = ((t - self.t0) / self.h).max(0.0);
        let theta1 = 1.0 - theta;
        let r = &self.rcont;
        let mut y = [0.0; N];
        for i in 0..N {
            y[i] = r[0][i]
                + theta * (r[1][i] + theta1 * (r[2][i] + theta * (r[3][i] + theta1 * r[4][i])));
        }
        y
    }
}

/// A Dormand–Prince 5(4) integrator for `N` states that remembers its step size between
/// calls. Deterministic: the same calls give bit-identical results.
#[derive(Debug, Clone)]
pub struct Dopri5<const N: usize> {
    /// The error tolerances of the step-size control.
    pub tol: Tolerances,
    /// Upper bound on the step size, s (+∞ by default: only the span bounds it).
    pub h_max: Real,
    /// Most steps (accepted or rejected) one call may take.
    pub max_steps: usize,
    h_next: Option<Real>,
    fac_old: Real,
    stats: Stats,
}

impl<const N: usize> Dopri5<N> {
    /// An integrator with tolerances `tol`, no step-size bound and no step taken yet.
    pub fn new(tol: Tolerances) -> Self {
        Self {
            tol,
            h_max: Real::INFINITY,
            max_steps: 1_000_000,
            h_next: None,
            fac_old: 1e-4,
            stats: Stats::default(),
        }
    }

    /// Counters over every call since creation (or the last [`Dopri5::reset`]).
    pub fn stats(&self) -> Stats {
        self.stats
    }

    /// Forgets the step size (the next call starts with the initial-step heuristic) and
    /// the counters.
    pub fn reset(&mut self) {
        self.h_next = None;
        self.fac_old = 1e-4;
        self.stats = Stats::default();
    }

    fn err_norm(&self, y: &[Real; N], y1: &[Real; N], e: &[Real; N]) -> Real {
        let mut s = 0.0;
        for i in 0..N {
            let sk = self.tol.atol + self.tol.rtol * y[i].abs().max(y1[i].abs());
            let q = e[i] / sk;
            s += q * q;
        }
        (s / N as Real).sqrt()
    }

    /// Initial step of Hairer's DOPRI5 (HINIT), bounded by `span`.
    fn initial_step<F>(
        &mut self,
        f: &mut F,
        t: Real,
        y: &[Real; N],
        k1: &[Real; N],
        span: Real,
    ) -> Real
    where
        F: FnMut(Real, &[Real; N], &mut [Real; N]),
    {
        let mut dnf = 0.0;
        let mut dny = 0.0;
        for i in 0..N {
            let sk = self.tol.atol + self.tol.rtol * y[i].abs();
            dnf += (k1[i] / sk).powi(2);
            dny += (y[i] / sk).powi(2);
        }
        let mut h = if dnf <= 1e-10 || dny <= 1e-10 {
            1e-6
        } else {
            0.01 * (dny / dnf).sqrt()
        };
        h = h.min(self.h_max).min(span);
        let mut y1 = [0.0; N];
        for i in 0..N {
            y1[i] = y[i] + h * k1[i];
        }
        let mut k2 = [0.0; N];
        f(t + h, &y1, &mut k2);
        self.stats.evaluations += 1;
        let mut der2 = 0.0;
        for i in 0..N {
            let sk = self.tol.atol + self.tol.rtol * y[i].abs();
            der2 += ((k2[i] - k1[i]) / sk).powi(2);
        }
        let der2 = der2.sqrt() / h;
        let der12 = der2.max(dnf.sqrt());
        let h1 = if der12 <= 1e-15 {
            (h * 1e-3).max(1e-6)
        } else {
            (0.01 / der12).powf(0.2)
        };
        (100.0 * h).min(h1).min(self.h_max).min(span)
    }

    /// Integrates y' = f(t, y) from `t0` to exactly `t_end`, overwriting `y` with the state
    /// at `t_end`. `f(t, y, dy)` writes the derivative into `dy`. `on_step` is called
    /// after every accepted step with its dense output (the last one ends exactly at
    /// `t_end`). `t_end == t0` returns at once. O(steps · N).
    pub fn integrate<F, O>(
        &mut self,
        mut f: F,
        t0: Real,
        y: &mut [Real; N],
        t_end: Real,
        mut on_step: O,
    ) -> Result<Stats, IntegrateError>
    where
        F: FnMut(Real, &[Real; N], &mut [Real; N]),
        O: FnMut(&DenseStep<N>),
    {
        if !(t0.is_finite() && t_end.is_finite() && t_end >= t0) {
            return Err(IntegrateError::InvalidSpan { t0, t_end });
        }
        let before = self.stats;
        if t_end <= t0 {
            return Ok(Stats::default());
        }
        let mut t = t0;
        let mut k1 = [0.0; N];
        f(t, y, &mut k1);
        self.stats.evaluations += 1;
        if k1.iter().any(|v| !v.is_finite()) {
            return Err(IntegrateError::NotFinite { t });
        }
        let mut h = match self.h_next {
            Some(h) => h.min(self.h_max),
            None => self.initial_step(&mut f, t, y, &k1, t_end - t0),
        };
        let mut reject = false;
        let mut steps = 0usize;
        let (mut k2, mut k3, mut k4, mut k5, mut k6, mut k7) =
            ([0.0; N], [0.0; N], [0.0; N], [0.0; N], [0.0; N], [0.0; N]);
        let mut ys = [0.0; N];
        let mut y1 = [0.0; N];
        let mut err = [0.0; N];
        loop {
            if steps >= self.max_steps {
                return Err(IntegrateError::TooManySteps {
                    max_steps: self.max_steps,
                    t0,
                    t_end,
                });
            }
            steps += 1;
            // Land exactly on t_end: stretch or shorten the last step.
            let unclipped = h;
            let last = t + 1.01 * h >= t_end;
            if last {
                h = t_end - t;
            }
            if !last && h <= Real::EPSILON * t.abs().max(1.0) {
                return Err(IntegrateError::StepSizeUnderflow { t, h });
            }
            for i in 0..N {
                ys[i] = y[i] + h * A21 * k1[i];
            }
            f(t + C2 * h, &ys, &mut k2);
            for i in 0..N {
                ys[i] = y[i] + h * (A31 * k1[i] + A32 * k2[i]);
            }
            f(t + C3 * h, &ys, &mut k3);
            for i in 0..N {
                ys[i] = y[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]);
            }
            f(t + C4 * h, &ys, &mut k4);
            for i in 0..N {
                ys[i] = y[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]);
            }
            f(t + C5 * h, &ys, &mut k5);
            for i in 0..N {
                ys[i] = y[i]
                    + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i]);
            }
            let t_new = if last { t_end } else { t + h };
            f(t_new, &ys, &mut k6);
            for i in 0..N {
                y1[i] = y[i] + h * (B1 * k1[i] + B3 * k3[i] + B4 * k4[i] + B5 * k5[i] + B6 * k6[i]);
            }
            f(t_new, &y1, &mut k7);
            self.stats.evaluations += 6;
            for i in 0..N {
                err[i] = h
                    * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
            }
            let en = self.err_norm(y, &y1, &err);
            if !en.is_finite() {
                // A non-finite trial: shrink hard and retry.
                self.stats.rejected += 1;
                h *= FAC_MIN;
                reject = true;
                continue;
            }
            let fac11 = en.powf(EXPO1);
            if en <= 1.0 {
                // Accepted.
                let mut fac = fac11 / self.fac_old.powf(BETA);
                fac = (1.0 / FAC_MAX).max((1.0 / FAC_MIN).min(fac / SAFE));
                let mut h_new = h / fac;
                if reject {
                    h_new = h_new.min(h);
                }
                self.fac_old = en.max(1e-4);
                self.stats.accepted += 1;
                let mut rcont = [[0.0; N]; 5];
                for i in 0..N {
                    let ydiff = y1[i] - y[i];
                    let bspl = h * k1[i] - ydiff;
                    rcont[0][i] = y[i];
                    rcont[1][i] = ydiff;
                    rcont[2][i] = bspl;
                    rcont[3][i] = ydiff - h * k7[i] - bspl;
                    rcont[4][i] = h
                        * (D1 * k1[i]
                            + D3 * k3[i]
                            + D4 * k4[i]
                            + D5 * k5[i]
                            + D6 * k6[i]
                            + D7 * k7[i]);
                }
                let step = DenseStep {
                    t0: t,
                    t1: t_new,
                    y1,
                    h,
                    rcont,
                };
                on_step(&step);
                *y = y1;
                k1 = k7;
                t = t_new;
                reject = false;
                h = h_new.min(self.h_max);
                if last {
                    // A last step shortened to land on t_end says little about the step
                    // the solution allows: carry the larger of the two proposals.
                    let proposal = if step.t1 - step.t0 < unclipped {
                        h_new.max(unclipped)
                    } else {
                        h_new
                    };
                    self.h_next = Some(proposal.min(self.h_max));
                    let mut s = self.stats;
                    s.accepted -= before.accepted;
                    s.rejected -= before.rejected;
                    s.evaluations -= before.evaluations;
                    return Ok(s);
                }
            } else {
                self.stats.rejected += 1;
                h /= (1.0 / FAC_MIN).min(fac11 / SAFE);
                reject = true;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn tight() -> Tolerances {
        Tolerances::new(1e-12, 1e-14)
    }

    #[test]
    fn exponential_decay() {
        let mut d = Dopri5::<1>::new(tight());
        let mut y = [1.0];
        let s = d
            .integrate(|_, y, dy| dy[0] = -2.0 * y[0], 0.0, &mut y, 3.0, |_| {})
            .unwrap();
        assert_relative_eq!(y[0], (-6.0f64).exp(), max_relative = 1e-10);
        assert!(s.accepted > 0);
    }

    #[test]
    fn harmonic_oscillator_over_many_periods() {
        let mut d = Dopri5::<2>::new(tight());
        let mut y = [1.0, 0.0];
        let t_end = 10.0 * std::f64::consts::TAU;
        d.integrate(
            |_, y, dy| {
                dy[0] = y[1];
                dy[1] = -y[0];
            },
            0.0,
            &mut y,
            t_end,
            |_| {},
        )
        .unwrap();
        assert_relative_eq!(y[0], 1.0, epsilon = 1e-9);
        assert_relative_eq!(y[1], 0.0, epsilon = 1e-9);
    }

    #[test]
    fn time_dependent_rhs_and_default_tolerances() {
        // y' = cos t, y = sin t.
        let mut d = Dopri5::<1>::new(Tolerances::default());
        let mut y = [0.0];
        d.integrate(|t, _, dy| dy[0] = t.cos(), 0.0, &mut y, 2.5, |_| {})
            .unwrap();
        assert_relative_eq!(y[0], 2.5f64.sin(), epsilon = 1e-8);
    }

    #[test]
    fn last_step_lands_exactly_on_t_end_and_steps_chain() {
        let mut d = Dopri5::<1>::new(Tolerances::new(1e-6, 1e-9));
        let mut y = [1.0];
        let mut ends = Vec::new();
        let mut prev_end: Real = 0.3;
        let t_end = 0.3 + 0.7;
        d.integrate(
            |_, y, dy| dy[0] = -y[0],
            0.3,
            &mut y,
            t_end,
            |s| {
                assert!(s.t0.to_bits() == prev_end.to_bits(), "steps must chain");
                prev_end = s.t1;
                ends.push(s.t1);
            },
        )
        .unwrap();
        assert_eq!(ends.last().unwrap().to_bits(), t_end.to_bits());
        assert!(ends.windows(2).all(|w| w[0] < w[1]));
    }

    #[test]
    fn piecewise_calls_switch_exactly_at_boundaries() {
        // y' = u with u = 1 on [0, 1), u = -1 on [1, 2]: y(2) = 0 exactly only if the
        // switch happens at t = 1.
        let mut d = Dopri5::<1>::new(tight());
        let mut y = [0.0];
        d.integrate(|_, _, dy| dy[0] = 1.0, 0.0, &mut y, 1.0, |_| {})
            .unwrap();
        assert_relative_eq!(y[0], 1.0, epsilon = 1e-14);
        d.integrate(|_, _, dy| dy[0] = -1.0, 1.0, &mut y, 2.0, |_| {})
            .unwrap();
        assert_relative_eq!(y[0], 0.0, epsilon = 1e-14);
    }

    #[test]
    fn dense_output_is_accurate_inside_steps() {
        let mut d = Dopri5::<2>::new(Tolerances::new(1e-10, 1e-12));
        let mut y = [1.0, 0.0];
        let mut worst: Real = 0.0;
        let mut steps = 0;
        d.integrate(
            |_, y, dy| {
                dy[0] = y[1];
                dy[1] = -y[0];
            },
            0.0,
            &mut y,
            6.0,
            |s| {
                steps += 1;
                for k in 0..=10 {
                    let t = s.t0 + (s.t1 - s.t0) * k as Real / 10.0;
                    let yi = s.eval(t);
                    worst = worst
                        .max((yi[0] - t.cos()).abs())
                        .max((yi[1] + t.sin()).abs());
                }
            },
        )
        .unwrap();
        assert!(steps > 3, "few steps: {steps}");
        assert!(worst < 1e-8, "dense output error {worst}");
    }

    #[test]
    fn zero_span_and_invalid_span() {
        let mut d = Dopri5::<1>::new(tight());
        let mut y = [2.0];
        let s = d
            .integrate(|_, _, dy| dy[0] = 1.0, 1.0, &mut y, 1.0, |_| {})
            .unwrap();
        assert_eq!(s, Stats::default());
        assert_relative_eq!(y[0], 2.0);
        assert!(matches!(
            d.integrate(|_, _, dy| dy[0] = 1.0, 1.0, &mut y, 0.5, |_| {}),
            Err(IntegrateError::InvalidSpan { .. })
        ));
        assert!(matches!(
            d.integrate(|_, _, dy| dy[0] = Real::NAN, 1.0, &mut y, 2.0, |_| {}),
            Err(IntegrateError::NotFinite { .. })
        ));
    }

    #[test]
    fn fifth_order_convergence_on_fixed_steps() {
        // With a huge tolerance and h_max the method runs fixed steps; halving the step
        // divides the error by ≈ 2⁵.
        let run = |h: Real| {
            let mut d = Dopri5::<1>::new(Tolerances::new(1e3, 1e3));
            d.h_max = h;
            d.h_next = Some(h);
            let mut y = [1.0];
            d.integrate(|_, y, dy| dy[0] = -y[0], 0.0, &mut y, 2.0, |_| {})
                .unwrap();
            (y[0] - (-2.0f64).exp()).abs()
        };
        let ratio = run(0.2) / run(0.1);
        assert!((20.0..50.0).contains(&ratio), "ratio {ratio}");
    }
}

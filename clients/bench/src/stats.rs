//! Order statistics of timing samples.

use serde::Serialize;

/// A set of timing samples (s) and their order statistics.
#[derive(Debug, Clone, Serialize)]
pub(crate) struct Summary {
    pub n: usize,
    pub median: f64,
    pub p99: f64,
    pub min: f64,
    pub max: f64,
    pub samples: Vec<f64>,
}

impl Summary {
    /// Summarises `samples` (s). The median of an even count is the mean of the two middle
    /// samples; p99 is the nearest-rank percentile (the ⌈0.99 n⌉-th smallest sample).
    /// Panics on an empty set: every caller takes at least one sample.
    pub(crate) fn of(samples: Vec<f64>) -> Summary {
        assert!(!samples.is_empty(), "a summary needs at least one sample");
        let mut sorted = samples.clone();
        sorted.sort_by(f64::total_cmp);
        let n = sorted.len();
        let median = if n % 2 == 1 {
            sorted[n / 2]
        } else {
            0.5 * (sorted[n / 2 - 1] + sorted[n / 2])
        };
        let rank = ((0.99 * n as f64).ceil() as usize).clamp(1, n);
        Summary {
            n,
            median,
            p99: sorted[rank - 1],
            min: sorted[0],
            max: sorted[n - 1],
            samples,
        }
    }
}

/// |a − b| / max(|a|, |b|), the relative difference of two path lengths.
pub(crate) fn rel_diff(a: f64, b: f64) -> f64 {
    let scale = a.abs().max(b.abs());
    if scale == 0.0 {
        0.0
    } else {
        (a - b).abs() / scale
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_and_p99_follow_their_definitions() {
        let s = Summary::of(vec![5.0, 1.0, 3.0]);
        assert_eq!((s.median, s.p99, s.min, s.max), (3.0, 5.0, 1.0, 5.0));
        let s = Summary::of(vec![4.0, 1.0, 3.0, 2.0]);
        assert_eq!(s.median, 2.5);
        let s = Summary::of((1..=200).map(f64::from).collect());
        assert_eq!(s.p99, 198.0);
    }

    #[test]
    fn rel_diff_is_symmetric_and_scaled() {
        assert_eq!(rel_diff(2.0, 1.0), 0.5);
        assert_eq!(rel_diff(1.0, 2.0), 0.5);
        assert_eq!(rel_diff(0.0, 0.0), 0.0);
    }
}

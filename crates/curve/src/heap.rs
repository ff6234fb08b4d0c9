//! The entry of the branch-and-bound queues of [`crate::peaks`] and [`crate::clearance`]:
//! an item keyed by a real bound, for a `BinaryHeap` (wrap in `Reverse` to pop the
//! smallest first).

use rumbo_math::Real;
use std::cmp::Ordering;

/// `item` ordered by `key` alone, in `f64::total_cmp` order (a NaN key sorts above +∞).
#[derive(Debug)]
pub(crate) struct Keyed<T> {
    /// The bound the queue orders by.
    pub(crate) key: Real,
    /// What is queued (an interval of a segment).
    pub(crate) item: T,
}

impl<T> PartialEq for Keyed<T> {
    fn eq(&self, o: &Self) -> bool {
        self.key.total_cmp(&o.key) == Ordering::Equal
    }
}
impl<T> Eq for Keyed<T> {}
impl<T> PartialOrd for Keyed<T> {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl<T> Ord for Keyed<T> {
    fn cmp(&self, o: &Self) -> Ordering {
        self.key.total_cmp(&o.key)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cmp::Reverse;
    use std::collections::BinaryHeap;

    #[test]
    fn pops_largest_key_first_or_smallest_when_reversed() {
        let keys = [0.5, -1.0, Real::INFINITY, 2.0, -0.0, 0.0];
        let mut max = BinaryHeap::new();
        let mut min = BinaryHeap::new();
        for (i, key) in keys.into_iter().enumerate() {
            max.push(Keyed { key, item: i });
            min.push(Reverse(Keyed { key, item: i }));
        }
        let popped: Vec<usize> = std::iter::from_fn(|| max.pop().map(|e| e.item)).collect();
        assert_eq!(popped, [2, 3, 0, 5, 4, 1]);
        let popped: Vec<usize> = std::iter::from_fn(|| min.pop().map(|e| e.0.item)).collect();
        assert_eq!(popped, [1, 4, 5, 0, 3, 2]);
    }
}

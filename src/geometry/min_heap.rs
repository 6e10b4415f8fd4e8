//! The one min-heap entry of the crate's priority queues (geodesic marches, edge collapses): std's
//! `BinaryHeap` is a max-heap, so the order is reversed here.

use std::cmp::Ordering;

/// A queued item: the smallest `key` pops first (by `f64::total_cmp`), ties by the smaller `tie`,
/// so the pop order never depends on the heap's internals. `data` rides along and takes no part
/// in the order (two entries differing only in `data` compare equal).
#[derive(Debug, Clone, Copy)]
pub(crate) struct MinEntry<T, D = ()> {
    pub(crate) key: f64,
    pub(crate) tie: T,
    pub(crate) data: D,
}

impl<T: Ord, D> PartialEq for MinEntry<T, D> {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl<T: Ord, D> Eq for MinEntry<T, D> {}
impl<T: Ord, D> PartialOrd for MinEntry<T, D> {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl<T: Ord, D> Ord for MinEntry<T, D> {
    fn cmp(&self, other: &Self) -> Ordering {
        other.key.total_cmp(&self.key).then_with(|| other.tie.cmp(&self.tie))
    }
}

#[cfg(test)]
mod tests {
    use std::collections::BinaryHeap;

    use super::*;

    #[test]
    fn pops_cheapest_then_smallest_tie() {
        let e = |key, tie: (u32, u32)| MinEntry { key, tie, data: () };
        let mut h = BinaryHeap::new();
        for x in [e(3.0, (0, 1)), e(1.0, (5, 6)), e(1.0, (2, 9)), e(0.5, (7, 8))] {
            h.push(x);
        }
        let order: Vec<(u32, u32)> = std::iter::from_fn(|| h.pop()).map(|x| x.tie).collect();
        assert_eq!(order, vec![(7, 8), (2, 9), (5, 6), (0, 1)]);
    }
}

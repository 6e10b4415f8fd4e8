//! The one min-heap entry of the crate's priority queues (geodesic marches, edge collapses): std's
//! `BinaryHeap` is a max-heap, so the order is reversed here.

use std::cmp::Ordering;

/// A queued item: the smallest `key` pops first (by `f64::total_cmp`), ties by the smaller `tie`,
/// so the pop order never depends on the heap's internals. `data` rides along and takes no part
/// in the order (two entries differing only in `data` compare equal).
#[derive(Debug, Clone, Copy)]
pub struct MinEntry<T, D = ()> {
    pub key: f64,
    pub tie: T,
    pub data: D,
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

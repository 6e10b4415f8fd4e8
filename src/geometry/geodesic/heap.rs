//! Min-heap entry for the marches (std's `BinaryHeap` is a max-heap).

use std::cmp::Ordering;

/// A tentative distance `d` of vertex `v`; ordered so the smallest `d` pops first, ties broken by
/// the smaller vertex index (deterministic order).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Entry {
    pub(crate) d: f64,
    pub(crate) v: u32,
}

impl PartialEq for Entry {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Entry {}
impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Entry {
    fn cmp(&self, other: &Self) -> Ordering {
        other.d.total_cmp(&self.d).then_with(|| other.v.cmp(&self.v))
    }
}

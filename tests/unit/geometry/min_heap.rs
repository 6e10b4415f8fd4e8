//! Unit tests of `src/geometry/min_heap.rs`.

use std::collections::BinaryHeap;

use neuromorph::geometry::min_heap::*;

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

//! The crate's one greedy edge-collapse engine: a min-heap of candidate collapses with lazy
//! deletion over an [`EditMesh`], parameterised by a [`CollapseRule`] that prices an edge, says
//! whether a queued candidate is still current, and judges (constraints and placement) the
//! candidate that pops.
//!
//! Two rules use it: quadric-error decimation with vertex-subset placement
//! ([`decimate`](super::decimate)) and shortest-edge collapse onto a surface ([`ShortestEdge`],
//! the remeshing of generated figures).

mod shortest;

use std::collections::BinaryHeap;

use crate::math::Vec3;

use super::edit_mesh::{EditMesh, RingMarks};
use super::min_heap::MinEntry;

#[doc(hidden)]
pub use shortest::ShortestEdge;

/// A queued collapse of one edge: cost `key`, the edge's ends in the rule's order as `tie` (the
/// engine skips it once either end is dead), and the rule's `Stamp`.
pub type Candidate<S> = MinEntry<(u32, u32), S>;

/// What a rule decides about a current candidate.
pub enum Verdict<S> {
    /// Collapse `remove` into `keep`, placed at `at`.
    Collapse { keep: u32, remove: u32, at: Vec3 },
    /// Not now (the edge comes back when a neighbouring collapse re-queues it).
    Refuse,
    /// Not this way; queue this other candidate of the same edge instead.
    Requeue(Candidate<S>),
}

/// What differs between collapse algorithms: cost, staleness, constraints, placement, own state.
pub trait CollapseRule {
    /// Per-candidate data, checked by [`is_current`](Self::is_current).
    type Stamp: Copy;

    /// The candidate of edge `{a, b}` as the mesh stands; must not depend on the order of `a`, `b`.
    fn candidate(&self, mesh: &EditMesh, a: u32, b: u32) -> Candidate<Self::Stamp>;

    /// Whether a popped candidate (both ends alive) still describes the mesh.
    fn is_current(&self, mesh: &EditMesh, c: &Candidate<Self::Stamp>) -> bool;

    /// Constraints and placement of a current candidate.
    fn judge(&mut self, mesh: &EditMesh, c: &Candidate<Self::Stamp>) -> Verdict<Self::Stamp>;

    /// Updates the rule's own state after `remove` was collapsed into `keep`.
    fn collapsed(&mut self, keep: u32, remove: u32);
}

/// What the engine does when the heap runs dry before the target.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum WhenDry {
    /// Stop there.
    Stop,
    /// Re-queue every edge (one rejected earlier may have become legal after its neighbours
    /// changed) as long as the last pass collapsed something.
    Refill,
}

/// The run ended above the target: no queued collapse was allowed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Exhausted {
    /// Live vertices at the end.
    pub(crate) reached: usize,
}

/// Collapses the cheapest allowed edge until `target` vertices are alive.
pub(crate) fn collapse_to<R: CollapseRule>(
    mesh: &mut EditMesh,
    rule: &mut R,
    target: usize,
    when_dry: WhenDry,
) -> Result<(), Exhausted> {
    let mut heap = BinaryHeap::with_capacity(6 * mesh.n_vertices());
    let mut marks = RingMarks::new(mesh.n_vertices());
    let mut ring = Vec::with_capacity(32);
    fill(mesh, rule, &mut heap, &mut marks, &mut ring);
    let mut progress = false;
    while mesh.n_alive() > target {
        let Some(c) = heap.pop() else {
            if when_dry == WhenDry::Stop || !progress {
                return Err(Exhausted { reached: mesh.n_alive() });
            }
            progress = false;
            fill(mesh, rule, &mut heap, &mut marks, &mut ring);
            continue;
        };
        let (a, b) = c.tie;
        if !mesh.is_alive(a) || !mesh.is_alive(b) || !rule.is_current(mesh, &c) {
            continue;
        }
        match rule.judge(mesh, &c) {
            Verdict::Refuse => {}
            Verdict::Requeue(other) => heap.push(other),
            Verdict::Collapse { keep, remove, at } => {
                mesh.collapse_edge(keep, remove, at);
                rule.collapsed(keep, remove);
                mesh.neighbors_into(keep, &mut marks, &mut ring);
                for &w in &ring {
                    heap.push(rule.candidate(mesh, keep, w));
                }
                progress = true;
            }
        }
    }
    Ok(())
}

/// Queues every edge of the live mesh once.
fn fill<R: CollapseRule>(
    mesh: &EditMesh,
    rule: &R,
    heap: &mut BinaryHeap<Candidate<R::Stamp>>,
    marks: &mut RingMarks,
    ring: &mut Vec<u32>,
) {
    heap.clear();
    for a in 0..mesh.n_vertices() as u32 {
        if !mesh.is_alive(a) {
            continue;
        }
        mesh.neighbors_into(a, marks, ring);
        for &b in ring.iter() {
            if b > a {
                heap.push(rule.candidate(mesh, a, b));
            }
        }
    }
}

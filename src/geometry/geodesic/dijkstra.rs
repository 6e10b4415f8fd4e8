//! Shortest paths along mesh edges (Dijkstra), the baseline method.

use super::Workspace;
use crate::mesh::{Mesh, Topology, VertexId};

/// Vertex 1-rings with edge lengths in CSR form: the neighbours of `i` are
/// `targets[offsets[i]..offsets[i + 1]]` at distances `lengths[..]` (same range).
#[derive(Debug, Clone)]
pub struct EdgeGraph {
    pub(crate) offsets: Vec<u32>,
    pub(crate) targets: Vec<VertexId>,
    pub(crate) lengths: Vec<f64>,
}

impl EdgeGraph {
    pub(crate) fn of(mesh: &Mesh, topology: &Topology) -> Self {
        let nb = &topology.neighbors;
        let v = mesh.vertices();
        let lengths =
            (0..nb.n_vertices()).flat_map(|i| nb.of(i).iter().map(move |&j| (v[i] - v[j as usize]).norm())).collect();
        Self { offsets: nb.offsets.clone(), targets: nb.indices.clone(), lengths }
    }

    pub(crate) fn n_vertices(&self) -> usize {
        self.offsets.len() - 1
    }

    /// Relaxes every unfrozen neighbour of `v` (at distance `d`) along its edge.
    #[inline]
    pub(crate) fn relax_neighbors(&self, v: usize, d: f64, ws: &mut Workspace) {
        let (lo, hi) = (self.offsets[v] as usize, self.offsets[v + 1] as usize);
        let origin = ws.origin[v];
        for k in lo..hi {
            let j = self.targets[k] as usize;
            if !ws.frozen[j] {
                ws.relax(j, d + self.lengths[k], origin);
            }
        }
    }
}

/// Dijkstra on the edge graph. Its distances are lengths of edge paths, so they overestimate
/// surface geodesics (by up to ≈8% on a regular grid in the worst directions) and do not converge
/// under refinement.
#[derive(Debug, Clone)]
pub struct Dijkstra {
    graph: EdgeGraph,
}

impl Dijkstra {
    /// Builds the edge graph of `mesh`.
    pub fn new(mesh: &Mesh) -> Self {
        Self { graph: EdgeGraph::of(mesh, &Topology::of(mesh)) }
    }

    /// Number of vertices.
    pub fn n_vertices(&self) -> usize {
        self.graph.n_vertices()
    }

    pub(crate) fn march(&self, sources: &[VertexId], ws: &mut Workspace) {
        ws.start(self.n_vertices(), sources);
        while let Some((v, d)) = ws.pop_next() {
            self.graph.relax_neighbors(v, d, ws);
        }
    }
}

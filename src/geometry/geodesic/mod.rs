//! Geodesic distances on triangle meshes.
//!
//! Two methods share one API ([`GeodesicSolver`]):
//! - [`GeodesicMethod::FastMarching`] (default): Kimmel–Sethian fast marching on triangulated
//!   surfaces (PNAS 1998) with a planar-wavefront update per triangle, the upwind (causality)
//!   test, and obtuse corners split by unfolding neighbouring triangles into a virtual acute
//!   triangle pair (their §4). First-order accurate: the error shrinks with the edge length.
//! - [`GeodesicMethod::Dijkstra`]: shortest paths along mesh edges. An upper bound of the true
//!   distance that does not converge under refinement (zig-zag paths); kept as a labelled baseline.
//!
//! Per-mesh data (edge lengths, corner geometry, unfolded virtual vertices, reverse adjacency) is
//! built once in the solver, so the all-pairs [`distance_matrix`] only runs the marches.
//! Distances are in the mesh's length unit; a vertex that no source reaches gets `+inf`.

#[doc(hidden)]
pub mod dijkstra;
#[doc(hidden)]
pub mod fast_marching;
#[doc(hidden)]
pub mod matrix;

use rayon::prelude::*;

pub use dijkstra::Dijkstra;
pub use fast_marching::{FastMarching, FastMarchingOptions, FastMarchingStats, FrontModel};
pub use matrix::{DistanceMatrix, LOADER_CLAMP_LIMIT, LOADER_CLAMP_VALUE};

use crate::mesh::{Mesh, VertexId};

use super::min_heap::MinEntry;

/// How geodesic distances are computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GeodesicMethod {
    /// Fast marching with obtuse-triangle unfolding (first-order accurate).
    #[default]
    FastMarching,
    /// Shortest paths along edges (baseline; overestimates).
    Dijkstra,
}

impl std::fmt::Display for GeodesicMethod {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::FastMarching => "fast_marching",
            Self::Dijkstra => "dijkstra",
        })
    }
}

/// Errors of the geodesic solvers.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum GeodesicError {
    /// A source vertex does not exist.
    #[error("source vertex {source_vertex} is out of range (mesh has {n_vertices} vertices)")]
    SourceOutOfRange {
        /// 0-based source vertex number.
        source_vertex: u64,
        /// Number of vertices.
        n_vertices: usize,
    },
    /// The all-pairs matrix would not fit in memory addressing.
    #[error("a {n}×{n} distance matrix is too large")]
    MatrixTooLarge {
        /// The count.
        n: usize,
    },
}

/// A geodesic solver for one mesh: per-mesh data is built once, then any number of marches run on it.
#[derive(Debug, Clone)]
pub enum GeodesicSolver {
    /// Fast marching.
    FastMarching(FastMarching),
    /// Edge Dijkstra.
    Dijkstra(Dijkstra),
}

impl GeodesicSolver {
    /// Precomputes the per-mesh data of `method`.
    pub fn new(mesh: &Mesh, method: GeodesicMethod) -> Result<Self, GeodesicError> {
        Ok(match method {
            GeodesicMethod::FastMarching => Self::FastMarching(FastMarching::new(mesh)),
            GeodesicMethod::Dijkstra => Self::Dijkstra(Dijkstra::new(mesh)),
        })
    }

    /// The method this solver runs.
    pub fn method(&self) -> GeodesicMethod {
        match self {
            Self::FastMarching(_) => GeodesicMethod::FastMarching,
            Self::Dijkstra(_) => GeodesicMethod::Dijkstra,
        }
    }

    /// Number of vertices of the mesh.
    pub fn n_vertices(&self) -> usize {
        match self {
            Self::FastMarching(s) => s.n_vertices(),
            Self::Dijkstra(s) => s.n_vertices(),
        }
    }

    /// Distance of every vertex to the nearest of `sources` (all at distance 0), `(n_vertices)`;
    /// `+inf` where unreachable. An empty source list gives all `+inf`.
    pub fn distances_from(&self, sources: &[VertexId]) -> Result<Vec<f64>, GeodesicError> {
        let mut ws = Workspace::default();
        self.march(sources, &mut ws)?;
        Ok(ws.dist)
    }

    fn march(&self, sources: &[VertexId], ws: &mut Workspace) -> Result<(), GeodesicError> {
        check_sources(sources, self.n_vertices())?;
        match self {
            Self::FastMarching(s) => s.march(sources, ws),
            Self::Dijkstra(s) => s.march(sources, ws),
        }
        Ok(())
    }
}

/// One-off: distances from `sources` on `mesh` with `method`, `(n_vertices)`.
pub fn geodesic_distances(
    mesh: &Mesh,
    sources: &[VertexId],
    method: GeodesicMethod,
) -> Result<Vec<f64>, GeodesicError> {
    GeodesicSolver::new(mesh, method)?.distances_from(sources)
}

/// Single-source distance fields for many sources, in parallel: `result[k]` holds the distances
/// from `sources[k]`, `(sources.len(), n_vertices)`.
pub fn distances_from_points(solver: &GeodesicSolver, sources: &[VertexId]) -> Result<Vec<Vec<f64>>, GeodesicError> {
    check_sources(sources, solver.n_vertices())?;
    Ok(sources
        .par_iter()
        .map_init(Workspace::default, |ws, &s| {
            // Sources were checked above, so the march cannot fail.
            let _ = solver.march(&[s], ws);
            ws.dist.clone()
        })
        .collect())
}

/// All-pairs geodesic matrix `(n, n)`, one march per source vertex in parallel (rayon), then
/// symmetrised D ← ½(D + Dᵀ) as the official preprocessing does (spec §1.4). The diagonal is 0;
/// pairs in different components (and unreferenced vertices) are `+inf`.
pub fn distance_matrix(mesh: &Mesh, method: GeodesicMethod) -> Result<DistanceMatrix, GeodesicError> {
    let solver = GeodesicSolver::new(mesh, method)?;
    distance_matrix_with(&solver)
}

/// [`distance_matrix`] with an already built solver.
pub fn distance_matrix_with(solver: &GeodesicSolver) -> Result<DistanceMatrix, GeodesicError> {
    let n = solver.n_vertices();
    let len = n.checked_mul(n).ok_or(GeodesicError::MatrixTooLarge { n })?;
    let mut data = vec![0f32; len];
    if n > 0 {
        data.par_chunks_mut(n).enumerate().for_each_init(Workspace::default, |ws, (i, row)| {
            // `i < n`, so the march cannot fail.
            let _ = solver.march(&[i as VertexId], ws);
            for (r, &d) in row.iter_mut().zip(&ws.dist) {
                *r = d as f32;
            }
        });
    }
    let mut m = DistanceMatrix { n, data };
    m.symmetrize();
    Ok(m)
}

fn check_sources(sources: &[VertexId], n: usize) -> Result<(), GeodesicError> {
    match sources.iter().find(|&&s| s as usize >= n) {
        Some(&s) => Err(GeodesicError::SourceOutOfRange { source_vertex: s as u64, n_vertices: n }),
        None => Ok(()),
    }
}

/// Scratch buffers of one march, reused across marches on the same thread.
#[derive(Debug, Default)]
pub struct Workspace {
    pub(crate) dist: Vec<f64>,
    pub(crate) frozen: Vec<bool>,
    /// Which source (position in the source list) each tentative distance comes from.
    pub(crate) origin: Vec<u32>,
    pub(crate) heap: std::collections::BinaryHeap<MinEntry<VertexId>>,
}

impl Workspace {
    /// Resets to `n` unreached vertices and seeds the sources at distance 0.
    pub(crate) fn start(&mut self, n: usize, sources: &[VertexId]) {
        self.dist.clear();
        self.dist.resize(n, f64::INFINITY);
        self.frozen.clear();
        self.frozen.resize(n, false);
        self.origin.clear();
        self.origin.resize(n, u32::MAX);
        self.heap.clear();
        for (k, &s) in sources.iter().enumerate() {
            if self.dist[s as usize] != 0.0 {
                self.dist[s as usize] = 0.0;
                self.origin[s as usize] = k as u32;
                self.heap.push(MinEntry { key: 0.0, tie: s, data: () });
            }
        }
    }

    /// Pops the closest vertex not yet frozen (lazy deletion of stale entries) and freezes it.
    pub(crate) fn pop_next(&mut self) -> Option<(usize, f64)> {
        while let Some(MinEntry { key: d, tie: v, .. }) = self.heap.pop() {
            let v = v as usize;
            if self.frozen[v] || d > self.dist[v] {
                continue;
            }
            self.frozen[v] = true;
            return Some((v, d));
        }
        None
    }

    /// Lowers the tentative distance of `v` to `d` (reached from source number `origin`) if smaller.
    #[inline]
    pub(crate) fn relax(&mut self, v: usize, d: f64, origin: u32) {
        if d < self.dist[v] {
            self.dist[v] = d;
            self.origin[v] = origin;
            self.heap.push(MinEntry { key: d, tie: v as VertexId, data: () });
        }
    }
}

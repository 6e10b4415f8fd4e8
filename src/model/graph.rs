//! The message-passing graph of a mesh (spec §2.1, §8.1): deduplicated directed edges as a CSR list of
//! incoming neighbours per target vertex, plus the transposed (by-source) view the backward passes need.
//!
//! The official code keeps every face edge twice (6F messages on a closed mesh); max aggregation is
//! idempotent, so each directed edge is kept once here. This is mandatory in candle, whose `max`
//! backward hands the full gradient to every tied element.

use super::error::ModelError;

/// Deduplicated directed graph in CSR form: for target vertex `i`, the sources `j` of its incoming
/// edges j→i are `neighbors[offsets[i]..offsets[i+1]]`, sorted ascending. No self loops.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MeshGraph {
    /// Number of vertices.
    pub n: usize,
    /// CSR row offsets, length `n + 1`, `offsets[n] = neighbors.len()` (= number of edges E).
    pub offsets: Vec<u32>,
    /// Source vertex of every edge, grouped by target; length E.
    pub neighbors: Vec<u32>,
}

impl MeshGraph {
    /// Builds the graph of the official `edge_index` (spec §2.1: the three pairs of every face, both
    /// directions), deduplicated. A vertex that no face references is isolated (EdgeConv gives it 0).
    pub fn from_faces(n: usize, faces: &[[u32; 3]]) -> Result<Self, ModelError> {
        let mut pairs: Vec<(u32, u32)> = Vec::with_capacity(faces.len() * 6);
        for (f, t) in faces.iter().enumerate() {
            for &v in t {
                if v as usize >= n {
                    return Err(ModelError::Graph(format!(
                        "face {f} references vertex {v}, but the mesh has {n} vertices"
                    )));
                }
            }
            for (a, b) in [(t[0], t[1]), (t[0], t[2]), (t[1], t[2])] {
                if a != b {
                    // (target, source) so that sorting groups by target.
                    pairs.push((b, a));
                    pairs.push((a, b));
                }
            }
        }
        pairs.sort_unstable();
        pairs.dedup();
        Self::from_sorted_pairs(n, &pairs)
    }

    /// Builds the graph from explicit directed edges `(source j, target i)` (e.g. an official
    /// `edge_index` read column by column); duplicates are removed, self loops rejected.
    pub fn from_directed_edges(n: usize, edges: &[(u32, u32)]) -> Result<Self, ModelError> {
        let mut pairs: Vec<(u32, u32)> = Vec::with_capacity(edges.len());
        for (k, &(j, i)) in edges.iter().enumerate() {
            if j as usize >= n || i as usize >= n {
                return Err(ModelError::Graph(format!("edge {k} ({j}→{i}) is out of range for {n} vertices")));
            }
            if i == j {
                return Err(ModelError::Graph(format!("edge {k} is a self loop at vertex {i}")));
            }
            pairs.push((i, j));
        }
        pairs.sort_unstable();
        pairs.dedup();
        Self::from_sorted_pairs(n, &pairs)
    }

    fn from_sorted_pairs(n: usize, pairs: &[(u32, u32)]) -> Result<Self, ModelError> {
        if pairs.len() >= u32::MAX as usize || n >= u32::MAX as usize {
            return Err(ModelError::Graph(format!("graph too large: {n} vertices, {} edges", pairs.len())));
        }
        let mut offsets = vec![0u32; n + 1];
        for &(i, _) in pairs {
            offsets[i as usize + 1] += 1;
        }
        for i in 0..n {
            offsets[i + 1] += offsets[i];
        }
        let neighbors = pairs.iter().map(|&(_, j)| j).collect();
        Ok(Self { n, offsets, neighbors })
    }

    /// Number of directed edges E.
    pub fn n_edges(&self) -> usize {
        self.neighbors.len()
    }

    /// Directed edges `(source j, target i)` in CSR order.
    pub fn directed_edges(&self) -> impl Iterator<Item = (u32, u32)> + '_ {
        (0..self.n).flat_map(move |i| {
            let (a, b) = (self.offsets[i] as usize, self.offsets[i + 1] as usize);
            self.neighbors[a..b].iter().map(move |&j| (j, i as u32))
        })
    }

    /// Target vertex of every edge, CSR order; length E.
    pub fn targets(&self) -> Vec<u32> {
        let mut t = Vec::with_capacity(self.n_edges());
        for i in 0..self.n {
            let c = (self.offsets[i + 1] - self.offsets[i]) as usize;
            t.extend(std::iter::repeat_n(i as u32, c));
        }
        t
    }

    /// The block-diagonal union of several graphs (vertex `v` of graph `k` becomes `v` plus the
    /// vertex count of the graphs before it); used to run Φ on X and Y as one problem.
    pub fn union(graphs: &[&MeshGraph]) -> Self {
        let n: usize = graphs.iter().map(|g| g.n).sum();
        let e: usize = graphs.iter().map(|g| g.n_edges()).sum();
        let mut offsets = Vec::with_capacity(n + 1);
        let mut neighbors = Vec::with_capacity(e);
        let (mut vo, mut eo) = (0u32, 0u32);
        for g in graphs {
            offsets.extend(g.offsets[..g.n].iter().map(|&o| o + eo));
            neighbors.extend(g.neighbors.iter().map(|&j| j + vo));
            vo += g.n as u32;
            eo += g.n_edges() as u32;
        }
        offsets.push(eo);
        Self { n, offsets, neighbors }
    }

    /// The block-diagonal union of `copies` copies of this graph (vertex `v` of copy `f` becomes
    /// `f·n + v`); used to batch the T time frames of the interpolator as one (T·n)-vertex problem.
    pub fn replicate(&self, copies: usize) -> Self {
        let e = self.n_edges();
        let mut offsets = Vec::with_capacity(copies * self.n + 1);
        let mut neighbors = Vec::with_capacity(copies * e);
        for f in 0..copies {
            let (vo, eo) = ((f * self.n) as u32, (f * e) as u32);
            offsets.extend(self.offsets[..self.n].iter().map(|&o| o + eo));
            neighbors.extend(self.neighbors.iter().map(|&j| j + vo));
        }
        offsets.push((copies * e) as u32);
        Self { n: copies * self.n, offsets, neighbors }
    }
}

/// A graph prepared for the kernels: CSR by target, per-edge targets, and the transposed view
/// (edge ids grouped by source) so that scatters to sources run without write conflicts.
#[derive(Debug, Clone)]
pub struct Csr {
    /// Number of vertices.
    pub n: usize,
    /// By-target offsets into `src`/`dst`, length n + 1.
    pub offsets: Vec<u32>,
    /// Source of every edge (CSR order).
    pub src: Vec<u32>,
    /// Target of every edge (CSR order).
    pub dst: Vec<u32>,
    /// By-source offsets, length n + 1.
    pub src_offsets: Vec<u32>,
    /// Edge ids grouped by source.
    pub src_edges: Vec<u32>,
}

impl Csr {
    /// The CSR of `g` and its by-source view.
    pub fn new(g: &MeshGraph) -> Self {
        let dst = g.targets();
        let mut src_offsets = vec![0u32; g.n + 1];
        for &j in &g.neighbors {
            src_offsets[j as usize + 1] += 1;
        }
        for v in 0..g.n {
            src_offsets[v + 1] += src_offsets[v];
        }
        let mut fill = src_offsets.clone();
        let mut src_edges = vec![0u32; g.n_edges()];
        for (e, &j) in g.neighbors.iter().enumerate() {
            src_edges[fill[j as usize] as usize] = e as u32;
            fill[j as usize] += 1;
        }
        Self { n: g.n, offsets: g.offsets.clone(), src: g.neighbors.clone(), dst, src_offsets, src_edges }
    }

    /// Number of (directed) edges.
    pub fn n_edges(&self) -> usize {
        self.src.len()
    }

    /// Edge range of target `i`.
    #[inline]
    pub fn seg(&self, i: usize) -> std::ops::Range<usize> {
        self.offsets[i] as usize..self.offsets[i + 1] as usize
    }
}

//! ARAP energy E(V′, V) and the ARAP path loss (spec §4.1–4.2), batched over frames.
//!
//! The official code loops over X's `neigh` list (3F ordered pairs with duplicates). Both the
//! covariances S_i and the energy are sums over that list and are invariant to the orientation of
//! a pair, so we sum over the unique undirected edges with their multiplicity w_e (spec §8.1):
//! same value, about half the work.

use std::collections::BTreeMap;

use candle_core::{DType, Device, Tensor, D};

use super::svd3::polar_rotations;
use super::LossError;

/// Weight of the displacement regulariser 10⁻⁶‖V′ − V‖²_F in E (spec §4.1).
pub const ARAP_DISPLACEMENT_WEIGHT: f64 = 1e-6;

/// The edge graph of the ARAP energy: unique undirected edges of the reference shape X with the
/// number of times each occurs in the official `neigh` list.
#[derive(Debug, Clone, PartialEq)]
pub struct ArapGraph {
    n_vertices: usize,
    a: Vec<u32>,
    b: Vec<u32>,
    weight: Vec<f64>,
}

impl ArapGraph {
    /// Graph of the official `neigh` list of a triangle mesh: pairs (f0,f1), (f0,f2), (f1,f2) of
    /// every face, deduplicated with multiplicities (2 for interior edges of a closed manifold).
    pub fn from_faces(n_vertices: usize, faces: &[[u32; 3]]) -> Result<Self, LossError> {
        let pairs: Vec<[u32; 2]> = faces.iter().flat_map(|f| [[f[0], f[1]], [f[0], f[2]], [f[1], f[2]]]).collect();
        Self::from_pairs(n_vertices, &pairs)
    }

    /// Graph of an explicit list of ordered vertex pairs (e.g. the official `neigh` [3F,2]),
    /// deduplicated with multiplicities. Pairs (i,i) are dropped: their edge vector is zero in
    /// both shapes, so they add nothing to S or E.
    pub fn from_pairs(n_vertices: usize, pairs: &[[u32; 2]]) -> Result<Self, LossError> {
        let mut counts: BTreeMap<(u32, u32), u32> = BTreeMap::new();
        for (k, &[i, j]) in pairs.iter().enumerate() {
            for v in [i, j] {
                if v as usize >= n_vertices {
                    return Err(LossError::VertexIndex { pair: k, index: v as usize, n_vertices });
                }
            }
            if i != j {
                *counts.entry((i.min(j), i.max(j))).or_insert(0) += 1;
            }
        }
        let mut g = ArapGraph {
            n_vertices,
            a: Vec::with_capacity(counts.len()),
            b: Vec::with_capacity(counts.len()),
            weight: Vec::with_capacity(counts.len()),
        };
        for ((i, j), c) in counts {
            g.a.push(i);
            g.b.push(j);
            g.weight.push(c as f64);
        }
        Ok(g)
    }

    /// Number of vertices of the shape the graph belongs to.
    pub fn n_vertices(&self) -> usize {
        self.n_vertices
    }

    /// Number of unique undirected edges.
    pub fn n_edges(&self) -> usize {
        self.a.len()
    }

    /// Unique edges (a < b) and their multiplicities.
    pub fn edges(&self) -> impl Iterator<Item = ([u32; 2], f64)> + '_ {
        self.a.iter().zip(&self.b).zip(&self.weight).map(|((&a, &b), &w)| ([a, b], w))
    }

    /// Endpoint index tensors [batch·E] (u32) for `batch` stacked copies of the shape, and the
    /// weights [batch·E, 1].
    fn batched_tensors(
        &self,
        batch: usize,
        dtype: DType,
        device: &Device,
    ) -> candle_core::Result<(Tensor, Tensor, Tensor)> {
        let e = self.n_edges();
        let n = self.n_vertices as u32;
        let mut a = Vec::with_capacity(batch * e);
        let mut b = Vec::with_capacity(batch * e);
        for k in 0..batch as u32 {
            a.extend(self.a.iter().map(|&i| i + k * n));
            b.extend(self.b.iter().map(|&j| j + k * n));
        }
        let w: Vec<f64> = (0..batch).flat_map(|_| self.weight.iter().copied()).collect();
        let a = Tensor::from_vec(a, batch * e, device)?;
        let b = Tensor::from_vec(b, batch * e, device)?;
        let w = Tensor::from_vec(w, (batch * e, 1), device)?.to_dtype(dtype)?;
        Ok((a, b, w))
    }
}

fn check_vertices(name: &'static str, t: &Tensor, batch: Option<usize>, n: usize) -> Result<(), LossError> {
    let dims = t.dims();
    let ok = match batch {
        None => dims.len() == 2 && dims[0] == n && dims[1] == 3,
        Some(b) => dims.len() == 3 && dims[0] == b && dims[1] == n && dims[2] == 3,
    };
    if ok {
        Ok(())
    } else {
        let expected = match batch {
            None => format!("[{n}, 3]"),
            Some(b) => format!("[{b}, {n}, 3]"),
        };
        Err(LossError::Shape { what: name, expected, got: dims.to_vec() })
    }
}

/// S_i = Σ_e w_e d′_e d_eᵀ over the edges at i, and the edge vectors d′, d [B·E, 3].
#[allow(clippy::too_many_arguments)]
fn covariances(
    v_new: &Tensor,
    v_ref: &Tensor,
    graph: &ArapGraph,
    batch: usize,
    ia: &Tensor,
    ib: &Tensor,
    w: &Tensor,
) -> candle_core::Result<(Tensor, Tensor, Tensor)> {
    let n = graph.n_vertices;
    let vn = v_new.reshape((batch * n, 3))?;
    let vr = v_ref.reshape((batch * n, 3))?;
    let dn = (vn.index_select(ia, 0)? - vn.index_select(ib, 0)?)?;
    let dr = (vr.index_select(ia, 0)? - vr.index_select(ib, 0)?)?;
    // w_e d′_e d_eᵀ: [B·E, 3, 3], added to both endpoints (index_add: scatter_add's backward is
    // unreliable in candle when index and destination shapes differ).
    let outer = dn.broadcast_mul(w)?.unsqueeze(2)?.broadcast_mul(&dr.unsqueeze(1)?)?;
    let s = Tensor::zeros((batch * n, 3, 3), v_new.dtype(), v_new.device())?
        .index_add(ia, &outer, 0)?
        .index_add(ib, &outer, 0)?;
    Ok((s, dn, dr))
}

/// The per-vertex ARAP rotations R_i = polar(S_i) of the pair (V′, V): `v_new`, `v_ref` [n,3] →
/// [n,3,3] (official `arap_exact`), differentiable.
pub fn arap_rotations(v_new: &Tensor, v_ref: &Tensor, graph: &ArapGraph) -> Result<Tensor, LossError> {
    check_vertices("ARAP deformed vertices V′", v_new, None, graph.n_vertices)?;
    check_vertices("ARAP reference vertices V", v_ref, None, graph.n_vertices)?;
    let (ia, ib, w) = graph.batched_tensors(1, v_new.dtype(), v_new.device())?;
    let (s, _, _) = covariances(v_new, v_ref, graph, 1, &ia, &ib, &w)?;
    Ok(polar_rotations(&s)?)
}

/// ARAP energies of a batch of pairs: `v_new`, `v_ref` [B,n,3] (same dtype/device) → [B], with
/// E_b = Σ_e w_e‖d′_e − R̄_e d_e‖² + 10⁻⁶‖V′_b − V_b‖²_F (spec §4.1). All B SVDs go through one
/// custom-op call. Gradients flow to both arguments, including through the rotations.
pub fn arap_energies(v_new: &Tensor, v_ref: &Tensor, graph: &ArapGraph) -> Result<Tensor, LossError> {
    let batch = v_new.dims().first().copied().unwrap_or(0);
    let n = graph.n_vertices;
    check_vertices("ARAP deformed vertices V′", v_new, Some(batch), n)?;
    check_vertices("ARAP reference vertices V", v_ref, Some(batch), n)?;
    let e = graph.n_edges();
    let (ia, ib, w) = graph.batched_tensors(batch, v_new.dtype(), v_new.device())?;
    let (s, dn, dr) = covariances(v_new, v_ref, graph, batch, &ia, &ib, &w)?;
    let r = polar_rotations(&s)?;
    let r_edge = ((r.index_select(&ia, 0)? + r.index_select(&ib, 0)?)? * 0.5)?;
    // R̄_e d_e: [B·E, 3]
    let rd = r_edge.broadcast_mul(&dr.unsqueeze(1)?)?.sum(D::Minus1)?;
    let res = (dn - rd)?;
    let per_edge = res.sqr()?.sum_keepdim(1)?.mul(&w)?;
    let edge_term = per_edge.reshape((batch, e))?.sum(1)?;
    let disp = (v_new - v_ref)?.sqr()?.reshape((batch, n * 3))?.sum(1)?;
    Ok((edge_term + (disp * ARAP_DISPLACEMENT_WEIGHT)?)?)
}

/// ARAP energy of one pair: `v_new`, `v_ref` [n,3] → scalar (spec §4.1, official
/// `arap_energy_exact(v_new, v_ref, neigh_X)`).
pub fn arap_energy(v_new: &Tensor, v_ref: &Tensor, graph: &ArapGraph) -> Result<Tensor, LossError> {
    check_vertices("ARAP deformed vertices V′", v_new, None, graph.n_vertices)?;
    check_vertices("ARAP reference vertices V", v_ref, None, graph.n_vertices)?;
    Ok(arap_energies(&v_new.unsqueeze(0)?, &v_ref.unsqueeze(0)?, graph)?.squeeze(0)?)
}

/// The 2T energies of the path loss, in the official order
/// [E(X₀,X₁), E(X₁,X₀), E(X₁,X₂), E(X₂,X₁), …]: `x` [n,3] = X₀, `frames` [T,n,3] = X₁…X_T
/// (X_k = X(k/T); the last frame is X(1)) → [2T]. One batched evaluation.
pub fn arap_path_energies(x: &Tensor, frames: &Tensor, graph: &ArapGraph) -> Result<Tensor, LossError> {
    let n = graph.n_vertices;
    check_vertices("ARAP path start X", x, None, n)?;
    let t = frames.dims().first().copied().unwrap_or(0);
    if t == 0 {
        return Err(LossError::Shape {
            what: "ARAP path frames",
            expected: format!("[T ≥ 1, {n}, 3]"),
            got: frames.dims().to_vec(),
        });
    }
    check_vertices("ARAP path frames", frames, Some(t), n)?;
    let seq = Tensor::cat(&[&x.unsqueeze(0)?, frames], 0)?; // [T+1, n, 3]
    let prev = seq.narrow(0, 0, t)?;
    let next = seq.narrow(0, 1, t)?;
    // Interleave so that row 2k is (X_k → X_{k+1}) and row 2k+1 is (X_{k+1} → X_k).
    let v_new = Tensor::stack(&[&prev, &next], 1)?.reshape((2 * t, n, 3))?;
    let v_ref = Tensor::stack(&[&next, &prev], 1)?.reshape((2 * t, n, 3))?;
    arap_energies(&v_new, &v_ref, graph)
}

/// ARAP path loss ℓ_arap = Σ_{k=0}^{T−1} [E(X_k, X_{k+1}) + E(X_{k+1}, X_k)] (spec §4.2), scalar.
/// `x` [n,3], `frames` [T,n,3] as in [`arap_path_energies`].
pub fn arap_path_loss(x: &Tensor, frames: &Tensor, graph: &ArapGraph) -> Result<Tensor, LossError> {
    Ok(arap_path_energies(x, frames, graph)?.sum_all()?)
}

//! The first k eigenpairs of `L φ = λ M φ` (cotangent stiffness, lumped mass) by shift-invert
//! block Lanczos on a sparse Cholesky factor (faer).
//!
//! Why this way: the wanted eigenvalues are the smallest of a matrix whose spectrum spans five
//! orders of magnitude, so Lanczos runs on `A = (L − σM)⁻¹ M` (σ slightly below 0, so L − σM is
//! positive definite), whose largest eigenvalues θ = 1/(λ − σ) are the wanted ones and are well
//! separated. A is self-adjoint in the M-inner product, so the Krylov basis is kept
//! M-orthonormal, with full re-orthogonalisation done twice (classical Gram–Schmidt twice is
//! enough to keep the basis orthogonal to working precision). Blocks rather than single vectors:
//! a single start vector sees one direction of each eigenspace, and symmetric meshes (spheres,
//! grids) have repeated eigenvalues; a block of b columns finds multiplicities up to b.
//!
//! The Krylov space grows until the k largest Ritz values pass the cheap Lanczos residual test;
//! their Ritz vectors are then checked explicitly, `‖Lφ − λMφ‖₂ ≤ tol · ‖L‖∞ ‖φ‖₂` (a backward
//! error, meaningful at λ₀ = 0 too). Eigenvalues are Rayleigh quotients `φᵀLφ / φᵀMφ`.
//! Deterministic: the start block comes from a fixed hash of the indices, signs are fixed
//! (the entry of largest magnitude is positive, the first such on ties).

use faer::linalg::matmul::matmul;
use faer::linalg::solvers::Solve;
use faer::sparse::linalg::cholesky::{factorize_symbolic_cholesky, SymmetricOrdering};
use faer::sparse::SymbolicSparseColMatRef;
use faer::{Accum, Mat, Par, Side};

use super::laplacian::{cotangent_laplacian, LaplaceOperator, SymmetricCsr};
use super::SpectralError;
use crate::mesh::Mesh;

/// Options of the eigen solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EigenOptions {
    /// Number of eigenpairs (smallest eigenvalues).
    pub k: usize,
    /// Relative residual every returned pair meets (backward error, see the module doc).
    pub tol: f64,
    /// Lanczos block size: the largest eigenvalue multiplicity found reliably.
    pub block: usize,
    /// Largest Krylov space before giving up (`None`: max(6k, k + 300), at most the vertices; k = 100 on a 5000-vertex FAUST_r shape converges at about 390).
    pub max_dim: Option<usize>,
}

impl Default for EigenOptions {
    fn default() -> Self {
        Self { k: 100, tol: 1e-10, block: 8, max_dim: None }
    }
}

impl EigenOptions {
    /// Defaults with `k` eigenpairs.
    pub fn with_k(k: usize) -> Self {
        Self { k, ..Self::default() }
    }
}

/// What the solve did.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EigenStats {
    /// The shift σ.
    pub sigma: f64,
    /// Entries stored in the Cholesky factor (faer's supernodal blocks included).
    pub factor_nnz: usize,
    /// Entries of L (both triangles) on the vertices with mass.
    pub stiffness_nnz: usize,
    /// Final Krylov dimension.
    pub krylov_dim: usize,
    /// Block solves with the factor (each of `block` columns).
    pub block_solves: usize,
    /// Largest relative residual of the returned pairs.
    pub max_residual: f64,
    /// Largest |φᵢᵀ M φⱼ − δᵢⱼ|.
    pub max_orthogonality_error: f64,
    /// Vertices without mass (on no face with area), given 0 in every eigenvector.
    pub massless_vertices: usize,
    /// Faces skipped for having no area.
    pub degenerate_faces: usize,
}

/// Eigenpairs of a mesh: eigenvalues ascending, eigenvectors M-orthonormal.
#[derive(Debug, Clone, PartialEq)]
pub struct LaplaceEigen {
    /// Number of vertices.
    pub n: usize,
    /// Eigenvalues, `(k)`, ascending.
    pub values: Vec<f64>,
    /// Eigenvectors, column-major `(n, k)`: entry (i, j) at `j * n + i`.
    pub vectors: Vec<f64>,
    /// The lumped mass the vectors are orthonormal in, `(n)`.
    pub mass: Vec<f64>,
    /// How the solve went.
    pub stats: EigenStats,
}

impl LaplaceEigen {
    /// Number of eigenpairs.
    pub fn k(&self) -> usize {
        self.values.len()
    }
    /// Eigenvector j, `(n)`.
    pub fn vector(&self, j: usize) -> &[f64] {
        &self.vectors[j * self.n..(j + 1) * self.n]
    }
    /// The first `k` eigenvectors as a row-major `(n, k)` array (row i: vertex i's spectral
    /// embedding).
    pub fn rows(&self, k: usize) -> Vec<f64> {
        let k = k.min(self.k());
        let mut out = vec![0.0; self.n * k];
        for j in 0..k {
            for (i, &v) in self.vector(j).iter().enumerate() {
                out[i * k + j] = v;
            }
        }
        out
    }
}

/// Deterministic pseudo-random value in [−1, 1) for (i, j): splitmix64 of the pair.
fn hash_unit(i: usize, j: usize) -> f64 {
    let mut z = (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (j as u64).wrapping_add(0xD1B5_4A32_D192_ED03);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

fn m_dot(m: &[f64], a: &[f64], b: &[f64]) -> f64 {
    m.iter().zip(a).zip(b).map(|((&w, &x), &y)| w * x * y).sum()
}

/// The first `opts.k` eigenpairs of the mesh's cotangent Laplacian.
pub fn laplace_eigen(mesh: &Mesh, opts: &EigenOptions) -> Result<LaplaceEigen, SpectralError> {
    laplace_eigen_of(&cotangent_laplacian(mesh), opts)
}

/// The first `opts.k` eigenpairs of a given operator.
pub fn laplace_eigen_of(op: &LaplaceOperator, opts: &EigenOptions) -> Result<LaplaceEigen, SpectralError> {
    let n_all = op.mass.len();
    // Vertices on no face with area have a zero row in L and zero mass: the pencil is singular
    // there. They are left out of the solve and get 0 in every eigenvector.
    let active: Vec<usize> = (0..n_all).filter(|&i| op.mass[i] > 0.0).collect();
    if active.is_empty() {
        return Err(SpectralError::NoArea);
    }
    if opts.k == 0 || opts.k > active.len() {
        return Err(SpectralError::TooFewVertices { wanted: opts.k, available: active.len() });
    }
    let l = if active.len() == n_all { op.stiffness.clone() } else { op.stiffness.restrict(&active) };
    let m: Vec<f64> = active.iter().map(|&i| op.mass[i]).collect();
    let n = active.len();
    let k = opts.k;

    // σ below 0 by a small fraction of the first non-zero eigenvalue, estimated as
    // tr(L) / (tr(M)·n) (tr(L)/tr(M) grows like n/area, λ₁ like 1/area). Not much closer to 0:
    // θ₀ = 1/(0 − σ) would dwarf the other θ, and the projection's rounding (≈ eps·θ₀) would
    // then cap the accuracy of every other pair at eps·λ₁/|σ|.
    let trace_l: f64 = l.diagonal().iter().sum();
    let trace_m: f64 = m.iter().sum();
    let sigma = -1e-3 * (trace_l / (trace_m * n as f64)).max(f64::MIN_POSITIVE);
    let solver = ShiftedSolver::new(&l, &m, sigma)?;

    let block = opts.block.clamp(1, n);
    let cap = opts.max_dim.unwrap_or_else(|| (6 * k).max(k + 300)).clamp(k.min(n), n);
    // Q: the M-orthonormal Krylov basis; Z = A Q (the solves); H = Qᵀ M Z, the projection of A,
    // filled block by block from Z itself (not from the recurrence's coefficients), so it stays
    // exact whatever the orthogonalisation drops or a breakdown replaces.
    let mut q = Mat::<f64>::zeros(n, cap);
    let mut z = Mat::<f64>::zeros(n, cap);
    let mut h = Mat::<f64>::zeros(cap, cap);
    let mut filled = 0usize; // columns of q in use
    let mut blocks: Vec<(usize, usize)> = Vec::new(); // (start, size) of each Lanczos block
    let mut block_solves = 0usize;
    let mut fresh = 0usize; // counter of deterministic fill vectors

    // Start block: hashed pseudo-random columns, M-orthonormalised.
    {
        let w = Mat::<f64>::from_fn(n, block.min(cap), hash_unit);
        let size = append_orthonormal(&mut q, &mut filled, w, &m, &mut fresh, 0);
        blocks.push((0, size));
    }
    let tol = opts.tol;
    let mut est_tol = 0.1 * tol;
    let norm_l = l.norm_inf().max(f64::MIN_POSITIVE);
    loop {
        let &(start, size) = blocks.last().ok_or(SpectralError::NoArea)?;
        let end = filled; // == start + size
                          // Z_j = A Q_j = (L − σM)⁻¹ M Q_j.
        let mut w = Mat::<f64>::from_fn(n, size, |i, j| m[i] * q[(i, start + j)]);
        solver.solve(&mut w);
        block_solves += 1;
        z.as_mut().subcols_mut(start, size).copy_from(w.as_ref());
        // H[:end, block] = Qᵀ M Z_j, mirrored into H[block, :end].
        let c = m_project(&q, end, &m, w.as_ref());
        for j in 0..size {
            for i in 0..end {
                h[(i, start + j)] = c[(i, j)];
                if i < start {
                    h[(start + j, i)] = c[(i, j)];
                }
            }
        }
        // Orthogonalise W against the basis, twice (the second pass removes what rounding left).
        matmul(w.as_mut(), Accum::Add, q.as_ref().subcols(0, end), c.as_ref(), -1.0, Par::Seq);
        let c2 = m_project(&q, end, &m, w.as_ref());
        matmul(w.as_mut(), Accum::Add, q.as_ref().subcols(0, end), c2.as_ref(), -1.0, Par::Seq);
        // The next block, if there is room; its coupling to this one is Q_newᵀ M Z_j.
        let room = cap - filled;
        let added = if room > 0 {
            let w = if size > room { w.as_ref().subcols(0, room).to_owned() } else { w };
            let added = append_orthonormal(&mut q, &mut filled, w, &m, &mut fresh, end);
            if added > 0 {
                let zb = z.as_ref().subcols(start, size).to_owned();
                let qn = q.as_ref().subcols(end, added);
                let mz = Mat::<f64>::from_fn(n, size, |i, j| m[i] * zb[(i, j)]);
                let mut b = Mat::<f64>::zeros(added, size);
                matmul(b.as_mut(), Accum::Replace, qn.transpose(), mz.as_ref(), 1.0, Par::Seq);
                for r in 0..added {
                    for t in 0..size {
                        h[(end + r, start + t)] = b[(r, t)];
                        h[(start + t, end + r)] = b[(r, t)];
                    }
                }
                blocks.push((end, added));
            }
            added
        } else {
            0
        };
        let basis = end; // H[:basis, :basis] is complete
        let exhausted = added == 0;
        if basis < (k + block).min(n) && !exhausted {
            continue;
        }
        if basis < k {
            return Err(SpectralError::NotConverged { converged: 0, wanted: k, dimension: basis });
        }
        // Ritz pairs of the projection.
        let hs = Mat::<f64>::from_fn(basis, basis, |i, j| 0.5 * (h[(i, j)] + h[(j, i)]));
        let evd = hs.self_adjoint_eigen(Side::Lower).map_err(|e| SpectralError::DenseEigen(format!("{e:?}")))?;
        let (theta, s) = (evd.S().column_vector(), evd.U());
        // The k largest θ (the k smallest λ) are the last k columns.
        let wanted: Vec<usize> = (basis - k..basis).rev().collect();
        let converged = wanted
            .iter()
            .filter(|&&c| {
                // ‖B · s_last‖: the Lanczos residual ‖A y − θ y‖_M of Ritz pair c.
                let est = (0..added)
                    .map(|r| (0..size).map(|t| h[(end + r, start + t)] * s[(start + t, c)]).sum::<f64>().powi(2))
                    .sum::<f64>()
                    .sqrt();
                est <= est_tol * theta[c].abs()
            })
            .count();
        if converged == k || exhausted {
            let pairs = ritz_pairs(&q, basis, s, &wanted, &l, &m, norm_l);
            let worst = pairs.iter().map(|p| p.2).fold(0.0, f64::max);
            if worst <= tol {
                return Ok(finish(
                    op,
                    &active,
                    &m,
                    pairs,
                    EigenStats {
                        sigma,
                        factor_nnz: solver.factor_nnz,
                        stiffness_nnz: l.nnz(),
                        krylov_dim: basis,
                        block_solves,
                        max_residual: worst,
                        max_orthogonality_error: 0.0,
                        massless_vertices: n_all - n,
                        degenerate_faces: op.degenerate_faces,
                    },
                ));
            }
            if exhausted {
                return Err(SpectralError::NotConverged {
                    converged: pairs.iter().filter(|p| p.2 <= tol).count(),
                    wanted: k,
                    dimension: basis,
                });
            }
            // The estimate was optimistic: ask more of it and grow on.
            est_tol *= 0.1;
        }
    }
}

/// `Q[:, :end]ᵀ M W`.
fn m_project(q: &Mat<f64>, end: usize, m: &[f64], w: faer::MatRef<'_, f64>) -> Mat<f64> {
    let mw = Mat::<f64>::from_fn(w.nrows(), w.ncols(), |i, j| m[i] * w[(i, j)]);
    let mut c = Mat::<f64>::zeros(end, w.ncols());
    matmul(c.as_mut(), Accum::Replace, q.as_ref().subcols(0, end).transpose(), mw.as_ref(), 1.0, Par::Seq);
    c
}

/// M-orthonormalises the columns of `w` against `q[:, base..filled]` and among themselves,
/// appending them to `q` (the caller has orthogonalised `w` against `q[:, ..base]`). A column
/// that vanishes (the Krylov space closed on it) is replaced by a fresh hashed vector orthogonal
/// to the whole basis. Returns the number of columns appended.
fn append_orthonormal(
    q: &mut Mat<f64>,
    filled: &mut usize,
    w: Mat<f64>,
    m: &[f64],
    fresh: &mut usize,
    base: usize,
) -> usize {
    let n = q.nrows();
    let mut added = 0usize;
    let orthogonalise = |q: &Mat<f64>, v: &mut [f64], from: usize, to: usize| {
        for j in from..to {
            let col = q.col_as_slice(j);
            let d = m_dot(m, col, v);
            for (x, &y) in v.iter_mut().zip(col) {
                *x -= d * y;
            }
        }
    };
    for c in 0..w.ncols() {
        if *filled >= q.ncols() {
            break;
        }
        let mut v: Vec<f64> = (0..n).map(|i| w[(i, c)]).collect();
        let norm0 = m_dot(m, &v, &v).sqrt();
        orthogonalise(q, &mut v, base, *filled);
        orthogonalise(q, &mut v, base, *filled);
        let mut norm = m_dot(m, &v, &v).sqrt();
        // Heavy cancellation leaves rounding noise of relative size eps/ρ in the direction: one
        // more pass against everything restores orthogonality.
        if norm < 1e-3 * norm0 {
            orthogonalise(q, &mut v, 0, *filled);
            norm = m_dot(m, &v, &v).sqrt();
        }
        // NaN (a zero start column) counts as a breakdown too.
        if norm.partial_cmp(&(1e-12 * norm0)) != Some(std::cmp::Ordering::Greater) {
            // Breakdown: a fresh deterministic direction, orthogonal to everything so far.
            let mut ok = false;
            for _ in 0..4 {
                *fresh += 1;
                v = (0..n).map(|i| hash_unit(i, 1_000_003 + *fresh)).collect();
                let n0 = m_dot(m, &v, &v).sqrt();
                for _ in 0..3 {
                    orthogonalise(q, &mut v, 0, *filled);
                }
                norm = m_dot(m, &v, &v).sqrt();
                if norm > 1e-6 * n0 {
                    ok = true;
                    break;
                }
            }
            if !ok {
                break; // the basis spans the whole space
            }
        }
        let dst = q.col_as_slice_mut(*filled);
        for (d, x) in dst.iter_mut().zip(&v) {
            *d = x / norm;
        }
        *filled += 1;
        added += 1;
    }
    added
}

/// Ritz vectors of columns `wanted` of `s`, as (λ, vector, relative residual), sorted by λ.
fn ritz_pairs(
    q: &Mat<f64>,
    basis: usize,
    s: faer::MatRef<'_, f64>,
    wanted: &[usize],
    l: &SymmetricCsr,
    m: &[f64],
    norm_l: f64,
) -> Vec<(f64, Vec<f64>, f64)> {
    let n = q.nrows();
    let sk = Mat::<f64>::from_fn(basis, wanted.len(), |i, j| s[(i, wanted[j])]);
    let mut y = Mat::<f64>::zeros(n, wanted.len());
    matmul(y.as_mut(), Accum::Replace, q.as_ref().subcols(0, basis), sk.as_ref(), 1.0, Par::Seq);
    let mut pairs: Vec<(f64, Vec<f64>, f64)> = (0..wanted.len())
        .map(|j| {
            let mut v = y.col_as_slice(j).to_vec();
            let mnorm = m_dot(m, &v, &v).sqrt();
            v.iter_mut().for_each(|x| *x /= mnorm);
            let mut lv = vec![0.0; n];
            l.mul_vec(&v, &mut lv);
            let lambda = v.iter().zip(&lv).map(|(a, b)| a * b).sum::<f64>();
            let r = lv.iter().zip(&v).zip(m).map(|((&a, &x), &w)| (a - lambda * w * x).powi(2)).sum::<f64>().sqrt();
            let vnorm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            (lambda, v, r / (norm_l * vnorm))
        })
        .collect();
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    pairs
}

/// Scatters the pairs back to all vertices, fixes signs, measures M-orthonormality.
fn finish(
    op: &LaplaceOperator,
    active: &[usize],
    m: &[f64],
    pairs: Vec<(f64, Vec<f64>, f64)>,
    mut stats: EigenStats,
) -> LaplaceEigen {
    let n_all = op.mass.len();
    let k = pairs.len();
    let mut vectors = vec![0.0; n_all * k];
    let mut values = Vec::with_capacity(k);
    let mut sub: Vec<Vec<f64>> = Vec::with_capacity(k);
    for (j, (lambda, mut v, _)) in pairs.into_iter().enumerate() {
        let mut best = 0usize;
        for (i, x) in v.iter().enumerate() {
            if x.abs() > v[best].abs() {
                best = i;
            }
        }
        if v[best] < 0.0 {
            v.iter_mut().for_each(|x| *x = -*x);
        }
        for (&i, &x) in active.iter().zip(&v) {
            vectors[j * n_all + i] = x;
        }
        values.push(lambda);
        sub.push(v);
    }
    let mut worst = 0.0f64;
    for a in 0..k {
        for b in a..k {
            let d = m_dot(m, &sub[a], &sub[b]) - if a == b { 1.0 } else { 0.0 };
            worst = worst.max(d.abs());
        }
    }
    stats.max_orthogonality_error = worst;
    LaplaceEigen { n: n_all, values, vectors, mass: op.mass.clone(), stats }
}

/// `(L − σM)⁻¹` through faer's sparse Cholesky (AMD ordering, supernodal when it pays).
struct ShiftedSolver {
    llt: faer::sparse::linalg::solvers::Llt<usize, f64>,
    factor_nnz: usize,
}

impl ShiftedSolver {
    fn new(l: &SymmetricCsr, m: &[f64], sigma: f64) -> Result<Self, SpectralError> {
        let n = l.n();
        let fail = |message: String| SpectralError::Factorization { sigma, message };
        // The symbolic analysis again, for the factor's size (cheap next to the numeric part).
        let symbolic = SymbolicSparseColMatRef::new_checked(n, n, l.row_ptr(), None, l.col_idx());
        let factor_nnz = factorize_symbolic_cholesky(symbolic, Side::Lower, SymmetricOrdering::Amd, Default::default())
            .map_err(|e| fail(format!("{e:?}")))?
            .len_val();
        let shift: Vec<f64> = m.iter().map(|&mi| -sigma * mi).collect();
        let llt = l.cholesky_plus_diagonal(&shift).map_err(fail)?;
        Ok(Self { llt, factor_nnz })
    }

    fn solve(&self, rhs: &mut Mat<f64>) {
        self.llt.solve_in_place(rhs.as_mut());
    }
}

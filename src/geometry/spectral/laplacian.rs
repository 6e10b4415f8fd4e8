//! The cotangent Laplacian (stiffness) and the lumped mass of a triangle mesh.
//!
//! Convention: positive semi-definite, `L_ij = −(cot α_ij + cot β_ij)/2` for an edge ij (α, β
//! the angles opposite it), `L_ii = −Σ_j L_ij`; mass `M_ii` = one third of the area of the faces
//! around i (barycentric lumping). Then `L φ = λ M φ` has λ ≥ 0, λ₀ = 0 on constants, and
//! `φᵀ L φ = ∫ |∇φ|²` for piecewise-linear φ. Faces with no area (repeated index, collinear
//! corners) contribute nothing to either matrix: their cotangents are infinite or undefined.

use crate::mesh::Mesh;

/// A face counts as degenerate when twice its area is below this fraction of the sum of its
/// squared edge lengths (a scale-free test: a needle with angles near 0 and π still counts).
const DEGENERATE_REL: f64 = 1e-12;

/// A symmetric sparse matrix with both triangles stored, rows sorted by column. Row i is also
/// column i, so the same arrays are a compressed-column matrix.
#[derive(Debug, Clone, PartialEq)]
pub struct SymmetricCsr {
    n: usize,
    ptr: Vec<usize>,
    idx: Vec<usize>,
    val: Vec<f64>,
}

impl SymmetricCsr {
    /// Builds the matrix from (i, j, v) entries, summing duplicates. Each entry is taken as given:
    /// the caller supplies both (i, j) and (j, i).
    pub(crate) fn from_entries(n: usize, mut entries: Vec<(usize, usize, f64)>) -> Self {
        entries.sort_unstable_by_key(|e| (e.0, e.1));
        let mut ptr = vec![0usize; n + 1];
        let mut idx = Vec::with_capacity(entries.len());
        let mut val: Vec<f64> = Vec::with_capacity(entries.len());
        let mut last: Option<(usize, usize)> = None;
        for (i, j, v) in entries {
            if last == Some((i, j)) {
                if let Some(x) = val.last_mut() {
                    *x += v;
                }
                continue;
            }
            last = Some((i, j));
            idx.push(j);
            val.push(v);
            ptr[i + 1] += 1;
        }
        for i in 0..n {
            ptr[i + 1] += ptr[i];
        }
        Self { n, ptr, idx, val }
    }

    /// Order of the matrix.
    pub fn n(&self) -> usize {
        self.n
    }
    /// Stored entries (both triangles).
    pub fn nnz(&self) -> usize {
        self.idx.len()
    }
    /// Row pointers, `(n + 1)`.
    pub fn row_ptr(&self) -> &[usize] {
        &self.ptr
    }
    /// Column indices, row by row, sorted within a row.
    pub fn col_idx(&self) -> &[usize] {
        &self.idx
    }
    /// Values, aligned with [`Self::col_idx`].
    pub fn values(&self) -> &[f64] {
        &self.val
    }
    /// Row i as (columns, values).
    pub fn row(&self, i: usize) -> (&[usize], &[f64]) {
        let (a, b) = (self.ptr[i], self.ptr[i + 1]);
        (&self.idx[a..b], &self.val[a..b])
    }
    /// Entry (i, j), zero when not stored.
    pub fn get(&self, i: usize, j: usize) -> f64 {
        let (c, v) = self.row(i);
        c.binary_search(&j).map_or(0.0, |k| v[k])
    }
    /// The diagonal.
    pub fn diagonal(&self) -> Vec<f64> {
        (0..self.n).map(|i| self.get(i, i)).collect()
    }
    /// `y = A x`.
    pub fn mul_vec(&self, x: &[f64], y: &mut [f64]) {
        for (i, yi) in y.iter_mut().enumerate().take(self.n) {
            let (c, v) = self.row(i);
            *yi = c.iter().zip(v).map(|(&j, &a)| a * x[j]).sum();
        }
    }
    /// Largest absolute row sum (the ∞-norm, an upper bound of the spectral norm).
    pub fn norm_inf(&self) -> f64 {
        (0..self.n).map(|i| self.row(i).1.iter().map(|v| v.abs()).sum::<f64>()).fold(0.0, f64::max)
    }
    /// The sparse Cholesky factor of `self + diag(add)` (faer: AMD ordering, supernodal when it
    /// pays). Every diagonal entry must be stored (the Laplacians here store all of them, zeros
    /// included). Errors carry faer's message: the shifted matrix is not positive definite.
    pub fn cholesky_plus_diagonal(
        &self,
        add: &[f64],
    ) -> Result<faer::sparse::linalg::solvers::Llt<usize, f64>, String> {
        use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
        if add.len() != self.n {
            return Err(format!("diagonal of {} entries for a matrix of order {}", add.len(), self.n));
        }
        let mut val = self.val.clone();
        for (i, &a) in add.iter().enumerate() {
            let (c, _) = self.row(i);
            let k = c.binary_search(&i).map_err(|_| format!("diagonal entry {i} not stored"))?;
            val[self.ptr[i] + k] += a;
        }
        // Symmetric with both triangles stored: the rows are the columns.
        let symbolic = SymbolicSparseColMatRef::new_checked(self.n, self.n, &self.ptr, None, &self.idx);
        SparseColMatRef::new(symbolic, &val).sp_cholesky(faer::Side::Lower).map_err(|e| format!("{e:?}"))
    }

    /// The principal sub-matrix on `keep` (sorted, distinct), renumbered 0..keep.len().
    pub fn restrict(&self, keep: &[usize]) -> Self {
        let mut new_of = vec![usize::MAX; self.n];
        for (k, &i) in keep.iter().enumerate() {
            new_of[i] = k;
        }
        let mut entries = Vec::new();
        for (k, &i) in keep.iter().enumerate() {
            let (c, v) = self.row(i);
            for (&j, &a) in c.iter().zip(v) {
                if new_of[j] != usize::MAX {
                    entries.push((k, new_of[j], a));
                }
            }
        }
        Self::from_entries(keep.len(), entries)
    }
}

/// Stiffness and lumped mass of a mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct LaplaceOperator {
    /// Cotangent stiffness L (positive semi-definite).
    pub stiffness: SymmetricCsr,
    /// Lumped (diagonal) mass, `(n_vertices)`; zero at vertices on no face with area.
    pub mass: Vec<f64>,
    /// Faces skipped for having no area.
    pub degenerate_faces: usize,
}

/// The cotangent Laplacian and lumped mass of `mesh`. Never fails: a mesh without area gives
/// zero matrices (the eigen solver reports that).
pub fn cotangent_laplacian(mesh: &Mesh) -> LaplaceOperator {
    let n = mesh.n_vertices();
    let mut mass = vec![0.0; n];
    let mut entries: Vec<(usize, usize, f64)> = Vec::with_capacity(12 * mesh.n_faces() + n);
    let mut diag = vec![0.0; n];
    let mut degenerate = 0usize;
    for (f, tri) in mesh.faces().iter().enumerate() {
        let p = mesh.triangle(f);
        let corners = [tri[0] as usize, tri[1] as usize, tri[2] as usize];
        let e = [p[2] - p[1], p[0] - p[2], p[1] - p[0]]; // e[k] is opposite corner k
        let twice_area = e[1].cross(&e[2]).norm();
        let scale: f64 = e.iter().map(|v| v.norm_squared()).sum();
        if corners[0] == corners[1]
            || corners[1] == corners[2]
            || corners[0] == corners[2]
            || twice_area.partial_cmp(&(DEGENERATE_REL * scale)) != Some(std::cmp::Ordering::Greater)
        {
            degenerate += 1;
            continue;
        }
        for k in 0..3 {
            // cot of the angle at corner k = (u·v)/|u×v| with u, v the edges leaving k.
            let (u, v) = (-e[(k + 2) % 3], e[(k + 1) % 3]);
            let half_cot = 0.5 * u.dot(&v) / twice_area;
            let (i, j) = (corners[(k + 1) % 3], corners[(k + 2) % 3]);
            entries.push((i, j, -half_cot));
            entries.push((j, i, -half_cot));
            diag[i] += half_cot;
            diag[j] += half_cot;
        }
        for &c in &corners {
            mass[c] += twice_area / 6.0;
        }
    }
    entries.extend(diag.iter().enumerate().map(|(i, &d)| (i, i, d)));
    LaplaceOperator { stiffness: SymmetricCsr::from_entries(n, entries), mass, degenerate_faces: degenerate }
}

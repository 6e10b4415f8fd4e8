//! ZoomOut (Melzi et al. 2019): refine a point-to-point map by alternating between a functional
//! map of growing size and the point map it induces.
//!
//! Conventions (as pyFM): shape 1 is the target X, shape 2 the source Y; the map is
//! `p2p_21[y] = x` (one target vertex per source vertex, the map-file direction). For each k of
//! the schedule: `C = Φ₂[:, :k]ᵀ M₂ Φ₁[p2p_21, :k]` (k × k, maps X-coefficients to
//! Y-coefficients), then `p2p_21[y] = argmin_x ‖Φ₂[y, :k] − (Φ₁[:, :k] Cᵀ)[x]‖₂`: the target's
//! rows carried into the source's basis by C, the paper's nearest-neighbour step.
//!
//! The nearest neighbours are brute force, as ‖b‖² − 2a·b (‖a‖² is the same for every candidate)
//! from GEMMs over blocks of source rows in parallel: a k-d tree is no help in 20–100
//! dimensions. Ties go to the smallest target index. Cost per step ≈ 2·n_X·n_Y·k flops.

use std::time::Instant;

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatRef, Par};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::eigen::LaplaceEigen;
use super::SpectralError;

fn default_k_init() -> usize {
    20
}
fn default_k_final() -> usize {
    100
}
fn default_step() -> usize {
    5
}

/// The sizes k of the functional maps, `k_init, k_init + step, …, k_final`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZoomOutSchedule {
    /// First size (default 20).
    #[serde(default = "default_k_init")]
    pub k_init: usize,
    /// Last size (default 100); the eigenpairs computed per shape.
    #[serde(default = "default_k_final")]
    pub k_final: usize,
    /// Increment (default 5).
    #[serde(default = "default_step")]
    pub step: usize,
    /// Fast ZoomOut (the paper's §4.3 speed-up, pyFM's `subsample`): run the steps on this many
    /// farthest-point samples of each shape, the functional map fitted by least squares on the
    /// samples, and only the last step's nearest neighbours at full resolution. `None` (default):
    /// every step on every vertex.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub subsample: Option<usize>,
}

impl Default for ZoomOutSchedule {
    fn default() -> Self {
        Self { k_init: default_k_init(), k_final: default_k_final(), step: default_step(), subsample: None }
    }
}

impl ZoomOutSchedule {
    /// Checks `1 ≤ k_init ≤ k_final`, `step ≥ 1` and that the steps land on k_final.
    pub fn validate(&self) -> Result<(), SpectralError> {
        let bad = |m: String| Err(SpectralError::Schedule(m));
        if self.k_init == 0 || self.k_init > self.k_final {
            return bad(format!("need 1 <= k_init ({}) <= k_final ({})", self.k_init, self.k_final));
        }
        if self.step == 0 {
            return bad("step must be at least 1".into());
        }
        if let Some(m) = self.subsample {
            if m < self.k_final {
                return bad(format!("subsample ({m}) must be at least k_final ({})", self.k_final));
            }
        }
        if !(self.k_final - self.k_init).is_multiple_of(self.step) {
            return bad(format!(
                "k_final - k_init ({}) is not a multiple of step ({})",
                self.k_final - self.k_init,
                self.step
            ));
        }
        Ok(())
    }

    /// The sizes, in order.
    pub fn dims(&self) -> Vec<usize> {
        (self.k_init..=self.k_final).step_by(self.step.max(1)).collect()
    }
}

/// What a ZoomOut run did.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ZoomOutStats {
    /// Steps run.
    pub iterations: usize,
    /// Floating-point operations (multiply-adds counted as 2), all steps.
    pub flops: f64,
    /// Wall time.
    pub seconds: f64,
    /// Source vertices whose target changed from the initial map.
    pub changed: usize,
}

/// Source rows per GEMM block of the nearest-neighbour search.
const BLOCK_ROWS: usize = 128;
/// Target rows per GEMM block: 256 × 128 f64 products (256 KiB) stay in L2 while scanned.
const BLOCK_POINTS: usize = 256;

/// The checks both ZoomOut variants make: a valid schedule, one initial target vertex per source
/// vertex (each in range), and at least `k_final` well-formed eigenpairs on each shape.
fn check_inputs(
    target: &LaplaceEigen,
    source: &LaplaceEigen,
    init: &[u32],
    schedule: &ZoomOutSchedule,
) -> Result<(), SpectralError> {
    schedule.validate()?;
    let (n1, n2) = (target.n, source.n);
    if init.len() != n2 {
        return Err(SpectralError::Size {
            what: "initial map (source vertices)".into(),
            expected: n2,
            got: init.len(),
        });
    }
    if let Some(&bad) = init.iter().find(|&&x| x as usize >= n1) {
        return Err(SpectralError::Size {
            what: "initial map entry (target vertices)".into(),
            expected: n1,
            got: bad as usize,
        });
    }
    for (e, what) in [(target, "target eigenpairs"), (source, "source eigenpairs")] {
        if e.k() < schedule.k_final {
            return Err(SpectralError::Size { what: what.into(), expected: schedule.k_final, got: e.k() });
        }
        if e.vectors.len() != e.n * e.k() || e.mass.len() != e.n {
            return Err(SpectralError::Size {
                what: format!("{what} (n·k)"),
                expected: e.n * e.k(),
                got: e.vectors.len(),
            });
        }
    }
    Ok(())
}

/// Refines `init` (`p2p_21`: source Y vertex → target X vertex) with ZoomOut. `target` holds
/// the eigenpairs of X (shape 1), `source` those of Y (shape 2), each with at least `k_final`.
pub fn zoomout(
    target: &LaplaceEigen,
    source: &LaplaceEigen,
    init: &[u32],
    schedule: &ZoomOutSchedule,
) -> Result<(Vec<u32>, ZoomOutStats), SpectralError> {
    check_inputs(target, source, init, schedule)?;
    let (n1, n2) = (target.n, source.n);
    let start = Instant::now();
    let mut p2p: Vec<u32> = init.to_vec();
    let mut flops = 0.0;
    let dims = schedule.dims();
    for &k in &dims {
        // Column-major (n, k) views of the first k eigenvectors.
        let phi1 = MatRef::from_column_major_slice(&target.vectors[..n1 * k], n1, k);
        let phi2 = MatRef::from_column_major_slice(&source.vectors[..n2 * k], n2, k);
        let pulled = Mat::<f64>::from_fn(n2, k, |y, b| source.mass[y] * phi1[(p2p[y] as usize, b)]);
        let mut c = Mat::<f64>::zeros(k, k);
        matmul(c.as_mut(), Accum::Replace, phi2.transpose(), pulled.as_ref(), 1.0, Par::Seq);
        // Target rows mapped into the source's basis, Φ₁C^T, against the source rows Φ₂ (the
        // paper's and pyFM's default). The other way round, Φ₂C against Φ₁, is the same for an
        // orthogonal C but far worse from a rough start, where C is not: on 12 FAUST_r pairs from
        // nearest neighbours, 17.03 against 13.99 (×100).
        let mut emb = Mat::<f64>::zeros(n1, k);
        matmul(emb.as_mut(), Accum::Replace, phi1, c.transpose(), 1.0, Par::Seq);
        p2p = nearest_rows(emb.as_ref(), phi2);
        flops += 4.0 * (n2 * k * k) as f64 + 2.0 * (n1 * n2 * k) as f64;
    }
    let changed = p2p.iter().zip(init).filter(|(a, b)| a != b).count();
    Ok((p2p, ZoomOutStats { iterations: dims.len(), flops, seconds: start.elapsed().as_secs_f64(), changed }))
}

/// Fast ZoomOut: the steps on the samples `target_samples` of X and `source_samples` of Y
/// (vertex indices, e.g. [`crate::geometry::farthest::farthest_vertices`]), the last step's
/// nearest neighbours on every vertex. At each size k, `C = argmin ‖Φ₂[S₂] C − Φ₁[p2p(S₂)]‖`
/// (least squares on the samples, as pyFM), then each source sample's target among the target
/// samples. With m samples a step costs ≈ 2·m²·k flops instead of 2·n_X·n_Y·k.
pub fn zoomout_sampled(
    target: &LaplaceEigen,
    source: &LaplaceEigen,
    init: &[u32],
    schedule: &ZoomOutSchedule,
    target_samples: &[u32],
    source_samples: &[u32],
) -> Result<(Vec<u32>, ZoomOutStats), SpectralError> {
    check_inputs(target, source, init, schedule)?;
    let (n1, n2) = (target.n, source.n);
    for (samples, n, what) in [(target_samples, n1, "target samples"), (source_samples, n2, "source samples")] {
        if samples.len() < schedule.k_final || samples.iter().any(|&i| i as usize >= n) {
            return Err(SpectralError::Size {
                what: what.into(),
                expected: schedule.k_final.max(1),
                got: samples.len(),
            });
        }
    }
    let start = Instant::now();
    let (m1, m2) = (target_samples.len(), source_samples.len());
    // Target vertex of each source sample.
    let mut sub: Vec<u32> = source_samples.iter().map(|&y| init[y as usize]).collect();
    let mut flops = 0.0;
    let dims = schedule.dims();
    let mut out = Vec::new();
    for (step, &k) in dims.iter().enumerate() {
        let phi1 = MatRef::from_column_major_slice(&target.vectors[..n1 * k], n1, k);
        let phi2 = MatRef::from_column_major_slice(&source.vectors[..n2 * k], n2, k);
        let a = Mat::<f64>::from_fn(m2, k, |i, b| phi2[(source_samples[i] as usize, b)]);
        let rhs = Mat::<f64>::from_fn(m2, k, |i, b| phi1[(sub[i] as usize, b)]);
        let c = least_squares(a.as_ref(), rhs.as_ref())?;
        flops += 4.0 * (m2 * k * k) as f64 + (k * k * k) as f64;
        if step + 1 < dims.len() {
            let t = Mat::<f64>::from_fn(m1, k, |j, b| phi1[(target_samples[j] as usize, b)]);
            let mut emb = Mat::<f64>::zeros(m1, k);
            matmul(emb.as_mut(), Accum::Replace, t.as_ref(), c.transpose(), 1.0, Par::Seq);
            sub = nearest_rows(emb.as_ref(), a.as_ref()).into_iter().map(|j| target_samples[j as usize]).collect();
            flops += 2.0 * (m1 * k * k) as f64 + 2.0 * (m1 * m2 * k) as f64;
        } else {
            let mut emb = Mat::<f64>::zeros(n1, k);
            matmul(emb.as_mut(), Accum::Replace, phi1, c.transpose(), 1.0, Par::Seq);
            out = nearest_rows(emb.as_ref(), phi2);
            flops += 2.0 * (n1 * k * k) as f64 + 2.0 * (n1 * n2 * k) as f64;
        }
    }
    let changed = out.iter().zip(init).filter(|(a, b)| a != b).count();
    Ok((out, ZoomOutStats { iterations: dims.len(), flops, seconds: start.elapsed().as_secs_f64(), changed }))
}

/// `argmin_C ‖A C − B‖_F` through the normal equations `(AᵀA) C = AᵀB` (A: m × k with m ≫ k
/// well-spread samples of orthogonal eigenvectors, so AᵀA is well conditioned), by Cholesky.
fn least_squares(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Result<Mat<f64>, SpectralError> {
    let k = a.ncols();
    let mut g = Mat::<f64>::zeros(k, k);
    matmul(g.as_mut(), Accum::Replace, a.transpose(), a, 1.0, Par::Seq);
    let mut r = Mat::<f64>::zeros(k, b.ncols());
    matmul(r.as_mut(), Accum::Replace, a.transpose(), b, 1.0, Par::Seq);
    let g = nalgebra::DMatrix::from_fn(k, k, |i, j| g[(i, j)]);
    let r = nalgebra::DMatrix::from_fn(k, b.ncols(), |i, j| r[(i, j)]);
    let chol = g.cholesky().ok_or_else(|| {
        SpectralError::Schedule(
            "the samples do not determine the functional map (singular normal equations): use more samples".into(),
        )
    })?;
    let c = chol.solve(&r);
    Ok(Mat::from_fn(k, b.ncols(), |i, j| c[(i, j)]))
}

/// For each row of `queries` (n_q, k), the index of the nearest row of `points` (n_p, k);
/// smallest index on ties.
///
/// In f64: f32 products are faster (benches/README.md) but flip enough near-ties for the flips to
/// grow over the iterations (98.6 % agreement with the f64 numpy reference on FAUST_r 082 → 085).
pub fn nearest_rows(points: MatRef<'_, f64>, queries: MatRef<'_, f64>) -> Vec<u32> {
    let (np, nq) = (points.nrows(), queries.nrows());
    let sq: Vec<f64> = (0..np).map(|x| (0..points.ncols()).map(|b| points[(x, b)].powi(2)).sum()).collect();
    let starts: Vec<usize> = (0..nq).step_by(BLOCK_ROWS).collect();
    let parts: Vec<Vec<u32>> = starts
        .par_iter()
        .map(|&s| {
            let rows = BLOCK_ROWS.min(nq - s);
            let qt = queries.subrows(s, rows).transpose();
            let mut best = vec![(f64::INFINITY, 0usize); rows];
            // G = P_b Qᵀ (points of one block × these queries): column j holds a·b for query
            // s + j, contiguous; blocks of points keep G in cache while it is scanned.
            let mut g = Mat::<f64>::zeros(BLOCK_POINTS.min(np), rows);
            for p0 in (0..np).step_by(BLOCK_POINTS) {
                let len = BLOCK_POINTS.min(np - p0);
                matmul(g.as_mut().subrows_mut(0, len), Accum::Replace, points.subrows(p0, len), qt, 1.0, Par::Seq);
                let sqb = &sq[p0..p0 + len];
                for (j, b) in best.iter_mut().enumerate() {
                    let col = &g.col_as_slice(j)[..len];
                    // The block's minimum first (a branch-free loop the compiler vectorises),
                    // then its first position only when it beats the best so far: blocks are
                    // scanned in increasing order and only a strictly smaller distance
                    // replaces, so ties keep the smallest index.
                    let mut low = f64::INFINITY;
                    for (&dot, &s2) in col.iter().zip(sqb) {
                        let d = s2 - 2.0 * dot;
                        low = if d < low { d } else { low };
                    }
                    if low < b.0 {
                        let at = col.iter().zip(sqb).position(|(&dot, &s2)| s2 - 2.0 * dot == low).unwrap_or(0);
                        *b = (low, p0 + at);
                    }
                }
            }
            best.into_iter().map(|b| b.1 as u32).collect()
        })
        .collect();
    parts.concat()
}

//! As-rigid-as-possible deformation of a mesh towards target positions, and the frames between
//! the mesh and that deformation.
//!
//! **Fit** (Sorkine & Alexa, *As-Rigid-As-Possible Surface Modeling*, SGP 2007: local–global,
//! one rotation per vertex cell, cotangent weights): the pose V and rotations R minimising
//!
//! E(V, R) = ¼ Σ_i Σ_{j∈N(i)} w_ij ‖(v_i − v_j) − R_i (x_i − x_j)‖² + ½ c Σ_i m_i ‖v_i − p_i‖²
//!
//! with X the rest positions, P the targets, w the cotangent weights (negative ones clamped to 0,
//! which keeps every local step a best rotation and the system positive definite), m the lumped
//! mass and c = `weight` / area. With that c the balance does not depend on the mesh's scale:
//! a uniform strain ε costs ε²·area, a uniform miss d of the targets ½·weight·d². The local step
//! is the best rotation of each cell (a 3×3 SVD), the global step one solve with the fixed matrix
//! L + cM, factored once; neither step raises E. The iteration is Anderson-accelerated (the plain
//! step converges slowly on large motions), an extrapolation being kept only when it lowers E, so
//! E still falls monotonically.
//!
//! **Frames** (rotation interpolation: Alexa, Cohen-Or & Levin, *As-Rigid-As-Possible Shape
//! Interpolation*, SIGGRAPH 2000; Xu et al., *Poisson Shape Interpolation*, 2005): the fitted
//! rotations as axis–angle vectors ω_i, chosen on a consistent branch over the mesh, give
//! R_i(t) = exp(t ω_i); the pose whose edges best follow R(t) is a Poisson solve with L, its mass
//! centroid moved along the straight line, and the fit's non-rigid rest (V minus the Poisson pose
//! of its own rotations) is added in proportion to t. So frame 0 is X and frame 1 the fit, both
//! exactly, and a rigid motion gives rigid frames: the rotations are interpolated, never the
//! positions, which is why these frames do not shrink the way a straight line between the
//! positions does.

use faer::linalg::solvers::Solve;
use faer::Mat;
use nalgebra::Rotation3;

use crate::geometry::spectral::{cotangent_laplacian, SymmetricCsr};
use crate::math::{Mat3, Vec3};
use crate::mesh::Mesh;

/// Iterates that Anderson acceleration combines (Peng et al. 2018 use 5–6 for local–global
/// solvers).
const ANDERSON_WINDOW: usize = 5;

/// Relative weight of the mass term that fixes the frames' translation (the Poisson system is
/// singular on constants): small enough to move nothing else measurably.
const FRAME_ANCHOR: f64 = 1e-6;

/// Parameters of [`arap_fit`] (TOML: `{ weight = 50, max_iterations = 300, tolerance = 1e-5 }`,
/// each optional).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ArapOptions {
    /// Weight of the targets against rigidity, free of scale (c = weight / area).
    pub weight: f64,
    /// Local–global iterations at most.
    pub max_iterations: usize,
    /// Stop when a plain local–global step would move no vertex by more than this fraction of
    /// √area.
    pub tolerance: f64,
}

impl ArapOptions {
    /// Why these options cannot run, if they cannot: the weight must be positive and finite,
    /// the tolerance finite and non-negative.
    pub fn validate(&self) -> Result<(), String> {
        if self.weight.is_finite() && self.weight > 0.0 && self.tolerance.is_finite() && self.tolerance >= 0.0 {
            Ok(())
        } else {
            Err(format!(
                "arap.weight ({}) must be positive and arap.tolerance ({}) non-negative",
                self.weight, self.tolerance
            ))
        }
    }
}

impl Default for ArapOptions {
    fn default() -> Self {
        Self { weight: 50.0, max_iterations: 300, tolerance: 1e-5 }
    }
}

/// What can go wrong in the fit.
#[derive(Debug, thiserror::Error)]
pub enum ArapError {
    /// Targets and vertices do not pair up.
    #[error("{targets} targets for {vertices} vertices")]
    Size {
        /// Targets given.
        targets: usize,
        /// Vertices of the mesh.
        vertices: usize,
    },
    /// A target or a parameter is not a finite number (or the weight is not positive).
    #[error("{0}")]
    Invalid(String),
    /// The mesh has no face with area.
    #[error("the mesh has no face with positive area")]
    NoArea,
    /// faer's sparse Cholesky failed.
    #[error("sparse Cholesky failed: {0}")]
    Factorization(String),
}

/// How a fit went.
#[derive(Debug, Clone, PartialEq)]
pub struct ArapStats {
    /// Local–global iterations run.
    pub iterations: usize,
    /// Whether the tolerance was met before `max_iterations`.
    pub converged: bool,
    /// E(V, R(V)) of the iterate after each iteration (non-increasing up to rounding).
    pub energies: Vec<f64>,
}

/// A fitted deformation and what its frames need.
pub struct ArapFit {
    rest: Vec<Vec3>,
    fitted: Vec<Vec3>,
    weights: SymmetricCsr,
    mass: Vec<f64>,
    anchor: f64,
    /// Axis–angle of each cell's rotation, on one branch over the mesh.
    log_rotations: Vec<Vec3>,
    /// The fit minus the Poisson pose of its own rotations: what the frames add in proportion to t.
    residual: Vec<Vec3>,
    /// Factor of L + anchor·M.
    frames: faer::sparse::linalg::solvers::Llt<usize, f64>,
    /// How the fit went.
    pub stats: ArapStats,
}

impl std::fmt::Debug for ArapFit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ArapFit").field("vertices", &self.rest.len()).field("stats", &self.stats).finish()
    }
}

/// Cotangent edge weights, negative ones clamped to 0, as a Laplacian with every diagonal stored.
fn clamped_weights(mesh: &Mesh) -> (SymmetricCsr, Vec<f64>) {
    let op = cotangent_laplacian(mesh);
    let l = &op.stiffness;
    let n = l.n();
    let mut entries = Vec::with_capacity(l.nnz());
    for i in 0..n {
        let (cols, vals) = l.row(i);
        let mut diag = 0.0;
        for (&j, &v) in cols.iter().zip(vals) {
            if j != i {
                let w = (-v).max(0.0);
                entries.push((i, j, -w));
                diag += w;
            }
        }
        entries.push((i, i, diag));
    }
    (SymmetricCsr::from_entries(n, entries), op.mass)
}

/// b_i = ½ Σ_j w_ij (R_i + R_j)(x_i − x_j): the right-hand side of the global step.
fn rotated_edges(weights: &SymmetricCsr, rest: &[Vec3], rot: &[Mat3]) -> Vec<Vec3> {
    (0..rest.len())
        .map(|i| {
            let (cols, vals) = weights.row(i);
            cols.iter()
                .zip(vals)
                .filter(|(&j, _)| j != i)
                .fold(Vec3::zeros(), |acc, (&j, &v)| acc + (rot[i] + rot[j]) * (rest[i] - rest[j]) * (-0.5 * v))
        })
        .collect()
}

/// The best rotation of every cell for the pose `v` (the local step).
fn best_rotations(weights: &SymmetricCsr, rest: &[Vec3], v: &[Vec3]) -> Vec<Mat3> {
    (0..rest.len())
        .map(|i| {
            let (cols, vals) = weights.row(i);
            let s = cols
                .iter()
                .zip(vals)
                .filter(|(&j, _)| j != i)
                .fold(Mat3::zeros(), |acc, (&j, &w)| acc + (rest[i] - rest[j]) * (v[i] - v[j]).transpose() * (-w));
            closest_rotation(&s)
        })
        .collect()
}

/// argmax_R tr(R S) over rotations: V Uᵀ from S = U Σ Vᵀ, the column of U of the smallest
/// singular value flipped when that would be a reflection. The SVD is nalgebra's general
/// (Golub–Kahan) one on a dynamic matrix: its fixed-size 3×3 path works on SᵀS and loses the
/// singular vectors when two singular values are close, which made local steps raise the energy.
fn closest_rotation(s: &Mat3) -> Mat3 {
    let svd = nalgebra::DMatrix::from_column_slice(3, 3, s.as_slice()).svd(true, true);
    let (Some(u), Some(vt)) = (svd.u, svd.v_t) else { return Mat3::identity() };
    let mut u = Mat3::from_column_slice(u.as_slice());
    let vt = Mat3::from_column_slice(vt.as_slice());
    let mut r = vt.transpose() * u.transpose();
    if r.determinant() < 0.0 {
        let k = svd.singular_values.imin();
        u.column_mut(k).neg_mut();
        r = vt.transpose() * u.transpose();
    }
    r
}

fn energy(weights: &SymmetricCsr, mass: &[f64], c: f64, rest: &[Vec3], v: &[Vec3], rot: &[Mat3], p: &[Vec3]) -> f64 {
    let mut e = 0.0;
    for i in 0..rest.len() {
        let (cols, vals) = weights.row(i);
        for (&j, &w) in cols.iter().zip(vals) {
            if j != i {
                e += 0.25 * (-w) * ((v[i] - v[j]) - rot[i] * (rest[i] - rest[j])).norm_squared();
            }
        }
        e += 0.5 * c * mass[i] * (v[i] - p[i]).norm_squared();
    }
    e
}

fn solve(llt: &faer::sparse::linalg::solvers::Llt<usize, f64>, rhs: &[Vec3]) -> Vec<Vec3> {
    let mut m = Mat::<f64>::from_fn(rhs.len(), 3, |i, k| rhs[i][k]);
    llt.solve_in_place(m.as_mut());
    (0..rhs.len()).map(|i| Vec3::new(m[(i, 0)], m[(i, 1)], m[(i, 2)])).collect()
}

/// Axis–angle vectors of the rotations, each chosen between ω and its other branch
/// ω − 2π ω/|ω| (the same rotation) to lie nearest an already chosen neighbour's: the 2π
/// ambiguity of phase unwrapping, solved the way quality-guided unwrapping does. Each
/// component starts at its least-rotated vertex (whose principal log is unambiguous), and the
/// vertex fixed next is always the one that joins the chosen set with the smallest jump, so a
/// region turned by about π is reached from the side that turns it continuously, and the seams
/// that a field winding around a loop must have fall where the field disagrees most.
fn consistent_logs(weights: &SymmetricCsr, rot: &[Mat3]) -> Vec<Vec3> {
    use std::cmp::Reverse;
    use std::collections::BinaryHeap;
    let principal: Vec<Vec3> = rot.iter().map(|r| Rotation3::from_matrix_unchecked(*r).scaled_axis()).collect();
    let other = |w: &Vec3| {
        let angle = w.norm();
        if angle > 0.0 {
            w - w * (2.0 * std::f64::consts::PI / angle)
        } else {
            *w
        }
    };
    // The branch of `w` nearest `to`, and the jump it makes.
    let nearest = |w: &Vec3, to: &Vec3| {
        let (a, b) = (*w, other(w));
        let (da, db) = ((a - to).norm(), (b - to).norm());
        if db < da {
            (b, db)
        } else {
            (a, da)
        }
    };
    let n = rot.len();
    let mut out = principal.clone();
    let mut fixed = vec![false; n];
    // Roots: least rotated first; ties by index, so the order is deterministic.
    let mut roots: Vec<usize> = (0..n).collect();
    roots.sort_by(|&a, &b| principal[a].norm().total_cmp(&principal[b].norm()).then(a.cmp(&b)));
    // Heap of (jump, vertex, branch): f64 bits of a non-negative float order like the float.
    let mut heap: BinaryHeap<Reverse<(u64, usize, [u64; 3])>> = BinaryHeap::new();
    let key = |w: &Vec3| [w.x.to_bits(), w.y.to_bits(), w.z.to_bits()];
    let push_neighbours = |i: usize, out: &[Vec3], fixed: &[bool], heap: &mut BinaryHeap<_>| {
        for &j in weights.row(i).0 {
            if !fixed[j] {
                let (w, jump) = nearest(&principal[j], &out[i]);
                heap.push(Reverse((jump.to_bits(), j, key(&w))));
            }
        }
    };
    for root in roots {
        if fixed[root] {
            continue;
        }
        fixed[root] = true;
        push_neighbours(root, &out, &fixed, &mut heap);
        while let Some(Reverse((_, j, w))) = heap.pop() {
            if fixed[j] {
                continue;
            }
            fixed[j] = true;
            out[j] = Vec3::new(f64::from_bits(w[0]), f64::from_bits(w[1]), f64::from_bits(w[2]));
            push_neighbours(j, &out, &fixed, &mut heap);
        }
    }
    out
}

/// Anderson acceleration of a fixed-point map G (Walker & Ni 2011; for local–global geometry
/// solvers, Peng et al., *Anderson Acceleration for Geometry Optimization and Physics Simulation*,
/// SIGGRAPH 2018): from the last `window` residuals f = G(v) − v it extrapolates
/// G(v) − ΔG γ with γ = argmin ‖f − ΔF γ‖. The caller keeps E from rising (a rejected
/// extrapolation falls back to G(v) and resets).
struct Anderson {
    window: usize,
    /// (Δf, Δg) of consecutive iterates, newest last.
    history: std::collections::VecDeque<(Vec<f64>, Vec<f64>)>,
    /// f and G(v) of the previous iterate.
    last: Option<(Vec<f64>, Vec<f64>)>,
}

impl Anderson {
    fn new(window: usize) -> Self {
        Self { window, history: std::collections::VecDeque::new(), last: None }
    }

    fn reset(&mut self) {
        self.history.clear();
        self.last = None;
    }

    fn extrapolate(&mut self, v: &[Vec3], g: &[Vec3]) -> Vec<Vec3> {
        let flat = |p: &[Vec3]| p.iter().flat_map(|x| [x.x, x.y, x.z]).collect::<Vec<f64>>();
        let (g, v) = (flat(g), flat(v));
        let f: Vec<f64> = g.iter().zip(&v).map(|(a, b)| a - b).collect();
        if let Some((f0, g0)) = self.last.take() {
            let df = f.iter().zip(&f0).map(|(a, b)| a - b).collect();
            let dg = g.iter().zip(&g0).map(|(a, b)| a - b).collect();
            if self.history.len() == self.window {
                self.history.pop_front();
            }
            self.history.push_back((df, dg));
        }
        let mut out = g.clone();
        let m = self.history.len();
        if m > 0 {
            let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
            let a = nalgebra::DMatrix::from_fn(m, m, |i, j| dot(&self.history[i].0, &self.history[j].0));
            let rhs = nalgebra::DVector::from_fn(m, |i, _| dot(&self.history[i].0, &f));
            // A whisper of Tikhonov regularisation: the differences become nearly collinear at
            // convergence.
            let ridge = 1e-10 * a.trace().max(f64::MIN_POSITIVE);
            let a = a + nalgebra::DMatrix::identity(m, m) * ridge;
            if let Some(gamma) = a.cholesky().map(|ch| ch.solve(&rhs)) {
                for (k, (_, dg)) in self.history.iter().enumerate() {
                    out.iter_mut().zip(dg).for_each(|(o, d)| *o -= gamma[k] * d);
                }
            }
        }
        self.last = Some((f, g));
        out.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect()
    }
}

/// Fits `mesh` (its vertices are X) to `targets` (P, one per vertex).
pub fn arap_fit(mesh: &Mesh, targets: &[Vec3], opts: &ArapOptions) -> Result<ArapFit, ArapError> {
    let rest = mesh.vertices().to_vec();
    let n = rest.len();
    if targets.len() != n {
        return Err(ArapError::Size { targets: targets.len(), vertices: n });
    }
    opts.validate().map_err(ArapError::Invalid)?;
    if let Some(i) = targets.iter().position(|p| !p.iter().all(|x| x.is_finite())) {
        return Err(ArapError::Invalid(format!("target {i} is not finite")));
    }
    let (weights, mut mass) = clamped_weights(mesh);
    let area: f64 = mass.iter().sum();
    if area.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return Err(ArapError::NoArea);
    }
    // A vertex on no face with area (unreferenced, or on degenerate faces only) has no edge
    // weight and no mass: given a typical vertex's mass it follows its target in the fit and the
    // straight line in the frames, instead of making both systems singular.
    let typical = area / n as f64;
    mass.iter_mut().filter(|m| **m <= 0.0).for_each(|m| *m = typical);
    let c = opts.weight / area;
    let step_tol = opts.tolerance * area.sqrt();
    let fit_llt = weights
        .cholesky_plus_diagonal(&mass.iter().map(|m| c * m).collect::<Vec<_>>())
        .map_err(ArapError::Factorization)?;
    let pull: Vec<Vec3> = targets.iter().zip(&mass).map(|(p, m)| p * (c * m)).collect();

    // Start from the targets: the first rotations then already carry the large motions.
    let local = |v: &[Vec3]| best_rotations(&weights, &rest, v);
    let global = |rot: &[Mat3]| -> Vec<Vec3> {
        let b = rotated_edges(&weights, &rest, rot);
        solve(&fit_llt, &b.iter().zip(&pull).map(|(b, q)| b + q).collect::<Vec<_>>())
    };
    let objective = |v: &[Vec3], rot: &[Mat3]| energy(&weights, &mass, c, &rest, v, rot, targets);
    let mut v = targets.to_vec();
    let mut rot = local(&v);
    let mut e = objective(&v, &rot);
    let mut stats = ArapStats { iterations: 0, converged: false, energies: Vec::new() };
    let mut anderson = Anderson::new(ANDERSON_WINDOW);
    while stats.iterations < opts.max_iterations {
        stats.iterations += 1;
        let g = global(&rot);
        let residual = g.iter().zip(&v).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
        if residual <= step_tol {
            // The plain step, to end on a local–global iterate.
            v = g;
            rot = local(&v);
            e = objective(&v, &rot);
            stats.energies.push(e);
            stats.converged = true;
            break;
        }
        let candidate = anderson.extrapolate(&v, &g);
        let rot_c = local(&candidate);
        let e_c = objective(&candidate, &rot_c);
        if e_c <= e {
            (v, rot, e) = (candidate, rot_c, e_c);
        } else {
            // The extrapolation raised E: take the plain step, which cannot, and start afresh.
            anderson.reset();
            v = g;
            rot = local(&v);
            e = objective(&v, &rot);
        }
        stats.energies.push(e);
    }

    let anchor = FRAME_ANCHOR / area;
    let frames = weights
        .cholesky_plus_diagonal(&mass.iter().map(|m| anchor * m).collect::<Vec<_>>())
        .map_err(ArapError::Factorization)?;
    let log_rotations = consistent_logs(&weights, &rot);
    let mut fit =
        ArapFit { rest, fitted: v, weights, mass, anchor, log_rotations, residual: Vec::new(), frames, stats };
    let poisson_end = fit.poisson(1.0);
    fit.residual = fit.fitted.iter().zip(&poisson_end).map(|(a, b)| a - b).collect();
    Ok(fit)
}

impl ArapFit {
    /// The fitted pose (frame 1).
    pub fn fitted(&self) -> &[Vec3] {
        &self.fitted
    }

    /// The pose whose edges best follow the rotations exp(t ω), its mass centroid on the line
    /// from X's to the fit's.
    fn poisson(&self, t: f64) -> Vec<Vec3> {
        let rot: Vec<Mat3> = self.log_rotations.iter().map(|w| *Rotation3::new(w * t).matrix()).collect();
        let b = rotated_edges(&self.weights, &self.rest, &rot);
        let rhs: Vec<Vec3> = b
            .iter()
            .zip(self.rest.iter().zip(&self.fitted))
            .zip(&self.mass)
            .map(|((b, (x, v)), m)| b + (x * (1.0 - t) + v * t) * (self.anchor * m))
            .collect();
        solve(&self.frames, &rhs)
    }

    /// The frame at time `t` (0: the rest positions; 1: the fit).
    pub fn frame(&self, t: f64) -> Vec<Vec3> {
        if t == 0.0 {
            return self.rest.clone();
        }
        if t == 1.0 {
            return self.fitted.clone();
        }
        self.poisson(t).iter().zip(&self.residual).map(|(p, r)| p + r * t).collect()
    }
}

//! Interpolation metrics (spec §7.2–7.3): the official conformal distortion, the true MIPS energy,
//! per-face Jacobian singular values, one-sided and symmetric Chamfer distances, volume change.
//!
//! Conventions: a sequence is a reference mesh X (its connectivity and rest positions) plus frames
//! X(t), each a `(n_vertices)` slice of positions on X's triangles. Everything is f64; lengths are
//! in the shapes' own units (area-0.44 coordinates in the official protocol).
//!
//! The official "conformal distortion" (`compute_distortion` of marvin-eisenberger/
//! hamiltonian-interpolation) is reproduced term by term, epsilons included. It is zero only for
//! isometries and mostly measures area change (a uniform ×2 scale gives 0.9375); the MIPS energy
//! σ₁/σ₂ + σ₂/σ₁ of the paper's citation is a different metric, provided separately.

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::geometry::measures::triangle_cross;
use crate::math::Vec3;
use crate::mesh::Mesh;

use super::error::EvalError;

/// The enclosed volume of [`volume_change`] (defined with the other measures in `geometry`).
pub use crate::geometry::measures::signed_volume;

/// Per-triangle distortion values are clamped here, as the official code does.
pub const DISTORTION_CLAMP: f64 = 10.0;
/// Triangles (with replacement) the official code draws per frame; also its Chamfer vertex count.
pub const OFFICIAL_SAMPLES: usize = 10_000;

fn check_frame(reference: &Mesh, frame: usize, deformed: &[Vec3]) -> Result<(), EvalError> {
    if deformed.len() != reference.n_vertices() {
        return Err(EvalError::VertexCountMismatch { frame, expected: reference.n_vertices(), got: deformed.len() });
    }
    Ok(())
}

/// Official conformal distortion of every triangle of `reference` deformed to `deformed`,
/// `(n_faces)`, each in `[0, 10]`.
///
/// Per triangle: e_k = 100(v_{k+1} − v_k) (cyclic); n₀ = (e₀ × e₁)/(‖e₀ × e₁‖ + 1e-7) of X;
/// with the deformed squared lengths ℓ_k², A = Σ_k (−ℓ_k² + ℓ_{k+1}² + ℓ_{k+2}²) q_k q_kᵀ /
/// (2(‖e₀ × e₁‖ + 1e-7)² + 1e-7), q_k = n₀ × e_k (A is the Cauchy–Green tensor in 3-D);
/// A_n = A + n₀n₀ᵀ; value = min(|tr(A_nᵀA_n)/(det A_n + 1e-6) − 3|, 10).
pub fn conformal_distortion_per_triangle(reference: &Mesh, deformed: &[Vec3]) -> Result<Vec<f64>, EvalError> {
    check_frame(reference, 0, deformed)?;
    let x = reference.vertices();
    Ok(reference
        .faces()
        .par_iter()
        .map(|t| {
            let p = [x[t[0] as usize], x[t[1] as usize], x[t[2] as usize]];
            let q = [deformed[t[0] as usize], deformed[t[1] as usize], deformed[t[2] as usize]];
            triangle_distortion(p, q)
        })
        .collect())
}

/// The official per-triangle formula on reference corners `p` and deformed corners `q`.
fn triangle_distortion(p: [Vec3; 3], q: [Vec3; 3]) -> f64 {
    let e = [100.0 * (p[1] - p[0]), 100.0 * (p[2] - p[1]), 100.0 * (p[0] - p[2])];
    let l2 = [
        (100.0 * (q[1] - q[0])).norm_squared(),
        (100.0 * (q[2] - q[1])).norm_squared(),
        (100.0 * (q[0] - q[2])).norm_squared(),
    ];
    let nrm = e[0].cross(&e[1]);
    let a2 = nrm.norm() + 1e-7;
    let n0 = nrm / a2;
    let denom = 2.0 * a2 * a2 + 1e-7;
    let mut an = n0 * n0.transpose();
    for k in 0..3 {
        let c = -l2[k] + l2[(k + 1) % 3] + l2[(k + 2) % 3];
        let qk = n0.cross(&e[k]);
        an += (c / denom) * (qk * qk.transpose());
    }
    let d = (an.transpose() * an).trace() / (an.determinant() + 1e-6) - 3.0;
    // `f64::min` would turn a NaN into 10; keep NaN visible instead.
    let d = d.abs();
    if d > DISTORTION_CLAMP {
        DISTORTION_CLAMP
    } else {
        d
    }
}

/// Exact mean of the official conformal distortion over all triangles of one frame.
pub fn conformal_distortion(reference: &Mesh, deformed: &[Vec3]) -> Result<f64, EvalError> {
    let v = conformal_distortion_per_triangle(reference, deformed)?;
    Ok(mean(&v))
}

/// Which triangles enter a frame's distortion mean.
#[derive(Debug, Clone, PartialEq)]
pub enum TriangleSampling<'a> {
    /// Every triangle once: the exact, deterministic mean.
    All,
    /// Given triangle indices per frame (e.g. the official draws), with repeats allowed.
    Indices(&'a [Vec<usize>]),
    /// `per_frame` triangles per frame drawn uniformly with replacement from `seed` (the official
    /// estimator with [`OFFICIAL_SAMPLES`]; torch's random stream itself is not reproduced).
    Random {
        /// Triangles drawn per frame.
        per_frame: usize,
        /// Seed of the draws.
        seed: u64,
    },
}

/// Distortion of a sequence: the mean of each frame and the mean over frames.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SequenceDistortion {
    /// One value per frame, `(n_frames)`.
    pub per_frame: Vec<f64>,
    /// Mean of `per_frame` (equal weight per frame, as the official mean over `[T, samples]`).
    pub mean: f64,
}

/// Official conformal distortion of a sequence of frames against `reference`.
pub fn conformal_distortion_sequence<F: AsRef<[Vec3]>>(
    reference: &Mesh,
    frames: &[F],
    sampling: &TriangleSampling<'_>,
) -> Result<SequenceDistortion, EvalError> {
    if frames.is_empty() {
        return Err(EvalError::NoFrames);
    }
    if let TriangleSampling::Indices(idx) = sampling {
        if idx.len() != frames.len() {
            return Err(EvalError::SampleFrameCountMismatch { expected: frames.len(), got: idx.len() });
        }
    }
    let n_faces = reference.n_faces();
    let mut rng = match sampling {
        TriangleSampling::Random { seed, .. } => Some(ChaCha8Rng::seed_from_u64(*seed)),
        _ => None,
    };
    let mut per_frame = Vec::with_capacity(frames.len());
    for (k, frame) in frames.iter().enumerate() {
        let frame = frame.as_ref();
        check_frame(reference, k, frame)?;
        let values = conformal_distortion_per_triangle(reference, frame)?;
        let m = match sampling {
            TriangleSampling::All => mean(&values),
            TriangleSampling::Indices(idx) => sampled_mean(&values, &idx[k]).map_err(|e| with_frame(e, k))?,
            TriangleSampling::Random { per_frame: count, .. } => {
                if n_faces == 0 {
                    f64::NAN
                } else {
                    let rng = rng.as_mut().expect("rng exists for random sampling");
                    let idx: Vec<usize> = (0..*count).map(|_| rng.gen_range(0..n_faces)).collect();
                    sampled_mean(&values, &idx)?
                }
            }
        };
        per_frame.push(m);
    }
    let mean = mean(&per_frame);
    Ok(SequenceDistortion { per_frame, mean })
}

fn with_frame(e: EvalError, frame: usize) -> EvalError {
    match e {
        EvalError::SampleIndexOutOfRange { index, n_faces, .. } => {
            EvalError::SampleIndexOutOfRange { frame, index, n_faces }
        }
        other => other,
    }
}

/// Mean of `values` at `indices` (repeats count), as the official sampled estimators.
pub fn sampled_mean(values: &[f64], indices: &[usize]) -> Result<f64, EvalError> {
    let mut s = 0.0;
    for &i in indices {
        s += *values.get(i).ok_or(EvalError::SampleIndexOutOfRange { frame: 0, index: i, n_faces: values.len() })?;
    }
    Ok(s / indices.len() as f64)
}

/// Singular values `[σ₁, σ₂]` (σ₁ ≥ σ₂ ≥ 0) of every face's Jacobian, `(n_faces)`: the affine map
/// from the reference triangle's plane to the deformed triangle in ℝ³ (a 3×2 matrix J = D R⁻¹
/// with R the reference edges in an orthonormal frame of the face, D the deformed edges).
/// Fails on a zero-area reference face (no Jacobian).
pub fn jacobian_singular_values(reference: &Mesh, deformed: &[Vec3]) -> Result<Vec<[f64; 2]>, EvalError> {
    check_frame(reference, 0, deformed)?;
    let x = reference.vertices();
    reference
        .faces()
        .par_iter()
        .enumerate()
        .map(|(f, t)| {
            let [a, b, c] = t.map(|k| k as usize);
            let (e1, e2) = (x[b] - x[a], x[c] - x[a]);
            let n = triangle_cross(&x[a], &x[b], &x[c]);
            let l1 = e1.norm();
            if n.norm() == 0.0 || l1 == 0.0 {
                return Err(EvalError::DegenerateReferenceFace { face: f });
            }
            let u = e1 / l1;
            let w = n.normalize().cross(&u);
            // Reference edges in the face frame (u, w): columns of R.
            let r = nalgebra::Matrix2::new(l1, e2.dot(&u), 0.0, e2.dot(&w));
            let r_inv = r.try_inverse().ok_or(EvalError::DegenerateReferenceFace { face: f })?;
            let d = nalgebra::Matrix3x2::from_columns(&[deformed[b] - deformed[a], deformed[c] - deformed[a]]);
            let s = (d * r_inv).svd(false, false).singular_values;
            Ok([s[0].max(s[1]), s[0].min(s[1])])
        })
        .collect()
}

/// The MIPS energy σ₁/σ₂ + σ₂/σ₁ (Hormann & Greiner) of every face, `(n_faces)`: 2 for a
/// conformal (similarity) map, +∞ where the deformed triangle collapsed. A different metric from
/// [`conformal_distortion_per_triangle`].
pub fn mips_energy_per_triangle(reference: &Mesh, deformed: &[Vec3]) -> Result<Vec<f64>, EvalError> {
    Ok(jacobian_singular_values(reference, deformed)?
        .into_iter()
        .map(|[s1, s2]| if s2 > 0.0 { s1 / s2 + s2 / s1 } else { f64::INFINITY })
        .collect())
}

/// Mean MIPS energy over all faces of one frame.
pub fn mips_energy(reference: &Mesh, deformed: &[Vec3]) -> Result<f64, EvalError> {
    Ok(mean(&mips_energy_per_triangle(reference, deformed)?))
}

fn to_rows(points: &[Vec3]) -> Vec<[f64; 3]> {
    points.iter().map(|p| [p.x, p.y, p.z]).collect()
}

/// For every point of `from`, the Euclidean (unsquared) distance to its nearest point of `to`,
/// `(from.len())`. Exact nearest neighbours (k-d tree).
pub fn nearest_distances(from: &[Vec3], to: &[Vec3]) -> Result<Vec<f64>, EvalError> {
    if to.is_empty() {
        return Err(EvalError::EmptyPointSet { what: "target" });
    }
    let rows = to_rows(to);
    let tree: ImmutableKdTree<f64, 3> = ImmutableKdTree::new_from_slice(&rows);
    Ok(from.par_iter().map(|p| tree.nearest_one::<SquaredEuclidean>(&[p.x, p.y, p.z]).distance.sqrt()).collect())
}

/// The official Chamfer metric: mean over all points of `from` (X(1)) of the unsquared distance to
/// the nearest point of `to` (Y). One-sided.
pub fn chamfer_one_sided(from: &[Vec3], to: &[Vec3]) -> Result<f64, EvalError> {
    if from.is_empty() {
        return Err(EvalError::EmptyPointSet { what: "source" });
    }
    Ok(mean(&nearest_distances(from, to)?))
}

/// Symmetric Chamfer distance ½(mean_a d(a, B) + mean_b d(b, A)), unsquared (the mean of both
/// directions, as open3d's `compute_point_cloud_distance` in both directions).
pub fn chamfer_symmetric(a: &[Vec3], b: &[Vec3]) -> Result<f64, EvalError> {
    Ok(0.5 * (chamfer_one_sided(a, b)? + chamfer_one_sided(b, a)?))
}

/// Official volume change of a frame: V/V₀ + V₀/V − 2 (0 when the volume is kept, symmetric in
/// growth and shrinkage), with V₀ the reference's and V the frame's signed volume.
pub fn volume_change(reference: &Mesh, deformed: &[Vec3]) -> Result<f64, EvalError> {
    check_frame(reference, 0, deformed)?;
    let v0 = signed_volume(reference.vertices(), reference.faces());
    let v = signed_volume(deformed, reference.faces());
    if v0 == 0.0 || v == 0.0 {
        return Err(EvalError::ZeroVolume { reference: v0, volume: v });
    }
    Ok(v / v0 + v0 / v - 2.0)
}

/// `count` indices in `0..n` drawn uniformly with replacement from `seed` (for the sampled
/// estimators; `n` must be positive).
pub fn random_indices(n: usize, count: usize, seed: u64) -> Vec<usize> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..count).map(|_| rng.gen_range(0..n.max(1))).collect()
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

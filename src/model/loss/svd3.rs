//! Batched 3×3 SVD and the rotational polar factor as a candle custom op (spec §4.1).
//!
//! candle has no SVD. The ARAP energy needs, for every vertex covariance S_i = U Σ Wᵀ, the rotation
//! R_i = U·diag(1, 1, det(UWᵀ))·Wᵀ ∈ SO(3) (the rotational polar factor, with the reflection fix),
//! and its derivative. The forward is a one-sided (Hestenes) Jacobi SVD in f64, which gives every
//! singular value to relative precision (the eigen-of-SᵀS route squares the condition number). The
//! backward is the closed form of spec §4.1.

use candle_core::{CpuStorage, CustomOp1, DType, Layout, Result, Shape, Tensor};
use rayon::prelude::*;

use crate::math::Mat3;

/// Relative floor on σ′_i + σ′_j in the backward: 1/(σ′_i+σ′_j) is clamped at 1/(ε·σ₁).
///
/// The derivative of the polar factor is singular where σ′_i + σ′_j → 0, i.e. where det S < 0 and
/// the two smallest singular values coincide (or S has rank ≤ 1). PyTorch returns inf/NaN there;
/// we bound the gain at 1/(1e-9·σ₁), which leaves every regular case bit-for-bit unaffected in f32
/// and keeps training finite on degenerate 1-rings.
pub const POLAR_GRAD_EPS_REL: f64 = 1e-9;

/// Maximum number of Jacobi sweeps; 3×3 converges in ≤ 6 sweeps in practice (quadratic convergence).
const MAX_SWEEPS: usize = 40;

/// Below this fraction of σ₁, a singular value is treated as exactly zero when building U (its
/// column is then completed to an orthonormal basis instead of normalising noise).
const RANK_TOL_REL: f64 = 1e-200;

/// A 3×3 SVD `S = u · diag(sigma) · wᵀ`, `sigma` sorted descending, `u`, `w` orthogonal (either
/// determinant).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Svd3 {
    /// Left singular vectors (columns).
    pub u: Mat3,
    /// Singular values σ₁ ≥ σ₂ ≥ σ₃ ≥ 0.
    pub sigma: [f64; 3],
    /// Right singular vectors (columns).
    pub w: Mat3,
}

/// One-sided Jacobi SVD of a 3×3 matrix (f64). Never fails: non-finite input gives non-finite output.
pub fn svd3(s: &Mat3) -> Svd3 {
    let mut b = *s;
    let mut w = Mat3::identity();
    for _ in 0..MAX_SWEEPS {
        let mut rotated = false;
        for &(p, q) in &[(0usize, 1usize), (0, 2), (1, 2)] {
            let alpha = b.column(p).norm_squared();
            let beta = b.column(q).norm_squared();
            let gamma = b.column(p).dot(&b.column(q));
            // Columns already orthogonal to working precision: skip (this is the convergence test).
            if gamma == 0.0 || gamma.abs() <= f64::EPSILON * (alpha * beta).sqrt() {
                continue;
            }
            rotated = true;
            let zeta = (beta - alpha) / (2.0 * gamma);
            let t = zeta.signum() / (zeta.abs() + (1.0 + zeta * zeta).sqrt());
            let c = 1.0 / (1.0 + t * t).sqrt();
            let sn = c * t;
            for k in 0..3 {
                let (bp, bq) = (b[(k, p)], b[(k, q)]);
                b[(k, p)] = c * bp - sn * bq;
                b[(k, q)] = sn * bp + c * bq;
                let (wp, wq) = (w[(k, p)], w[(k, q)]);
                w[(k, p)] = c * wp - sn * wq;
                w[(k, q)] = sn * wp + c * wq;
            }
        }
        if !rotated {
            break;
        }
    }
    let mut sigma = [b.column(0).norm(), b.column(1).norm(), b.column(2).norm()];
    // Sort descending, permuting the columns of B and W alike.
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &j| sigma[j].partial_cmp(&sigma[i]).unwrap_or(std::cmp::Ordering::Equal));
    let (b, w) = (permute_columns(&b, order), permute_columns(&w, order));
    sigma = [sigma[order[0]], sigma[order[1]], sigma[order[2]]];

    // U from the first two columns only, made exactly orthonormal, and u₃ = ±u₁×u₂. Normalising
    // b₃ directly fails when S is (near) rank 2: b₃ is then rounding noise that need not even be
    // orthogonal to b₁, b₂ (e.g. S with an exactly zero row). The sign of b₃ along u₁×u₂ keeps
    // det(UWᵀ) right whenever σ₃ is resolved; when it is noise either sign gives the same R.
    let floor = (sigma[0] * RANK_TOL_REL).max(f64::MIN_POSITIVE);
    let mut u = Mat3::identity();
    if sigma[0] > floor {
        let u0 = b.column(0) / sigma[0];
        let u1 = if sigma[1] > floor {
            let v = b.column(1) - u0 * u0.dot(&b.column(1));
            let nv = v.norm();
            if nv > floor {
                Some(v / nv)
            } else {
                None
            }
        } else {
            None
        };
        let u1 = u1.unwrap_or_else(|| {
            let axis = if u0[0].abs() < 0.9 { crate::math::Vec3::x() } else { crate::math::Vec3::y() };
            u0.cross(&axis).normalize()
        });
        let c = u0.cross(&u1);
        let u2 = if c.dot(&b.column(2)) < 0.0 { -c } else { c };
        u = Mat3::from_columns(&[u0, u1, u2]);
    }
    Svd3 { u, sigma, w }
}

fn permute_columns(m: &Mat3, order: [usize; 3]) -> Mat3 {
    Mat3::from_columns(&[m.column(order[0]), m.column(order[1]), m.column(order[2])])
}

/// Reflection sign s = sign(det(U Wᵀ)) ∈ {−1, +1}.
fn reflection_sign(svd: &Svd3) -> f64 {
    if svd.u.determinant() * svd.w.determinant() < 0.0 {
        -1.0
    } else {
        1.0
    }
}

/// Rotational polar factor R = U·diag(1,1,det(UWᵀ))·Wᵀ of S (the rotation maximising tr(RᵀS)).
pub fn polar_rotation(s: &Mat3) -> Mat3 {
    let svd = svd3(s);
    let sign = reflection_sign(&svd);
    let mut u = svd.u;
    u.set_column(2, &(u.column(2) * sign));
    u * svd.w.transpose()
}

/// ∂L/∂S given G = ∂L/∂R for R = `polar_rotation(S)` (spec §4.1):
/// U′ = U·diag(1,1,s), σ′ = (σ₁,σ₂,sσ₃), M = U′ᵀGW, ∂L/∂S = U′[K∘(M − Mᵀ)]Wᵀ,
/// K_ij = 1/(σ′_i+σ′_j) (i≠j, floored at ε·σ₁, see [`POLAR_GRAD_EPS_REL`]), K_ii = 0.
/// S = 0 gives a zero gradient.
pub fn polar_rotation_grad(s: &Mat3, g: &Mat3) -> Mat3 {
    let svd = svd3(s);
    if svd.sigma[0].is_nan() || svd.sigma[0] <= 0.0 {
        return Mat3::zeros();
    }
    let sign = reflection_sign(&svd);
    let mut u = svd.u;
    u.set_column(2, &(u.column(2) * sign));
    let sp = [svd.sigma[0], svd.sigma[1], sign * svd.sigma[2]];
    let floor = POLAR_GRAD_EPS_REL * svd.sigma[0];
    let m = u.transpose() * g * svd.w;
    let mut x = Mat3::zeros();
    for i in 0..3 {
        for j in 0..3 {
            if i != j {
                let denom = (sp[i] + sp[j]).max(floor);
                x[(i, j)] = (m[(i, j)] - m[(j, i)]) / denom;
            }
        }
    }
    u * x * svd.w.transpose()
}

fn mat_from_slice<T: Copy + Into<f64>>(v: &[T]) -> Mat3 {
    // Row-major [3,3] block, as candle stores a contiguous [n,3,3] tensor.
    Mat3::from_fn(|r, c| v[3 * r + c].into())
}

fn write_mat(m: &Mat3, out: &mut [f64]) {
    for r in 0..3 {
        for c in 0..3 {
            out[3 * r + c] = m[(r, c)];
        }
    }
}

/// Batches smaller than this run on one thread (rayon overhead exceeds ~1 µs per SVD).
const PAR_MIN: usize = 512;

fn polar_all(s: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; s.len()];
    let body = |(o, i): (&mut [f64], &[f64])| write_mat(&polar_rotation(&mat_from_slice(i)), o);
    if s.len() / 9 >= PAR_MIN {
        out.par_chunks_mut(9).zip(s.par_chunks(9)).for_each(body);
    } else {
        out.chunks_mut(9).zip(s.chunks(9)).for_each(body);
    }
    out
}

fn polar_grad_all(s: &[f64], g: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; s.len()];
    let body = |((o, i), gi): ((&mut [f64], &[f64]), &[f64])| {
        write_mat(&polar_rotation_grad(&mat_from_slice(i), &mat_from_slice(gi)), o)
    };
    if s.len() / 9 >= PAR_MIN {
        out.par_chunks_mut(9).zip(s.par_chunks(9)).zip(g.par_chunks(9)).for_each(body);
    } else {
        out.chunks_mut(9).zip(s.chunks(9)).zip(g.chunks(9)).for_each(body);
    }
    out
}

/// The custom op behind [`polar_rotations`]: [n,3,3] covariances → [n,3,3] rotations.
#[derive(Debug, Clone, Copy, Default)]
pub struct PolarRotation;

fn check_shape(shape: &Shape) -> Result<()> {
    let dims = shape.dims();
    if dims.len() != 3 || dims[1] != 3 || dims[2] != 3 {
        candle_core::bail!("polar_rotation: expected a [n,3,3] tensor, got {shape:?}");
    }
    Ok(())
}

impl CustomOp1 for PolarRotation {
    fn name(&self) -> &'static str {
        "polar-rotation3"
    }

    fn cpu_fwd(&self, storage: &CpuStorage, layout: &Layout) -> Result<(CpuStorage, Shape)> {
        check_shape(layout.shape())?;
        let Some((start, end)) = layout.contiguous_offsets() else {
            candle_core::bail!("polar_rotation: input must be contiguous");
        };
        let out = match storage {
            CpuStorage::F32(v) => {
                let s: Vec<f64> = v[start..end].iter().map(|&x| x as f64).collect();
                CpuStorage::F32(polar_all(&s).into_iter().map(|x| x as f32).collect())
            }
            CpuStorage::F64(v) => CpuStorage::F64(polar_all(&v[start..end])),
            other => {
                return Err(candle_core::Error::UnsupportedDTypeForOp(
                    candle_core::backend::BackendStorage::dtype(other),
                    "polar-rotation3",
                ))
            }
        };
        Ok((out, layout.shape().clone()))
    }

    fn bwd(&self, arg: &Tensor, _res: &Tensor, grad_res: &Tensor) -> Result<Option<Tensor>> {
        let s = arg.to_dtype(DType::F64)?.flatten_all()?.to_vec1::<f64>()?;
        let g = grad_res.to_dtype(DType::F64)?.flatten_all()?.to_vec1::<f64>()?;
        let grad = polar_grad_all(&s, &g);
        Ok(Some(Tensor::from_vec(grad, arg.shape(), arg.device())?.to_dtype(arg.dtype())?))
    }
}

/// Rotational polar factors of a batch of 3×3 matrices, differentiable.
///
/// `s`: [n,3,3] (f32 or f64, any device; computed on the CPU in f64) → [n,3,3] rotations of the
/// same dtype and device. Row-major blocks: `s[i]` is the matrix S_i.
pub fn polar_rotations(s: &Tensor) -> Result<Tensor> {
    check_shape(s.shape())?;
    if s.device().is_cpu() {
        s.contiguous()?.apply_op1(PolarRotation)
    } else {
        let device = s.device().clone();
        s.to_device(&candle_core::Device::Cpu)?.contiguous()?.apply_op1(PolarRotation)?.to_device(&device)
    }
}

//! Geodesic loss ℓ_geo = λ·mean((Π D_Y Πᵀ − D_X)²) (spec §4.4) with the symmetric backward of
//! spec §8.5.
//!
//! Plain autograd costs 5–6 cubic matmuls (candle's matmul backward also forms the unused gradient
//! of the constant D_Y). With D_Y symmetric, ∂ℓ/∂Π = (2λ/n²)(R + Rᵀ)·M for R = P − D_X and
//! M = Π D_Y, so the custom op keeps M and R from the forward and needs one more product:
//! 3 cubic matmuls (2nm² + 2n²m forward, 2n²m backward).

use std::sync::{Arc, Mutex};

use candle_core::{CpuStorage, CustomOp1, DType, Device, Layout, Shape, Tensor};

use super::LossError;

/// Residual and M = Π D_Y kept between forward and backward.
#[derive(Debug, Default)]
struct Cache {
    m: Option<Tensor>,
    r: Option<Tensor>,
}

/// Custom op Π [n,m] → scalar ℓ_geo; D_Y, D_X are constants held by the op (no gradient).
struct GeodesicLossOp {
    d_y: Tensor,
    d_x: Tensor,
    lambda: f64,
    cache: Arc<Mutex<Cache>>,
}

impl GeodesicLossOp {
    /// M = Π D_Y and R = Π D_Y Πᵀ − D_X for a CPU Π.
    fn products(&self, pi: &Tensor) -> candle_core::Result<(Tensor, Tensor)> {
        let m = pi.matmul(&self.d_y)?;
        let r = (m.matmul(&pi.t()?)? - &self.d_x)?;
        Ok((m, r))
    }

    fn scale(&self, n: usize) -> f64 {
        self.lambda / (n as f64 * n as f64)
    }
}

impl CustomOp1 for GeodesicLossOp {
    fn name(&self) -> &'static str {
        "neuromorph-geodesic-loss"
    }

    fn cpu_fwd(&self, storage: &CpuStorage, layout: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        crate::model::kernels::portable::cpu_kernel(self.name())?;
        let Some((start, end)) = layout.contiguous_offsets() else {
            candle_core::bail!("geodesic loss: Π must be contiguous");
        };
        let shape = layout.shape().clone();
        // Subnormal entries are flushed to zero: a σ = 100 softmax has many (in f32, weights
        // between 1e-45 and 1e-38), and x86 arithmetic on subnormals makes the two cubic products
        // ~10× slower. The change is below 1.2e-38 per entry of a row summing to 1.
        let pi = match storage {
            CpuStorage::F32(v) => {
                let flushed: Vec<f32> = v[start..end].iter().map(|&x| if x.is_subnormal() { 0.0 } else { x }).collect();
                Tensor::from_vec(flushed, shape, &Device::Cpu)?
            }
            CpuStorage::F64(v) => {
                let flushed: Vec<f64> = v[start..end].iter().map(|&x| if x.is_subnormal() { 0.0 } else { x }).collect();
                Tensor::from_vec(flushed, shape, &Device::Cpu)?
            }
            other => {
                return Err(candle_core::Error::UnsupportedDTypeForOp(
                    candle_core::backend::BackendStorage::dtype(other),
                    "neuromorph-geodesic-loss",
                ))
            }
        };
        let (m, r) = self.products(&pi)?;
        let loss = (r.sqr()?.sum_all()? * self.scale(pi.dims()[0]))?;
        let out = match storage {
            CpuStorage::F32(_) => CpuStorage::F32(vec![loss.to_scalar::<f32>()?]),
            _ => CpuStorage::F64(vec![loss.to_scalar::<f64>()?]),
        };
        let mut cache =
            self.cache.lock().map_err(|_| candle_core::Error::Msg("geodesic loss cache poisoned".into()))?;
        cache.m = Some(m);
        cache.r = Some(r);
        Ok((out, Shape::from(())))
    }

    fn bwd(&self, arg: &Tensor, _res: &Tensor, grad_res: &Tensor) -> candle_core::Result<Option<Tensor>> {
        let cached = {
            let cache =
                self.cache.lock().map_err(|_| candle_core::Error::Msg("geodesic loss cache poisoned".into()))?;
            cache.m.clone().zip(cache.r.clone())
        };
        let (m, r) = match cached {
            Some(mr) => mr,
            None => self.products(&arg.detach())?,
        };
        let g = ((&r + r.t()?)? * (2.0 * self.scale(arg.dims()[0])))?;
        let grad = g.matmul(&m)?.broadcast_mul(grad_res)?;
        Ok(Some(grad))
    }
}

fn check_geodesic_shapes(pi: &Tensor, d_y: &Tensor, d_x: &Tensor) -> Result<(usize, usize), LossError> {
    let (n, m) = match pi.dims() {
        &[n, m] => (n, m),
        other => return Err(LossError::Shape { what: "Π", expected: "[n, m]".into(), got: other.to_vec() }),
    };
    if d_y.dims() != [m, m] {
        return Err(LossError::Shape { what: "D_Y", expected: format!("[{m}, {m}]"), got: d_y.dims().to_vec() });
    }
    if d_x.dims() != [n, n] {
        return Err(LossError::Shape { what: "D_X", expected: format!("[{n}, {n}]"), got: d_x.dims().to_vec() });
    }
    Ok((n, m))
}

/// ℓ_geo by plain candle ops (autograd backward): λ·(1/n²)Σ_ij[(Π D_Y Πᵀ)_ij − (D_X)_ij]².
/// `pi` [n,m], `d_y` [m,m], `d_x` [n,n] → scalar. The reference for [`geodesic_loss`], and its
/// path for asymmetric D_Y or non-CPU devices.
pub fn geodesic_loss_plain(pi: &Tensor, d_y: &Tensor, d_x: &Tensor, lambda_geo: f64) -> Result<Tensor, LossError> {
    let (n, _) = check_geodesic_shapes(pi, d_y, d_x)?;
    let p = pi.matmul(&d_y.detach())?.matmul(&pi.t()?)?;
    let r = (p - d_x.detach())?;
    Ok((r.sqr()?.sum_all()? * (lambda_geo / (n as f64 * n as f64)))?)
}

fn exactly_symmetric(d: &Tensor) -> candle_core::Result<bool> {
    let asym = (d - d.t()?)?.abs()?.max_all()?.to_dtype(DType::F64)?.to_scalar::<f64>()?;
    Ok(asym == 0.0)
}

/// Geodesic loss ℓ_geo = λ·mean((Π D_Y Πᵀ − D_X)²) (spec §4.4): `pi` [n,m] (X rows, Y columns),
/// `d_y` [m,m], `d_x` [n,n] geodesic distance matrices (constants) → scalar of Π's dtype.
///
/// λ = 0 gives an exact 0 without any product (the official code skips the term). With an exactly
/// symmetric D_Y on the CPU the backward costs one cubic matmul (spec §8.5); otherwise it falls
/// back to [`geodesic_loss_plain`].
pub fn geodesic_loss(pi: &Tensor, d_y: &Tensor, d_x: &Tensor, lambda_geo: f64) -> Result<Tensor, LossError> {
    check_geodesic_shapes(pi, d_y, d_x)?;
    if lambda_geo == 0.0 {
        return Ok(Tensor::zeros((), pi.dtype(), pi.device())?);
    }
    let d_y = d_y.detach().to_dtype(pi.dtype())?.to_device(pi.device())?;
    let d_x = d_x.detach().to_dtype(pi.dtype())?.to_device(pi.device())?;
    if !crate::model::kernels::portable::kernels_serve(pi.device()) || !exactly_symmetric(&d_y)? {
        return geodesic_loss_plain(pi, &d_y, &d_x, lambda_geo);
    }
    let op = GeodesicLossOp { d_y, d_x, lambda: lambda_geo, cache: Arc::new(Mutex::new(Cache::default())) };
    Ok(pi.contiguous()?.apply_op1(op)?)
}

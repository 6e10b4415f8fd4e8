//! Soft correspondence from features (spec §2.5).

use candle_core::{Tensor, D};

use super::error::Result;
use super::ops::{normalize_rows, normalize_rows_reference, soft_map};

/// Π = softmax_rows(σ F̂_X F̂_Yᵀ) [n, m] and Π_inv = softmax_cols(σ F̂_X F̂_Yᵀ)ᵀ [m, n], both
/// row-stochastic, from raw features `fx` [n, C], `fy` [m, C]. Max-subtracted softmaxes, each
/// one autograd node with its scores ([`soft_map`]); the column softmax is the row
/// softmax of the scores F̂_Y F̂_Xᵀ, a second GEMM rather than a transpose.
pub fn soft_correspondence(fx: &Tensor, fy: &Tensor, sigma: f64) -> Result<(Tensor, Tensor)> {
    let (fx, fy) = (normalize_rows(fx)?, normalize_rows(fy)?);
    Ok((soft_map(&fx, &fy, sigma)?, soft_map(&fy, &fx, sigma)?))
}

/// As [`soft_correspondence`] with `candle_nn::ops::softmax` (the reference path).
pub fn soft_correspondence_reference(fx: &Tensor, fy: &Tensor, sigma: f64) -> Result<(Tensor, Tensor)> {
    let (fx, fy) = (normalize_rows_reference(fx)?, normalize_rows_reference(fy)?);
    let s = (fx.matmul(&fy.t()?)? * sigma)?;
    let pi = candle_nn::ops::softmax(&s, D::Minus1)?;
    let pi_inv = candle_nn::ops::softmax(&s.t()?.contiguous()?, D::Minus1)?;
    Ok((pi, pi_inv))
}

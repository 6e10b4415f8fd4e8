//! Soft correspondence from features (spec §2.5).

use candle_core::{Tensor, D};

use super::error::Result;
use super::softmax;

/// Row-normalises features without an epsilon, as the official `match()` (a zero feature row
/// gives NaN there too). `f`: [n, C] → [n, C].
pub fn normalize_rows(f: &Tensor) -> Result<Tensor> {
    Ok(f.broadcast_div(&f.sqr()?.sum_keepdim(D::Minus1)?.sqrt()?)?)
}

/// Π = softmax_rows(σ F̂_X F̂_Yᵀ) [n, m] and Π_inv = softmax_cols(σ F̂_X F̂_Yᵀ)ᵀ [m, n], both
/// row-stochastic, from raw features `fx` [n, C], `fy` [m, C]. Max-subtracted softmaxes, each
/// one autograd node with its scores ([`softmax::soft_map`]); the column softmax is the row
/// softmax of the scores F̂_Y F̂_Xᵀ, a second GEMM rather than a transpose.
pub fn soft_correspondence(fx: &Tensor, fy: &Tensor, sigma: f64) -> Result<(Tensor, Tensor)> {
    let (fx, fy) = (normalize_rows(fx)?, normalize_rows(fy)?);
    Ok((softmax::soft_map(&fx, &fy, sigma)?, softmax::soft_map(&fy, &fx, sigma)?))
}

/// As [`soft_correspondence`] with `candle_nn::ops::softmax` (the reference path).
pub fn soft_correspondence_ref(fx: &Tensor, fy: &Tensor, sigma: f64) -> Result<(Tensor, Tensor)> {
    let (fx, fy) = (normalize_rows(fx)?, normalize_rows(fy)?);
    let s = (fx.matmul(&fy.t()?)? * sigma)?;
    let pi = candle_nn::ops::softmax(&s, D::Minus1)?;
    let pi_inv = candle_nn::ops::softmax(&s.t()?.contiguous()?, D::Minus1)?;
    Ok((pi, pi_inv))
}

//! Registration (alignment) loss (spec §4.3).

use candle_core::Tensor;

use super::LossError;

/// The official normalisation constant n_normalize of the alignment loss.
pub const N_NORMALIZE: f64 = 201.0;

/// ℓ_align = (n_normalize/n)·(‖ΠY − X_T‖²_F + ‖Y − Π_inv X_T‖²_F) (spec §4.3; symmetric, both terms
/// scaled by 1/n with n = n_X).
///
/// `pi_y` [n,3] = ΠY (computed once and shared with the interpolator input), `x_t` [n,3] = X(1),
/// `y` [m,3], `pi_inv` [m,n] → scalar.
pub fn align_loss(
    pi_y: &Tensor,
    x_t: &Tensor,
    y: &Tensor,
    pi_inv: &Tensor,
    n_normalize: f64,
) -> Result<Tensor, LossError> {
    let n = match x_t.dims() {
        &[n, 3] => n,
        other => return Err(LossError::Shape { what: "X_T", expected: "[n, 3]".into(), got: other.to_vec() }),
    };
    let m = match y.dims() {
        &[m, 3] => m,
        other => return Err(LossError::Shape { what: "Y", expected: "[m, 3]".into(), got: other.to_vec() }),
    };
    if pi_y.dims() != [n, 3] {
        return Err(LossError::Shape { what: "ΠY", expected: format!("[{n}, 3]"), got: pi_y.dims().to_vec() });
    }
    if pi_inv.dims() != [m, n] {
        return Err(LossError::Shape { what: "Π_inv", expected: format!("[{m}, {n}]"), got: pi_inv.dims().to_vec() });
    }
    let forward = (pi_y - x_t)?.sqr()?.sum_all()?;
    let backward = (y - pi_inv.matmul(x_t)?)?.sqr()?.sum_all()?;
    Ok(((forward + backward)? * (n_normalize / n as f64))?)
}

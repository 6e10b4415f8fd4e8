//! The fused EdgeConv's per-vertex weight operand, packed from its ResnetBlockFC's parameters as
//! one autograd node.
//!
//! The fused op ([`super::fused_edge_conv`]) takes W_p = [W_A; W_B; W₀ᵃ; W₀ᵇ] [4H, C′]. Built
//! from candle ops (narrows of fc_0 and shortcut, the column collapse as three narrows, a sum and
//! a cat, a difference and two cats) it was ≈ 26 graph nodes per block, and candle's backward
//! gives every node a zero-filled gradient buffer and an add, each a pass on the calling thread
//! while the other threads wait (benches/README.md). Here it is one node whose backward writes
//! the two parameter gradients directly.

use candle_core::backend::BackendStorage;
use candle_core::{bail, CpuStorage, CustomOp2, DType, Layout, Shape, Tensor};

use crate::model::kernels::storage::{data, dims2, dispatch, with_slices};
use crate::model::kernels::Elem;

/// How the input columns of a block k ≥ 1 are laid out: [h (H), pooled (H copies), p (d)]. The H
/// pooled copies are equal, so their weight columns are summed into one (C′ = H + 1 + d).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Collapse {
    /// Hidden width H (the h columns, and the pooled copies).
    pub h: usize,
    /// Width d of the trailing p columns.
    pub d: usize,
}

/// Width of a packed block: `half` (the vertex feature width) or, collapsed, H + 1 + d.
fn packed_width(half: usize, collapse: Option<Collapse>) -> candle_core::Result<usize> {
    match collapse {
        None => Ok(half),
        Some(c) if 2 * c.h + c.d == half => Ok(c.h + 1 + c.d),
        Some(c) => bail!("edgeconv-weights: collapse {c:?} does not fit {half} input columns"),
    }
}

/// One weight row of `half` columns into its packed row (`o`, C′ wide).
fn pack_row<T: Elem>(r: &[T], o: &mut [T], collapse: Option<Collapse>) {
    match collapse {
        None => o.copy_from_slice(r),
        Some(c) => {
            o[..c.h].copy_from_slice(&r[..c.h]);
            o[c.h] = r[c.h..2 * c.h].iter().fold(T::ZERO, |s, &v| s + v);
            o[c.h + 1..].copy_from_slice(&r[2 * c.h..]);
        }
    }
}

/// The adjoint of [`pack_row`]: a packed gradient row `q` back onto `half` columns (the pooled
/// column's gradient goes to each of its H copies).
fn unpack_row<T: Elem>(q: &[T], r: &mut [T], collapse: Option<Collapse>) {
    match collapse {
        None => r.copy_from_slice(q),
        Some(c) => {
            r[..c.h].copy_from_slice(&q[..c.h]);
            r[c.h..2 * c.h].fill(q[c.h]);
            r[2 * c.h..].copy_from_slice(&q[c.h + 1..]);
        }
    }
}

/// W_p [4H, C′] from fc_0.weight `w0` and shortcut.weight `ws` [H, 2·half]: rows
/// f(W_sᵃ) − f(W_sᵇ) (W_A, the target's), f(W_sᵇ) (W_B, the source's), f(W₀ᵃ), f(W₀ᵇ), where ᵃ are
/// the first `half` columns (x_i's in the message [x_i, x_j − x_i]), ᵇ the rest, and f the
/// column collapse or the identity.
pub fn packed_edge_weights(w0: &Tensor, ws: &Tensor, collapse: Option<Collapse>) -> candle_core::Result<Tensor> {
    w0.contiguous()?.apply_op2(&ws.contiguous()?, PackWeights { collapse })
}

struct PackWeights {
    collapse: Option<Collapse>,
}

fn pack<T: Elem>(w0: &[T], ws: &[T], h: usize, cin: usize, collapse: Option<Collapse>) -> candle_core::Result<Vec<T>> {
    let half = cin / 2;
    let cp = packed_width(half, collapse)?;
    let mut out = vec![T::ZERO; 4 * h * cp];
    let (ws_ab, w0_ab) = out.split_at_mut(2 * h * cp);
    let (wa, wb) = ws_ab.split_at_mut(h * cp);
    let (w0a, w0b) = w0_ab.split_at_mut(h * cp);
    let mut tmp = vec![T::ZERO; cp];
    for k in 0..h {
        let (s, w) = (&ws[k * cin..(k + 1) * cin], &w0[k * cin..(k + 1) * cin]);
        let row = k * cp..(k + 1) * cp;
        pack_row(&s[half..], &mut wb[row.clone()], collapse);
        pack_row(&s[..half], &mut tmp, collapse);
        for ((o, &a), &b) in wa[row.clone()].iter_mut().zip(&tmp).zip(&wb[row.clone()]) {
            *o = a - b;
        }
        pack_row(&w[..half], &mut w0a[row.clone()], collapse);
        pack_row(&w[half..], &mut w0b[row], collapse);
    }
    Ok(out)
}

/// (∂W₀, ∂W_s) [H, 2·half] from ∂W_p `g` [4H, C′].
fn unpack<T: Elem>(g: &[T], h: usize, cin: usize, collapse: Option<Collapse>) -> candle_core::Result<(Vec<T>, Vec<T>)> {
    let half = cin / 2;
    let cp = packed_width(half, collapse)?;
    let (mut g0, mut gs) = (vec![T::ZERO; h * cin], vec![T::ZERO; h * cin]);
    let mut diff = vec![T::ZERO; cp];
    let block = |b: usize, k: usize| &g[(b * h + k) * cp..(b * h + k + 1) * cp];
    for k in 0..h {
        let (s, w) = (&mut gs[k * cin..(k + 1) * cin], &mut g0[k * cin..(k + 1) * cin]);
        // W_sᵃ enters W_A only; W_sᵇ enters W_B and, with a minus, W_A.
        unpack_row(block(0, k), &mut s[..half], collapse);
        for ((o, &gb), &ga) in diff.iter_mut().zip(block(1, k)).zip(block(0, k)) {
            *o = gb - ga;
        }
        unpack_row(&diff, &mut s[half..], collapse);
        unpack_row(block(2, k), &mut w[..half], collapse);
        unpack_row(block(3, k), &mut w[half..], collapse);
    }
    Ok((g0, gs))
}

fn pack_fwd<T: Elem>(
    s1: &CpuStorage,
    l1: &Layout,
    s2: &CpuStorage,
    l2: &Layout,
    collapse: Option<Collapse>,
) -> candle_core::Result<(CpuStorage, Shape)> {
    let ((h, cin), shape2) =
        (dims2(l1, "edgeconv-weights", "fc_0.weight")?, dims2(l2, "edgeconv-weights", "shortcut.weight")?);
    if shape2 != (h, cin) || cin % 2 != 0 {
        bail!("edgeconv-weights: fc_0.weight {:?} and shortcut.weight {shape2:?} must be equal [H, 2·half]", (h, cin));
    }
    let out = pack(data::<T>(s1, l1, "edgeconv-weights")?, data::<T>(s2, l2, "edgeconv-weights")?, h, cin, collapse)?;
    let cp = packed_width(cin / 2, collapse)?;
    Ok((T::to_cpu_storage_owned(out), Shape::from((4 * h, cp))))
}

impl CustomOp2 for PackWeights {
    fn name(&self) -> &'static str {
        "edgeconv-weights"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        crate::model::kernels::portable::cpu_kernel(self.name())?;
        dispatch!(self.name(), s1, pack_fwd(s1, l1, s2, l2, self.collapse))
    }

    fn bwd(
        &self,
        w0: &Tensor,
        _ws: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>)> {
        let (h, cin) = w0.dims2()?;
        let grad = grad.contiguous()?;
        fn go<T: Elem>(
            g: &Tensor,
            h: usize,
            cin: usize,
            collapse: Option<Collapse>,
        ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>)> {
            let (g0, gs) = with_slices::<T, 1, _>([g], "edgeconv-weights", |[g]| unpack(g, h, cin, collapse))??;
            let dev = g.device();
            Ok((Some(Tensor::from_vec(g0, (h, cin), dev)?), Some(Tensor::from_vec(gs, (h, cin), dev)?)))
        }
        match grad.dtype() {
            DType::F32 => go::<f32>(&grad, h, cin, self.collapse),
            DType::F64 => go::<f64>(&grad, h, cin, self.collapse),
            d => bail!("edgeconv-weights: unsupported dtype {d:?} (f32 or f64)"),
        }
    }
}

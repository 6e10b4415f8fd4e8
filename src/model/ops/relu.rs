//! relu(x) with PyTorch's backward g ∘ 1[x > 0] (0 at x = 0), both on all rayon threads: candle's
//! relu runs on the calling thread, and its backward is five passes there (zeros, comparison,
//! cast, product, gradient sum).

use candle_core::{backend::BackendStorage, bail, CpuStorage, CustomOp1, CustomOp2, Layout, Shape, Tensor};

use crate::model::kernels::fill::{filled, ELEMS};
use crate::model::kernels::storage::{data, dispatch};
use crate::model::kernels::{relu, Elem};

/// relu(x) with its backward g ∘ 1[x > 0], both in parallel. Other devices fall back to candle's
/// relu.
pub fn relu_parallel(x: &Tensor) -> candle_core::Result<Tensor> {
    if !crate::model::kernels::portable::kernels_serve(x.device()) {
        return x.relu();
    }
    x.contiguous()?.apply_op1(Relu)
}

/// relu(x), detached and computed in parallel (the EdgeConv's saved relu(x)): [`relu_parallel`]
/// on a detached input, which records no graph node.
pub(crate) fn relu_detached(x: &Tensor) -> candle_core::Result<Tensor> {
    relu_parallel(&x.detach())
}

struct Relu;

fn forward<T: Elem>(s: &CpuStorage, l: &Layout) -> candle_core::Result<CpuStorage> {
    let x = data::<T>(s, l, "relu")?;
    let out = filled(x.len(), ELEMS, |span, out| out.extend(x[span].iter().map(|&v| relu(v))));
    Ok(T::to_cpu_storage_owned(out))
}

impl CustomOp1 for Relu {
    fn name(&self) -> &'static str {
        "relu"
    }
    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        crate::model::kernels::portable::cpu_kernel(self.name())?;
        let out = dispatch!(self.name(), s, forward(s, l))?;
        Ok((out, l.shape().clone()))
    }
    fn bwd(&self, arg: &Tensor, _res: &Tensor, grad: &Tensor) -> candle_core::Result<Option<Tensor>> {
        Ok(Some(grad.contiguous()?.apply_op2_no_bwd(&arg.contiguous()?, &ReluGrad)?))
    }
}

/// g ∘ 1[x > 0] from (g, x) for [`Relu`]'s backward.
struct ReluGrad;

fn backward<T: Elem>(sg: &CpuStorage, lg: &Layout, sx: &CpuStorage, lx: &Layout) -> candle_core::Result<CpuStorage> {
    let (g, x) = (data::<T>(sg, lg, "relu-grad")?, data::<T>(sx, lx, "relu-grad")?);
    if g.len() != x.len() {
        bail!("relu-grad: gradient of {} values for an input of {}", g.len(), x.len());
    }
    let out = filled(g.len(), ELEMS, |span, out| {
        out.extend(g[span.clone()].iter().zip(&x[span]).map(|(&gv, &xv)| if xv > T::ZERO { gv } else { T::ZERO }))
    });
    Ok(T::to_cpu_storage_owned(out))
}

impl CustomOp2 for ReluGrad {
    fn name(&self) -> &'static str {
        "relu-grad"
    }
    fn cpu_fwd(
        &self,
        sg: &CpuStorage,
        lg: &Layout,
        sx: &CpuStorage,
        lx: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        crate::model::kernels::portable::cpu_kernel(self.name())?;
        let out = dispatch!(self.name(), sg, backward(sg, lg, sx, lx))?;
        Ok((out, lg.shape().clone()))
    }
}

#[cfg(test)]
mod tests {
    use candle_core::{Device, Tensor};

    use crate::model::kernels::fill::ELEMS;

    /// Sizes around the work-item length, so that the last item is partial.
    const LENS: [usize; 3] = [7, ELEMS, 3 * ELEMS + 5];

    #[test]
    fn parallel_relu_and_its_gradient_equal_pytorchs_rule() {
        let dev = Device::Cpu;
        for len in LENS {
            let mut xs: Vec<f64> = Tensor::randn(0f64, 1.0, len, &dev).unwrap().to_vec1().unwrap();
            xs[len / 2] = 0.0; // PyTorch's relu passes no gradient at 0 (candle's passes 1).
            let x = candle_core::Var::from_vec(xs.clone(), len, &dev).unwrap();
            let w: Vec<f64> = Tensor::randn(0f64, 1.0, len, &dev).unwrap().to_vec1().unwrap();
            let y = super::relu_parallel(&x).unwrap();
            let ys: Vec<f64> = y.to_vec1().unwrap();
            let g = (y * Tensor::new(w.as_slice(), &dev).unwrap()).unwrap().sum_all().unwrap().backward().unwrap();
            let gs: Vec<f64> = g.get(&x).unwrap().to_vec1().unwrap();
            for k in 0..len {
                assert_eq!(ys[k], xs[k].max(0.0));
                assert_eq!(gs[k], if xs[k] > 0.0 { w[k] } else { 0.0 }, "at {k}, x = {}", xs[k]);
            }
        }
    }

    #[test]
    fn detached_relu_equals_its_serial_definition() {
        let dev = Device::Cpu;
        for len in LENS {
            let x = Tensor::randn(0f64, 1.0, (len, 1), &dev).unwrap();
            let xs: Vec<f64> = x.flatten_all().unwrap().to_vec1().unwrap();
            let r: Vec<f64> = super::relu_detached(&x).unwrap().flatten_all().unwrap().to_vec1().unwrap();
            assert_eq!(r, xs.iter().map(|&a| a.max(0.0)).collect::<Vec<_>>());
        }
    }
}

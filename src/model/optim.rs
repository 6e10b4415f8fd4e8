//! Adam exactly as `torch.optim.Adam` (spec §5: lr 1e-4, β = (0.9, 0.999), ε = 1e-8, no weight
//! decay, no AMSGrad), with its state exposed for checkpoints.
//!
//! candle_nn's `AdamW` with `weight_decay: 0` is the same update in exact arithmetic, but it rounds
//! differently (m via β₁m + (1−β₁)g instead of torch's lerp, ε added to √(v/bc₂) instead of
//! √v/√bc₂, lr·m̂ instead of (lr/bc₁)·m), keeps one step counter for all parameters (torch counts
//! per parameter and only when it has a gradient), its `Default` has weight decay 0.01, and its
//! moments are private, so an optimiser state cannot be saved. This one follows torch's
//! single-tensor CPU implementation operation by operation:
//!
//! ```text
//! m ← lerp(m, g, 1−β₁) = m + (1−β₁)(g − m)
//! v ← β₂v + (1−β₂)·g·g
//! θ ← θ − (lr / (1−β₁ᵗ)) · m / (√v / √(1−β₂ᵗ) + ε)
//! ```

use candle_core::backprop::GradStore;
use candle_core::{Result, Tensor, Var};

/// Adam hyper-parameters; `Default` is NeuroMorph's (torch's defaults with lr = 1e-4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamsAdam {
    /// Learning rate.
    pub lr: f64,
    /// β₁ (first-moment decay).
    pub beta1: f64,
    /// β₂ (second-moment decay).
    pub beta2: f64,
    /// ε added to the denominator.
    pub eps: f64,
}

impl Default for ParamsAdam {
    fn default() -> Self {
        ParamsAdam { lr: 1e-4, beta1: 0.9, beta2: 0.999, eps: 1e-8 }
    }
}

/// The optimiser state of one parameter (torch's `exp_avg`, `exp_avg_sq`, `step`).
#[derive(Debug, Clone)]
pub struct AdamState {
    /// First moment m (same shape as the parameter).
    pub exp_avg: Tensor,
    /// Second moment v.
    pub exp_avg_sq: Tensor,
    /// Number of updates applied to this parameter.
    pub step: u64,
}

#[derive(Debug)]
struct Slot {
    var: Var,
    state: AdamState,
}

/// torch-exact Adam over a list of candle variables.
#[derive(Debug)]
pub struct Adam {
    slots: Vec<Slot>,
    params: ParamsAdam,
}

impl Adam {
    /// Optimiser over `vars` (non-float variables are ignored), fresh state.
    pub fn new(vars: Vec<Var>, params: ParamsAdam) -> Result<Self> {
        let slots = vars
            .into_iter()
            .filter(|v| v.dtype().is_float())
            .map(|var| {
                let exp_avg = var.zeros_like()?;
                let exp_avg_sq = var.zeros_like()?;
                Ok(Slot { var, state: AdamState { exp_avg, exp_avg_sq, step: 0 } })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Adam { slots, params })
    }

    /// Hyper-parameters.
    pub fn params(&self) -> &ParamsAdam {
        &self.params
    }

    /// The per-parameter state, in the order the variables were given (for checkpoints).
    pub fn state(&self) -> Vec<AdamState> {
        self.slots.iter().map(|s| s.state.clone()).collect()
    }

    /// Restores a state saved by [`Adam::state`] (same order and shapes).
    pub fn set_state(&mut self, state: Vec<AdamState>) -> Result<()> {
        if state.len() != self.slots.len() {
            candle_core::bail!("Adam state has {} entries, optimiser has {} parameters", state.len(), self.slots.len());
        }
        for (k, (slot, st)) in self.slots.iter_mut().zip(state).enumerate() {
            if st.exp_avg.shape() != slot.var.shape() || st.exp_avg_sq.shape() != slot.var.shape() {
                candle_core::bail!(
                    "Adam state entry {k}: shape {:?}, parameter {:?}",
                    st.exp_avg.shape(),
                    slot.var.shape()
                );
            }
            slot.state = st;
        }
        Ok(())
    }

    /// One update from the gradients in `grads`; parameters without a gradient are left alone and
    /// their step count does not advance (as in torch).
    pub fn step(&mut self, grads: &GradStore) -> Result<()> {
        let p = self.params;
        for slot in &mut self.slots {
            let Some(g) = grads.get(slot.var.as_tensor()) else { continue };
            let st = &mut slot.state;
            st.step += 1;
            let t = st.step as i32;
            let bc1 = 1.0 - p.beta1.powi(t);
            let bc2_sqrt = (1.0 - p.beta2.powi(t)).sqrt();
            let step_size = p.lr / bc1;
            // lerp(m, g, 1−β₁) with weight < ½: m + w·(g − m).
            let m = (&st.exp_avg + ((g - &st.exp_avg)? * (1.0 - p.beta1))?)?;
            // addcmul(v·β₂, g, g, value = 1−β₂): (value·g)·g.
            let v = ((&st.exp_avg_sq * p.beta2)? + ((g * (1.0 - p.beta2))? * g)?)?;
            let denom = ((v.sqrt()? / bc2_sqrt)? + p.eps)?;
            let theta = (slot.var.as_tensor() - ((m.clone() / denom)? * step_size)?)?;
            slot.var.set(&theta)?;
            // Detached so the state never keeps a computation graph alive.
            st.exp_avg = m.detach();
            st.exp_avg_sq = v.detach();
        }
        Ok(())
    }
}

impl candle_nn::Optimizer for Adam {
    type Config = ParamsAdam;

    fn new(vars: Vec<Var>, config: ParamsAdam) -> Result<Self> {
        Adam::new(vars, config)
    }

    fn step(&mut self, grads: &GradStore) -> Result<()> {
        Adam::step(self, grads)
    }

    fn learning_rate(&self) -> f64 {
        self.params.lr
    }

    fn set_learning_rate(&mut self, lr: f64) {
        self.params.lr = lr
    }
}

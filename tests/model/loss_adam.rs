//! The torch-exact Adam against a scalar f64 transcription of `torch.optim.Adam` and against
//! candle_nn's AdamW with weight decay 0.

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use neuromorph::model::optim::{Adam, ParamsAdam};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// torch's `_single_tensor_adam`, one element, f64.
fn reference(theta0: &[f64], grads: &[Vec<f64>], p: &ParamsAdam) -> Vec<f64> {
    let mut th = theta0.to_vec();
    let (mut m, mut v) = (vec![0.0; th.len()], vec![0.0; th.len()]);
    for (t, g) in grads.iter().enumerate() {
        let t = (t + 1) as i32;
        for i in 0..th.len() {
            m[i] += (1.0 - p.beta1) * (g[i] - m[i]);
            v[i] = p.beta2 * v[i] + (1.0 - p.beta2) * g[i] * g[i];
            let bc1 = 1.0 - p.beta1.powi(t);
            let bc2 = 1.0 - p.beta2.powi(t);
            th[i] -= p.lr / bc1 * m[i] / (v[i].sqrt() / bc2.sqrt() + p.eps);
        }
    }
    th
}

#[test]
fn adam_matches_torch_formula_and_candle_adamw() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let n = 257;
    let theta0: Vec<f64> = (0..n).map(|_| rng.gen_range(-0.1..0.1)).collect();
    // Gradients spanning many magnitudes, including ones near ε and exact zeros.
    let grads: Vec<Vec<f64>> = (0..5)
        .map(|_| {
            (0..n)
                .map(|i| if i % 17 == 0 { 0.0 } else { rng.gen_range(-1.0..1.0) * 10f64.powi(rng.gen_range(-9..2)) })
                .collect()
        })
        .collect();
    let p = ParamsAdam::default();
    let expected = reference(&theta0, &grads, &p);

    let dev = Device::Cpu;
    let ours = Var::from_vec(theta0.clone(), n, &dev).unwrap();
    let theirs = Var::from_vec(theta0.clone(), n, &dev).unwrap();
    let frozen = Var::from_vec(theta0.clone(), n, &dev).unwrap();
    let mut adam = Adam::new(vec![ours.clone(), frozen.clone()], p).unwrap();
    let mut adamw = AdamW::new(
        vec![theirs.clone()],
        ParamsAdamW { lr: p.lr, beta1: p.beta1, beta2: p.beta2, eps: p.eps, weight_decay: 0.0 },
    )
    .unwrap();
    for g in &grads {
        let gt = Tensor::new(g.as_slice(), &dev).unwrap();
        // loss = Σ g∘θ has gradient g for `ours` / `theirs`, and none for `frozen`.
        let l1 = (ours.as_tensor() * &gt).unwrap().sum_all().unwrap();
        adam.step(&l1.backward().unwrap()).unwrap();
        let l2 = (theirs.as_tensor() * &gt).unwrap().sum_all().unwrap();
        adamw.step(&l2.backward().unwrap()).unwrap();
    }
    let a = ours.as_tensor().to_vec1::<f64>().unwrap();
    let b = theirs.as_tensor().to_vec1::<f64>().unwrap();
    let (mut worst_ref, mut worst_w) = (0.0f64, 0.0f64);
    for i in 0..n {
        let delta = (expected[i] - theta0[i]).abs().max(1e-12);
        worst_ref = worst_ref.max((a[i] - expected[i]).abs() / delta);
        worst_w = worst_w.max((b[i] - a[i]).abs() / delta);
    }
    eprintln!(
        "Adam vs torch formula: worst rel err of the update {worst_ref:.3e}; vs candle AdamW(wd 0) {worst_w:.3e}"
    );
    assert!(worst_ref < 1e-10 && worst_w < 1e-8);
    assert_eq!(frozen.as_tensor().to_vec1::<f64>().unwrap(), theta0);
    let st = adam.state();
    assert_eq!((st[0].step, st[1].step), (5, 0));

    // f32 parameters follow the same formula to f32 precision.
    let ours32 = Var::from_vec(theta0.iter().map(|&x| x as f32).collect::<Vec<_>>(), n, &dev).unwrap();
    let mut adam32 = Adam::new(vec![ours32.clone()], p).unwrap();
    for g in &grads {
        let gt = Tensor::new(g.as_slice(), &dev).unwrap().to_dtype(DType::F32).unwrap();
        adam32.step(&(ours32.as_tensor() * &gt).unwrap().sum_all().unwrap().backward().unwrap()).unwrap();
    }
    let a32 = ours32.as_tensor().to_dtype(DType::F64).unwrap().to_vec1::<f64>().unwrap();
    for i in 0..n {
        assert!(
            (a32[i] - expected[i]).abs() <= 1e-7 * theta0[i].abs().max(1e-3) + 1e-3 * (expected[i] - theta0[i]).abs(),
            "{i}"
        );
    }
    // Restoring a mismatched state fails.
    assert!(adam32.set_state(vec![]).is_err());
}

//! Unit tests of `src/model/kernels/segment_max.rs`.

use crate::model::graph::kernel_test_graph;
use candle_core::Device;
use candle_core::Tensor;
use neuromorph::model::graph::Csr;
use neuromorph::model::kernels::segment_max::*;
use rand::{Rng, SeedableRng};
use std::sync::Arc;

fn rand_t(rng: &mut rand_chacha::ChaCha8Rng, r: usize, c: usize) -> Tensor {
    let v: Vec<f64> = (0..r * c).map(|_| rng.gen_range(-1.0..1.0)).collect();
    Tensor::from_vec(v, (r, c), &Device::Cpu).unwrap()
}

fn loss(q: &Tensor, b: &Tensor, a: &Tensor, w: &Tensor, csr: &Arc<Csr>) -> f64 {
    let (out, _) = segment_max_plus_arg(q, b, a, csr).unwrap();
    (out * w).unwrap().sum_all().unwrap().to_scalar::<f64>().unwrap()
}

/// The value against the formula as a plain fold, and central differences of L = Σ w ∘ out
/// in every input entry against the backward (f64; exact away from ties, which random inputs
/// do not have).
#[test]
fn values_and_gradients_match_the_formula_and_finite_differences_with_an_isolated_vertex() {
    let csr = kernel_test_graph();
    let (n, e, h) = (csr.n, csr.n_edges(), 4);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let (q, b, a, w) = (rand_t(&mut rng, e, h), rand_t(&mut rng, n, h), rand_t(&mut rng, n, h), rand_t(&mut rng, n, h));
    let (out, arg) = segment_max_plus_arg(&q, &b, &a, &csr).unwrap();
    let out = out.to_vec2::<f64>().unwrap();
    let (qv, bv, av) = (q.to_vec2::<f64>().unwrap(), b.to_vec2::<f64>().unwrap(), a.to_vec2::<f64>().unwrap());
    for (i, row) in out.iter().enumerate() {
        for (c, &o) in row.iter().enumerate() {
            let seg = csr.seg(i);
            let want = if seg.is_empty() {
                0.0
            } else {
                av[i][c] + seg.map(|e| qv[e][c] + bv[csr.src[e] as usize][c]).fold(f64::NEG_INFINITY, f64::max)
            };
            assert_eq!(o, want, "target {i}, channel {c}");
        }
    }
    assert!(out[3].iter().chain(&out[4]).all(|&v| v == 0.0), "no incoming edges → 0");
    assert!(arg[3 * h..5 * h].iter().all(|&x| x == u32::MAX));
    let (gq, gab) = segment_max_plus_arg_bwd(&w, &arg, &csr).unwrap();
    let (gq, gab) = (gq.to_vec2::<f64>().unwrap(), gab.to_vec2::<f64>().unwrap());
    let eps = 1e-6;
    let mut worst = 0f64;
    for (which, rows) in [(0, e), (1, n), (2, n)] {
        for r in 0..rows {
            for c in 0..h {
                let bump = |d: f64| {
                    let mut ts = [q.clone(), b.clone(), a.clone()];
                    let mut v = ts[which].to_vec2::<f64>().unwrap();
                    v[r][c] += d;
                    ts[which] = Tensor::new(v, &Device::Cpu).unwrap();
                    loss(&ts[0], &ts[1], &ts[2], &w, &csr)
                };
                let fd = (bump(eps) - bump(-eps)) / (2.0 * eps);
                let an = match which {
                    0 => gq[r][c],
                    1 => gab[r][h + c],
                    _ => gab[r][c],
                };
                worst = worst.max((fd - an).abs());
            }
        }
    }
    println!("segment-max-plus-arg: worst |finite difference − backward| = {worst:.2e}");
    assert!(worst < 1e-8, "worst gradient error {worst:e}");
}

//! The fused EdgeConv kernels against plain-loop references (forward) and central finite
//! differences in f64 (backward), on a small mesh graph with an isolated vertex.

use std::sync::Arc;

use candle_core::{DType, Device, Tensor, Var};
use neuromorph::model::graph::{Csr, MeshGraph};
use neuromorph::model::ops;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Octahedron (vertices 0..6) plus an isolated vertex 6.
fn graph() -> (MeshGraph, Arc<Csr>) {
    let faces = [[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 1], [5, 2, 1], [5, 3, 2], [5, 4, 3], [5, 1, 4]];
    let g = MeshGraph::from_faces(7, &faces).unwrap();
    let c = Arc::new(Csr::new(&g));
    (g, c)
}

fn rand_t(rng: &mut ChaCha8Rng, shape: (usize, usize)) -> Tensor {
    let v: Vec<f64> = (0..shape.0 * shape.1).map(|_| rng.gen_range(-1.0..1.0)).collect();
    Tensor::from_vec(v, shape, &Device::Cpu).unwrap()
}

fn to2(t: &Tensor) -> Vec<Vec<f64>> {
    t.to_vec2::<f64>().unwrap()
}

/// Checks d(Σ w∘f(inputs))/d inputs from backward against central differences.
fn check_grad(name: &str, inputs: &[Tensor], f: &dyn Fn(&[Tensor]) -> Tensor) {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let out0 = f(inputs);
    let w = rand_t(&mut rng, out0.dims2().unwrap());
    let vars: Vec<Var> = inputs.iter().map(|t| Var::from_tensor(t).unwrap()).collect();
    let vt: Vec<Tensor> = vars.iter().map(|v| v.as_tensor().clone()).collect();
    let loss = (f(&vt) * &w).unwrap().sum_all().unwrap();
    let grads = loss.backward().unwrap();
    let lossf = |xs: &[Tensor]| -> f64 { (f(xs) * &w).unwrap().sum_all().unwrap().to_scalar::<f64>().unwrap() };
    let h = 1e-6;
    let mut worst = 0f64;
    for (k, v) in vars.iter().enumerate() {
        let g = grads
            .get(v)
            .map(to2)
            .unwrap_or_else(|| vec![vec![0.0; inputs[k].dim(1).unwrap()]; inputs[k].dim(0).unwrap()]);
        let base = to2(&inputs[k]);
        for r in 0..base.len() {
            for c in 0..base[0].len() {
                let mut plus = base.clone();
                plus[r][c] += h;
                let mut minus = base.clone();
                minus[r][c] -= h;
                let mk = |m: Vec<Vec<f64>>| Tensor::new(m, &Device::Cpu).unwrap();
                let mut xp = inputs.to_vec();
                xp[k] = mk(plus);
                let mut xm = inputs.to_vec();
                xm[k] = mk(minus);
                let fd = (lossf(&xp) - lossf(&xm)) / (2.0 * h);
                let e = (fd - g[r][c]).abs();
                worst = worst.max(e);
                assert!(e < 1e-6, "{name}: input {k} [{r},{c}]: backward {} vs finite difference {fd}", g[r][c]);
            }
        }
    }
    println!("{name}: worst |backward − finite difference| = {worst:.2e}");
}

#[test]
fn segment_max_forward_and_gradient() {
    let (g, csr) = graph();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let m = rand_t(&mut rng, (g.n_edges(), 4));
    let out = to2(&ops::segment_max(&m, &csr).unwrap());
    let mv = to2(&m);
    for (i, row) in out.iter().enumerate() {
        for (c, &o) in row.iter().enumerate() {
            let seg = csr.seg(i);
            let r = if seg.is_empty() { 0.0 } else { seg.map(|e| mv[e][c]).fold(f64::NEG_INFINITY, f64::max) };
            assert_eq!(o, r);
        }
    }
    assert!(out[6].iter().all(|&v| v == 0.0), "isolated vertex gets 0");
    check_grad("segment_max", &[m], &|x| ops::segment_max(&x[0], &csr).unwrap());
}

#[test]
fn segment_max_ties_send_the_gradient_once() {
    let (g, csr) = graph();
    let m = Var::from_tensor(&Tensor::ones((g.n_edges(), 2), DType::F64, &Device::Cpu).unwrap()).unwrap();
    let gr = ops::segment_max(m.as_tensor(), &csr).unwrap().sum_all().unwrap().backward().unwrap();
    let gm = to2(gr.get(&m).unwrap());
    // Exactly one edge per (non-isolated vertex, channel) receives the unit gradient.
    let total: f64 = gm.iter().flatten().sum();
    assert_eq!(total, 6.0 * 2.0);
    for i in 0..6 {
        let first = csr.seg(i).start;
        assert_eq!(gm[first], vec![1.0, 1.0]);
    }
}

#[test]
fn gather_diff_relu_forward_and_gradient() {
    let (g, csr) = graph();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let x = rand_t(&mut rng, (7, 5));
    let d = to2(&ops::gather_diff_relu(&x, &csr).unwrap());
    let xv = to2(&x);
    for (e, (j, i)) in g.directed_edges().enumerate() {
        for c in 0..5 {
            assert_eq!(d[e][c], (xv[j as usize][c] - xv[i as usize][c]).max(0.0));
        }
    }
    check_grad("gather_diff_relu", &[x], &|x| ops::gather_diff_relu(&x[0], &csr).unwrap());
}

#[test]
fn edge_hidden_forward_and_gradient_single_and_shared_frames() {
    let (g, csr) = graph();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let p = rand_t(&mut rng, (g.n_edges(), 3));
    let u = rand_t(&mut rng, (7, 3));
    let hv = to2(&ops::edge_hidden(&p, &u, &csr, 1).unwrap());
    let (pv, uv) = (to2(&p), to2(&u));
    for (e, (_, i)) in g.directed_edges().enumerate() {
        for c in 0..3 {
            assert_eq!(hv[e][c], (pv[e][c] + uv[i as usize][c]).max(0.0));
        }
    }
    check_grad("edge_hidden", &[p.clone(), u], &|x| ops::edge_hidden(&x[0], &x[1], &csr, 1).unwrap());
    // Three frames sharing one P.
    let csr3 = Arc::new(Csr::new(&g.replicate(3)));
    let u3 = rand_t(&mut rng, (21, 3));
    let h3 = to2(&ops::edge_hidden(&p, &u3, &csr3, 3).unwrap());
    let u3v = to2(&u3);
    let e1 = g.n_edges();
    for (e, (_, i)) in g.replicate(3).directed_edges().enumerate() {
        for c in 0..3 {
            assert_eq!(h3[e][c], (pv[e % e1][c] + u3v[i as usize][c]).max(0.0));
        }
    }
    check_grad("edge_hidden (3 frames, shared P)", &[p, u3], &|x| ops::edge_hidden(&x[0], &x[1], &csr3, 3).unwrap());
}

#[test]
fn ops_reject_mismatched_shapes_and_dtypes() {
    let (_, csr) = graph();
    let bad = Tensor::zeros((5, 3), DType::F64, &Device::Cpu).unwrap();
    assert!(ops::segment_max(&bad, &csr).is_err());
    assert!(ops::gather_diff_relu(&bad, &csr).is_err());
    let u32t = Tensor::zeros((7, 3), DType::U32, &Device::Cpu).unwrap();
    assert!(ops::gather_diff_relu(&u32t, &csr).is_err());
}

#[test]
fn add_bias_softmax_rows_and_soft_map_match_candle_and_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let x = rand_t(&mut rng, (9, 4));
    let b = Tensor::from_vec((0..4).map(|_| rng.gen_range(-1.0..1.0)).collect::<Vec<f64>>(), 4, &Device::Cpu).unwrap();
    let ours = ops::add_bias(&x, &b).unwrap();
    let theirs = x.broadcast_add(&b).unwrap();
    assert_eq!(to2(&ours), to2(&theirs));
    let b2 = b.unsqueeze(0).unwrap();
    check_grad("add_bias", &[x.clone(), b2], &|t| ops::add_bias(&t[0], &t[1].squeeze(0).unwrap()).unwrap());
    let s = rand_t(&mut rng, (5, 6));
    let ours = to2(&ops::softmax_rows(&s, 3.0).unwrap());
    let theirs = to2(&candle_nn::ops::softmax(&(&s * 3.0).unwrap(), 1).unwrap());
    for (a, b) in ours.iter().flatten().zip(theirs.iter().flatten()) {
        assert!((a - b).abs() < 1e-15);
    }
    check_grad("softmax_rows", &[s], &|t| ops::softmax_rows(&t[0], 3.0).unwrap());
    // The matcher's fused scores + softmax, both argument orders (Π and Π_inv).
    let a = rand_t(&mut rng, (5, 3));
    let b = rand_t(&mut rng, (7, 3));
    check_grad("soft_map", &[a.clone(), b.clone()], &|t| ops::soft_map(&t[0], &t[1], 3.0).unwrap());
    check_grad("soft_map (swapped)", &[b, a], &|t| ops::soft_map(&t[0], &t[1], 3.0).unwrap());
}

#[test]
fn reference_segment_max_equals_the_kernel_with_gradients() {
    let (g, csr) = graph();
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let m = rand_t(&mut rng, (g.n_edges(), 4));
    assert_eq!(to2(&ops::segment_max_reference(&m, &csr).unwrap()), to2(&ops::segment_max(&m, &csr).unwrap()));
    check_grad("segment_max_reference", &[m], &|x| ops::segment_max_reference(&x[0], &csr).unwrap());
}

#[test]
fn vertex_max_concat_forward_and_gradient() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let h = rand_t(&mut rng, (7, 5));
    let p = rand_t(&mut rng, (7, 3));
    let x = to2(&ops::vertex_max_concat(&h, &p).unwrap());
    let (hv, pv) = (to2(&h), to2(&p));
    for i in 0..7 {
        let m = hv[i].iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let want: Vec<f64> = hv[i].iter().cloned().chain([m]).chain(pv[i].iter().cloned()).collect();
        assert_eq!(x[i], want);
    }
    check_grad("vertex_max_concat", &[h, p], &|t| ops::vertex_max_concat(&t[0], &t[1]).unwrap());
}

#[test]
fn packed_edge_weights_relu_and_row_normalisation_gradients() {
    use neuromorph::model::ops::{packed_edge_weights, Collapse};
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    // H = 4 rows; inputs [h (4), pooled copies (4), p (3)] → half = 11, collapsed C′ = 8.
    let w0 = rand_t(&mut rng, (4, 22));
    let ws = rand_t(&mut rng, (4, 22));
    for collapse in [None, Some(Collapse { h: 4, d: 3 })] {
        check_grad("packed_edge_weights", &[w0.clone(), ws.clone()], &|t| {
            packed_edge_weights(&t[0], &t[1], collapse).unwrap()
        });
    }
    // Away from the kink at 0 (central differences straddle it otherwise).
    let x = rand_t(&mut rng, (9, 6));
    let x = (x.sign().unwrap() * 0.1 + &x).unwrap();
    check_grad("relu_parallel", &[x], &|t| ops::relu_parallel(&t[0]).unwrap());
    let f = rand_t(&mut rng, (9, 6));
    check_grad("normalize_rows", &[f], &|t| neuromorph::model::ops::normalize_rows(&t[0]).unwrap());
}

//! The loss custom ops against analytic cases, slow references and finite differences (f64).

use crate::common;

use candle_core::{DType, Device, Tensor, Var};
use nalgebra::{Matrix3, Rotation3, Unit, Vector3};
use neuromorph::model::loss::{
    align_loss, arap_energies, arap_energy, arap_path_energies, arap_path_loss, geodesic_loss, geodesic_loss_plain,
    polar_rotation, polar_rotation_grad, polar_rotations, svd3, ArapGraph,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

type M3 = Matrix3<f64>;

fn random_rotation(rng: &mut ChaCha8Rng) -> M3 {
    let axis =
        Unit::new_normalize(Vector3::new(rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0)));
    Rotation3::from_axis_angle(&axis, rng.gen_range(-3.1..3.1)).into_inner()
}

fn random_matrix(rng: &mut ChaCha8Rng) -> M3 {
    M3::from_fn(|_, _| rng.gen_range(-1.0..1.0))
}

/// S = R0 · Q diag(σ1, σ2, ±σ3) Qᵀ: its rotational polar factor is exactly R0 (both signs).
fn with_known_rotation(rng: &mut ChaCha8Rng, sigma: [f64; 3], negative: bool) -> (M3, M3) {
    let r0 = random_rotation(rng);
    let q = random_rotation(rng);
    let d = M3::from_diagonal(&Vector3::new(sigma[0], sigma[1], if negative { -sigma[2] } else { sigma[2] }));
    (r0 * q * d * q.transpose(), r0)
}

fn max_abs(m: &M3) -> f64 {
    m.iter().fold(0.0f64, |a, &b| a.max(b.abs()))
}

#[test]
fn svd3_reconstructs_sorted_orthogonal() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut cases: Vec<M3> = (0..200).map(|_| random_matrix(&mut rng)).collect();
    // Rank-deficient, repeated and tiny singular values.
    cases.push(M3::zeros());
    cases.push(Vector3::new(1.0, 2.0, 3.0) * Vector3::new(-1.0, 0.5, 0.25).transpose());
    cases.push(with_known_rotation(&mut rng, [1.0, 1.0, 1.0], false).0);
    cases.push(with_known_rotation(&mut rng, [2.0, 1e-9, 0.0], true).0);
    cases.push(with_known_rotation(&mut rng, [1.0, 1.0 - 1e-12, 1e-14], true).0);
    cases.push(with_known_rotation(&mut rng, [1e-30, 1e-31, 1e-32], false).0);
    // Exactly zero rows/columns (planar 1-rings aligned with an axis).
    cases.push(M3::new(1.0, 0.5, 0.0, -0.2, 2.0, 0.0, 0.0, 0.0, 0.0));
    cases.push(M3::new(1.0, 0.5, 0.3, -0.2, 2.0, 0.1, 0.0, 0.0, 0.0));
    cases.push(M3::new(1.0, 0.0, 0.3, 0.0, 0.0, 0.0, 0.5, 0.0, 0.1));
    for s in &cases {
        let d = svd3(s);
        assert!(d.sigma[0] >= d.sigma[1] && d.sigma[1] >= d.sigma[2] && d.sigma[2] >= 0.0, "{:?}", d.sigma);
        let rec = d.u * M3::from_diagonal(&Vector3::from(d.sigma)) * d.w.transpose();
        let scale = max_abs(s).max(f64::MIN_POSITIVE);
        assert!(max_abs(&(rec - s)) <= 1e-14 * scale, "reconstruction {:e}", max_abs(&(rec - s)) / scale);
        assert!(max_abs(&(d.u.transpose() * d.u - M3::identity())) < 1e-14);
        assert!(max_abs(&(d.w.transpose() * d.w - M3::identity())) < 1e-14);
    }
}

#[test]
fn polar_rotation_matches_analytic_rotation() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for k in 0..400 {
        let negative = k % 2 == 1;
        let mut sig = [rng.gen_range(0.1..3.0), rng.gen_range(0.1..3.0), rng.gen_range(0.1..3.0)];
        sig.sort_by(|a, b| b.partial_cmp(a).unwrap());
        if k % 7 == 0 {
            sig[1] = sig[0] * (1.0 - 1e-10); // near-repeated
        }
        let (s, r0) = with_known_rotation(&mut rng, sig, negative);
        let r = polar_rotation(&s);
        // Conditioning of the polar factor: σ₁ / min(σ′_i + σ′_j).
        let cond = sig[0] / (sig[1] + if negative { -sig[2] } else { sig[2] }).min(sig[0] + sig[1]);
        assert!(max_abs(&(r - r0)) < 1e-14 * cond.max(1.0), "case {k}: {:e} (cond {cond:e})", max_abs(&(r - r0)));
        assert!((r.determinant() - 1.0).abs() < 1e-12);
    }
}

#[test]
fn polar_rotation_maximises_trace_slow_reference() {
    // Brute-force reference: no rotation near R does better on tr(RᵀS).
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..50 {
        let s = random_matrix(&mut rng);
        let r = polar_rotation(&s);
        let best = (r.transpose() * s).trace();
        for _ in 0..200 {
            let axis = Unit::new_normalize(Vector3::new(
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
            ));
            let p = Rotation3::from_axis_angle(&axis, rng.gen_range(-0.5..0.5)).into_inner();
            assert!(((r * p).transpose() * s).trace() <= best + 1e-12);
        }
    }
}

/// Central finite difference of L(S) = Σ C∘R(S) against polar_rotation_grad(S, C).
fn fd_check(s: &M3, c: &M3) -> f64 {
    let g = polar_rotation_grad(s, c);
    let h = 1e-6 * max_abs(s);
    let mut fd = M3::zeros();
    for i in 0..3 {
        for j in 0..3 {
            let mut sp = *s;
            sp[(i, j)] += h;
            let mut sm = *s;
            sm[(i, j)] -= h;
            fd[(i, j)] =
                (polar_rotation(&sp).component_mul(c).sum() - polar_rotation(&sm).component_mul(c).sum()) / (2.0 * h);
        }
    }
    max_abs(&(fd - g)) / max_abs(&fd).max(1e-300)
}

#[test]
fn polar_rotation_grad_matches_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut worst = [0.0f64; 4];
    for k in 0..300 {
        let c = random_matrix(&mut rng);
        let (s, label) = match k % 4 {
            0 => {
                let s = random_matrix(&mut rng);
                (s, 0)
            }
            1 => (with_known_rotation(&mut rng, [2.0, 1.2, 0.4], true).0, 1),
            // Near-repeated largest pair (regular for either sign).
            2 => (with_known_rotation(&mut rng, [1.0, 1.0 - 1e-4, 0.3], k % 8 == 2).0, 2),
            // Near-repeated smallest pair with det > 0 (regular: K uses σ2 + σ3).
            _ => (with_known_rotation(&mut rng, [1.5, 0.5, 0.5 - 1e-4], false).0, 3),
        };
        let err = fd_check(&s, &c);
        worst[label] = worst[label].max(err);
    }
    eprintln!("polar grad FD worst rel err [random, det<0, σ1≈σ2, σ2≈σ3 det>0]: {worst:?}");
    for w in worst {
        assert!(w < 1e-6, "{worst:?}");
    }
}

#[test]
fn polar_rotation_grad_guarded_at_singularity() {
    // det S < 0 with σ2 = σ3: the exact derivative is unbounded; the guarded one stays finite.
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (s, _) = with_known_rotation(&mut rng, [1.0, 0.5, 0.5], true);
    let g = polar_rotation_grad(&s, &random_matrix(&mut rng));
    assert!(g.iter().all(|x| x.is_finite()));
    assert_eq!(polar_rotation_grad(&M3::zeros(), &M3::identity()), M3::zeros());
}

fn mats_to_tensor(ms: &[M3], dtype: DType) -> Tensor {
    let v: Vec<f64> = ms.iter().flat_map(|m| (0..9).map(move |k| m[(k / 3, k % 3)])).collect();
    Tensor::from_vec(v, (ms.len(), 3, 3), &Device::Cpu).unwrap().to_dtype(dtype).unwrap()
}

#[test]
fn polar_op_forward_backward_match_scalar_functions() {
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    // Above the parallel threshold, so both code paths run.
    for count in [5usize, 700] {
        let ss: Vec<M3> = (0..count).map(|_| random_matrix(&mut rng)).collect();
        let cs: Vec<M3> = (0..count).map(|_| random_matrix(&mut rng)).collect();
        let var = Var::from_tensor(&mats_to_tensor(&ss, DType::F64)).unwrap();
        let r = polar_rotations(var.as_tensor()).unwrap();
        let loss = (r.clone() * mats_to_tensor(&cs, DType::F64)).unwrap().sum_all().unwrap();
        let grads = loss.backward().unwrap();
        let g = grads.get(var.as_tensor()).unwrap().flatten_all().unwrap().to_vec1::<f64>().unwrap();
        let rv = r.flatten_all().unwrap().to_vec1::<f64>().unwrap();
        for i in 0..count {
            let re = polar_rotation(&ss[i]);
            let ge = polar_rotation_grad(&ss[i], &cs[i]);
            for k in 0..9 {
                assert_eq!(rv[9 * i + k], re[(k / 3, k % 3)]);
                assert_eq!(g[9 * i + k], ge[(k / 3, k % 3)]);
            }
        }
        // f32 path agrees with f64 to f32 precision.
        let r32 = polar_rotations(&mats_to_tensor(&ss, DType::F32)).unwrap().to_dtype(DType::F64).unwrap();
        let d = (r32 - r).unwrap().abs().unwrap().max_all().unwrap().to_scalar::<f64>().unwrap();
        assert!(d < 1e-5, "{d}");
    }
    assert!(polar_rotations(&Tensor::zeros((4, 3, 2), DType::F32, &Device::Cpu).unwrap()).is_err());
}

// ---------------------------------------------------------------- ARAP

/// Icosahedron (closed, 12 vertices) plus an open 3×3-vertex grid patch beside it (boundary edges
/// have multiplicity 1), as one vertex set.
fn test_mesh() -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let (mut v, mut f) = common::icosahedron();
    for i in 0..3 {
        for j in 0..3 {
            v.push([4.0 + i as f64, j as f64, 0.1 * (i * j) as f64]);
        }
    }
    for i in 0..2u32 {
        for j in 0..2u32 {
            let a = 12 + 3 * i + j;
            f.push([a, a + 3, a + 1]);
            f.push([a + 1, a + 3, a + 4]);
        }
    }
    (v, f)
}

fn deform(v: &[[f64; 3]], rng: &mut ChaCha8Rng, amp: f64) -> Vec<[f64; 3]> {
    let r = random_rotation(rng);
    v.iter()
        .map(|p| {
            let q = r * Vector3::from(*p);
            [
                q[0] + amp * rng.gen_range(-1.0..1.0),
                q[1] + amp * rng.gen_range(-1.0..1.0),
                q[2] + amp * rng.gen_range(-1.0..1.0),
            ]
        })
        .collect()
}

/// Slow reference: the official loop over `neigh` (3F ordered pairs, duplicates kept), f64.
fn arap_reference(vn: &[[f64; 3]], vr: &[[f64; 3]], faces: &[[u32; 3]]) -> f64 {
    let neigh: Vec<(usize, usize)> = faces
        .iter()
        .map(|f| (f[0] as usize, f[1] as usize))
        .chain(faces.iter().map(|f| (f[0] as usize, f[2] as usize)))
        .chain(faces.iter().map(|f| (f[1] as usize, f[2] as usize)))
        .collect();
    let n = vn.len();
    let mut s = vec![M3::zeros(); n];
    let d = |v: &[[f64; 3]], a: usize, b: usize| Vector3::from(v[a]) - Vector3::from(v[b]);
    for &(a, b) in &neigh {
        let o = d(vn, a, b) * d(vr, a, b).transpose();
        s[a] += o;
        s[b] += o;
    }
    let r: Vec<M3> = s.iter().map(polar_rotation).collect();
    let mut e = 0.0;
    for &(a, b) in &neigh {
        let rb = (r[a] + r[b]) * 0.5;
        e += (d(vn, a, b) - rb * d(vr, a, b)).norm_squared();
    }
    let disp: f64 = vn.iter().zip(vr).map(|(p, q)| (Vector3::from(*p) - Vector3::from(*q)).norm_squared()).sum();
    e + 1e-6 * disp
}

fn to_tensor(v: &[[f64; 3]], dtype: DType) -> Tensor {
    Tensor::from_vec(v.iter().flatten().copied().collect::<Vec<_>>(), (v.len(), 3), &Device::Cpu)
        .unwrap()
        .to_dtype(dtype)
        .unwrap()
}

#[test]
fn arap_graph_multiplicities() {
    let (v, f) = test_mesh();
    let g = ArapGraph::from_faces(v.len(), &f).unwrap();
    // Icosahedron: 30 edges ×2; grid patch: 16 edges, 8 boundary (×1) + 8 interior... count directly.
    let total: f64 = g.edges().map(|(_, w)| w).sum();
    assert_eq!(total as usize, 3 * f.len());
    assert!(g.edges().all(|([a, b], _)| a < b));
    assert_eq!(g.edges().filter(|(e, _)| e[0] < 12).count(), 30);
    assert!(g.edges().filter(|(e, _)| e[0] < 12).all(|(_, w)| w == 2.0));
    assert!(g.edges().any(|(_, w)| w == 1.0));
    assert!(ArapGraph::from_faces(3, &[[0, 1, 3]]).is_err());
}

#[test]
fn arap_energy_matches_reference_and_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (v0, f) = test_mesh();
    let g = ArapGraph::from_faces(v0.len(), &f).unwrap();
    for amp in [0.0, 0.05, 0.4] {
        let v1 = deform(&v0, &mut rng, amp);
        for (vn, vr) in [(&v1, &v0), (&v0, &v1)] {
            let e_ref = arap_reference(vn, vr, &f);
            let a = Var::from_tensor(&to_tensor(vn, DType::F64)).unwrap();
            let b = Var::from_tensor(&to_tensor(vr, DType::F64)).unwrap();
            let e = arap_energy(a.as_tensor(), b.as_tensor(), &g).unwrap();
            let ev = e.to_scalar::<f64>().unwrap();
            assert!((ev - e_ref).abs() <= 1e-12 * e_ref.abs().max(1e-12), "amp {amp}: {ev} vs {e_ref}");
            if amp == 0.0 {
                continue;
            }
            let grads = e.backward().unwrap();
            for (var, which) in [(&a, 0), (&b, 1)] {
                let gv = grads.get(var.as_tensor()).unwrap().to_vec2::<f64>().unwrap();
                let mut worst: f64 = 0.0;
                let mut gmax: f64 = 0.0;
                for i in 0..vn.len() {
                    for c in 0..3 {
                        let h = 1e-6;
                        let eval = |delta: f64| {
                            let (mut p, mut q) = (vn.clone(), vr.clone());
                            if which == 0 {
                                p[i][c] += delta
                            } else {
                                q[i][c] += delta
                            }
                            arap_reference(&p, &q, &f)
                        };
                        let fd = (eval(h) - eval(-h)) / (2.0 * h);
                        worst = worst.max((fd - gv[i][c]).abs());
                        gmax = gmax.max(fd.abs());
                    }
                }
                eprintln!("ARAP amp {amp} grad arg{which}: max|FD − AD| = {worst:.3e} (max|grad| {gmax:.3e})");
                assert!(worst <= 1e-6 * gmax.max(1e-6), "arg{which}: {worst} vs {gmax}");
            }
        }
    }
}

#[test]
fn arap_batched_and_path_match_single_calls() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let (v0, f) = test_mesh();
    let g = ArapGraph::from_faces(v0.len(), &f).unwrap();
    let frames: Vec<Vec<[f64; 3]>> = (0..3).map(|_| deform(&v0, &mut rng, 0.1)).collect();
    let x = to_tensor(&v0, DType::F64);
    let ft: Vec<Tensor> = frames.iter().map(|fr| to_tensor(fr, DType::F64)).collect();
    let stacked = Tensor::stack(&ft, 0).unwrap();
    let energies = arap_path_energies(&x, &stacked, &g).unwrap().to_vec1::<f64>().unwrap();
    let mut seq = vec![v0.clone()];
    seq.extend(frames.iter().cloned());
    let mut expected = vec![];
    for k in 0..3 {
        expected.push(arap_reference(&seq[k], &seq[k + 1], &f));
        expected.push(arap_reference(&seq[k + 1], &seq[k], &f));
    }
    for (a, b) in energies.iter().zip(&expected) {
        assert!((a - b).abs() <= 1e-12 * b.abs(), "{a} vs {b}");
    }
    let total = arap_path_loss(&x, &stacked, &g).unwrap().to_scalar::<f64>().unwrap();
    assert!((total - expected.iter().sum::<f64>()).abs() <= 1e-12 * total);
    // arap_energies on a batch equals the single calls.
    let batch =
        arap_energies(&stacked, &Tensor::stack(&[&x, &x, &x], 0).unwrap(), &g).unwrap().to_vec1::<f64>().unwrap();
    for k in 0..3 {
        let single = arap_energy(&ft[k], &x, &g).unwrap().to_scalar::<f64>().unwrap();
        assert!((batch[k] - single).abs() <= 1e-13 * single);
    }
    assert!(arap_energy(&x.narrow(0, 0, 5).unwrap(), &x, &g).is_err());
}

// ---------------------------------------------------------------- alignment, geodesic

fn random_tensor(rng: &mut ChaCha8Rng, rows: usize, cols: usize) -> Tensor {
    let v: Vec<f64> = (0..rows * cols).map(|_| rng.gen_range(-1.0..1.0)).collect();
    Tensor::from_vec(v, (rows, cols), &Device::Cpu).unwrap()
}

fn row_softmax(t: &Tensor) -> Tensor {
    candle_nn::ops::softmax(t, 1).unwrap()
}

fn symmetric_distance(rng: &mut ChaCha8Rng, n: usize) -> Tensor {
    let a = random_tensor(rng, n, n).abs().unwrap();
    ((&a + a.t().unwrap()).unwrap() * 0.5).unwrap()
}

#[test]
fn align_loss_matches_reference() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let (n, m) = (7, 5);
    let pi = row_softmax(&(random_tensor(&mut rng, n, m) * 3.0).unwrap());
    let pi_inv = row_softmax(&(random_tensor(&mut rng, m, n) * 3.0).unwrap());
    let y = random_tensor(&mut rng, m, 3);
    let xt = random_tensor(&mut rng, n, 3);
    let pi_y = pi.matmul(&y).unwrap();
    let l = align_loss(&pi_y, &xt, &y, &pi_inv, 201.0).unwrap().to_scalar::<f64>().unwrap();
    let (pyv, xv, yv, piv) = (
        pi_y.to_vec2::<f64>().unwrap(),
        xt.to_vec2::<f64>().unwrap(),
        y.to_vec2::<f64>().unwrap(),
        pi_inv.to_vec2::<f64>().unwrap(),
    );
    let mut s = 0.0;
    for i in 0..n {
        for c in 0..3 {
            s += (pyv[i][c] - xv[i][c]).powi(2);
        }
    }
    for j in 0..m {
        for c in 0..3 {
            let px: f64 = (0..n).map(|i| piv[j][i] * xv[i][c]).sum();
            s += (yv[j][c] - px).powi(2);
        }
    }
    let expected = 201.0 / n as f64 * s;
    assert!((l - expected).abs() <= 1e-12 * expected, "{l} vs {expected}");
}

#[test]
fn geodesic_op_matches_plain_autograd_and_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(10);
    let (n, m) = (9, 6);
    let d_x = symmetric_distance(&mut rng, n);
    let d_y = symmetric_distance(&mut rng, m);
    let logits = Var::from_tensor(&(random_tensor(&mut rng, n, m) * 2.0).unwrap()).unwrap();
    let pi = row_softmax(logits.as_tensor());
    let fast = geodesic_loss(&pi, &d_y, &d_x, 50.0).unwrap();
    let plain = geodesic_loss_plain(&pi, &d_y, &d_x, 50.0).unwrap();
    let (fv, pv) = (fast.to_scalar::<f64>().unwrap(), plain.to_scalar::<f64>().unwrap());
    assert!((fv - pv).abs() <= 1e-13 * pv, "{fv} vs {pv}");
    let gf = fast.backward().unwrap().get(logits.as_tensor()).unwrap().to_vec2::<f64>().unwrap();
    let gp = plain.backward().unwrap().get(logits.as_tensor()).unwrap().to_vec2::<f64>().unwrap();
    let lv = logits.as_tensor().to_vec2::<f64>().unwrap();
    let eval = |l: &Vec<Vec<f64>>| {
        let t = Tensor::from_vec(l.iter().flatten().copied().collect::<Vec<_>>(), (n, m), &Device::Cpu).unwrap();
        geodesic_loss_plain(&row_softmax(&t), &d_y, &d_x, 50.0).unwrap().to_scalar::<f64>().unwrap()
    };
    let (mut worst_fd, mut worst_plain, mut gmax) = (0.0f64, 0.0f64, 0.0f64);
    for i in 0..n {
        for j in 0..m {
            let h = 1e-6;
            let (mut lp, mut lm) = (lv.clone(), lv.clone());
            lp[i][j] += h;
            lm[i][j] -= h;
            let fd = (eval(&lp) - eval(&lm)) / (2.0 * h);
            worst_fd = worst_fd.max((fd - gf[i][j]).abs());
            worst_plain = worst_plain.max((gp[i][j] - gf[i][j]).abs());
            gmax = gmax.max(fd.abs());
        }
    }
    eprintln!("geodesic grad: max|FD − op| {worst_fd:.3e}, max|plain − op| {worst_plain:.3e}, max|grad| {gmax:.3e}");
    assert!(worst_fd <= 1e-7 * gmax && worst_plain <= 1e-12 * gmax);
    // λ = 0 is an exact zero; an asymmetric D_Y takes the plain path and still agrees.
    assert_eq!(geodesic_loss(&pi, &d_y, &d_x, 0.0).unwrap().to_scalar::<f64>().unwrap(), 0.0);
    let d_y_asym = (d_y.clone() + random_tensor(&mut rng, m, m).affine(0.01, 0.0).unwrap()).unwrap();
    let a = geodesic_loss(&pi, &d_y_asym, &d_x, 50.0).unwrap().to_scalar::<f64>().unwrap();
    let b = geodesic_loss_plain(&pi, &d_y_asym, &d_x, 50.0).unwrap().to_scalar::<f64>().unwrap();
    assert!((a - b).abs() <= 1e-13 * b);
    assert!(geodesic_loss(&pi, &d_x, &d_x, 50.0).is_err());
}

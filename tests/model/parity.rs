//! Forward parity of the network with the official PyTorch code on the FAUST_r 000 → 001 pair at
//! 500 vertices (`shared/fixtures/parity/faust_000_001_n500.*`, official weights): normals, edge
//! semantics, Φ activations, F_X, F_Y, Π, Π_inv and the frames for num_timesteps 0, 1, 3, by both
//! the fast and the reference (naive) evaluation. Errors: max|a − b| / max|b| (the fixture's
//! definition) and max|a − b|.

use crate::common;

use std::collections::{BTreeSet, HashMap};

use candle_core::{DType, Device, Tensor};
use candle_nn::VarBuilder;
use neuromorph::model::{MeshGraph, NeuroMorph, NeuroMorphConfig, PairInput, ShapeInput};

struct Fixture {
    t: HashMap<String, Tensor>,
}

impl Fixture {
    fn load() -> Option<Self> {
        let dir = common::shared_dir()?.join("fixtures/parity/faust_000_001_n500.safetensors");
        if !dir.is_file() {
            return None;
        }
        Some(Self { t: candle_core::safetensors::load(&dir, &Device::Cpu).expect("fixture loads") })
    }
    fn get(&self, k: &str) -> &Tensor {
        self.t.get(k).unwrap_or_else(|| panic!("fixture lacks {k}"))
    }
    fn model(&self) -> NeuroMorph {
        let w: HashMap<String, Tensor> =
            self.t.iter().filter_map(|(k, v)| k.strip_prefix("weights.").map(|s| (s.to_string(), v.clone()))).collect();
        assert_eq!(w.len(), 2 * 29, "official state dict has 58 tensors");
        NeuroMorph::new(NeuroMorphConfig::default(), VarBuilder::from_tensors(w, DType::F32, &Device::Cpu)).unwrap()
    }
    fn faces(&self, s: &str) -> Vec<[u32; 3]> {
        self.get(&format!("input.{s}.faces"))
            .to_vec2::<i64>()
            .unwrap()
            .into_iter()
            .map(|f| [f[0] as u32, f[1] as u32, f[2] as u32])
            .collect()
    }
    fn verts(&self, s: &str) -> Vec<[f32; 3]> {
        self.get(&format!("input.{s}.vert")).to_vec2::<f32>().unwrap().into_iter().map(|v| [v[0], v[1], v[2]]).collect()
    }
    fn shape(&self, s: &str) -> ShapeInput {
        let v = self.verts(s);
        let f = self.faces(s);
        let nrm = neuromorph::geometry::vertex_normals_neuromorph(&v, &f);
        ShapeInput::from_arrays(&v, &nrm, &f, DType::F32, &Device::Cpu).unwrap()
    }
}

/// (max relative, max absolute) error of `a` against the reference `b`.
fn err(a: &Tensor, b: &Tensor) -> (f64, f64) {
    assert_eq!(a.dims(), b.dims(), "shape mismatch");
    let a: Vec<f64> = a.to_dtype(DType::F64).unwrap().flatten_all().unwrap().to_vec1().unwrap();
    let b: Vec<f64> = b.to_dtype(DType::F64).unwrap().flatten_all().unwrap().to_vec1().unwrap();
    let bmax = b.iter().fold(0f64, |m, v| m.max(v.abs()));
    let amax =
        a.iter().zip(&b).fold(0f64, |m, (x, y)| if (x - y).is_nan() { f64::INFINITY } else { m.max((x - y).abs()) });
    (amax / bmax, amax)
}

fn check(name: &str, a: &Tensor, b: &Tensor, tol_rel: f64) {
    let (r, ab) = err(a, b);
    println!("{name:<34} max-rel {r:.3e}  max-abs {ab:.3e}  (tol {tol_rel:.0e})");
    assert!(r <= tol_rel, "{name}: relative error {r:.3e} > {tol_rel:.0e}");
}

#[test]
fn normals_match_official() {
    let Some(fx) = Fixture::load() else {
        return common::skip("parity fixture not found");
    };
    for s in ["X", "Y"] {
        let v = fx.verts(s);
        let n = neuromorph::geometry::vertex_normals_neuromorph(&v, &fx.faces(s));
        let n = Tensor::from_vec(n.into_iter().flatten().collect::<Vec<f32>>(), (v.len(), 3), &Device::Cpu).unwrap();
        check(&format!("normal_{s}"), &n, fx.get(&format!("input.{s}.normal")), 1e-6);
    }
}

#[test]
fn deduplicated_edges_equal_official_edge_set() {
    let Some(fx) = Fixture::load() else {
        return common::skip("parity fixture not found");
    };
    for s in ["X", "Y"] {
        let ei = fx.get(&format!("input.{s}.edge_index")).to_vec2::<i64>().unwrap();
        let official: BTreeSet<(u32, u32)> = ei[0].iter().zip(&ei[1]).map(|(&j, &i)| (j as u32, i as u32)).collect();
        let n = fx.verts(s).len();
        let g = MeshGraph::from_faces(n, &fx.faces(s)).unwrap();
        let ours: Vec<(u32, u32)> = g.directed_edges().collect();
        let ours_set: BTreeSet<(u32, u32)> = ours.iter().copied().collect();
        assert_eq!(ours.len(), ours_set.len(), "{s}: our edges must be unique");
        assert_eq!(ours_set, official, "{s}: directed edge sets differ");
        // Closed mesh: every official directed edge appears exactly twice.
        assert_eq!(ei[0].len(), 2 * ours.len(), "{s}: official edge_index keeps every directed edge twice");
        println!("{s}: {} official messages, {} unique directed edges", ei[0].len(), ours.len());
    }
}

fn pred_frames(fx: &Fixture, t: usize) -> Tensor {
    // [n, 3, T] → [T, n, 3]
    fx.get(&format!("T{t}.point_pred_arr")).permute((2, 0, 1)).unwrap().contiguous().unwrap()
}

fn run_parity(naive: bool) {
    let Some(fx) = Fixture::load() else {
        return common::skip("parity fixture not found");
    };
    let model = fx.model();
    let (x, y) = (fx.shape("X"), fx.shape("Y"));
    let tag = if naive { "naive" } else { "fast" };
    for t in [0usize, 1, 3] {
        let input = PairInput { x: x.clone(), y: y.clone(), num_timesteps: t };
        let out = if naive { model.forward_reference(&input) } else { model.forward(&input) }.unwrap();
        if t == 0 {
            check(&format!("[{tag}] F_X_raw"), &out.feat_x, fx.get("match.F_X_raw"), 1e-4);
            check(&format!("[{tag}] F_Y_raw"), &out.feat_y, fx.get("match.F_Y_raw"), 1e-4);
            check(&format!("[{tag}] Pi"), &out.pi, fx.get("match.Pi"), 1e-4);
            check(&format!("[{tag}] Pi_inv"), &out.pi_inv, fx.get("match.Pi_inv"), 1e-4);
        }
        assert_eq!(out.times.len(), t + 1);
        check(&format!("[{tag}] T{t}.point_pred_arr"), &out.frames, &pred_frames(&fx, t), 1e-4);
    }
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn forward_fast_matches_official() {
    run_parity(false);
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn forward_reference_matches_official() {
    run_parity(true);
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn interpolator_input_and_displacement_match_official() {
    let Some(fx) = Fixture::load() else {
        return common::skip("parity fixture not found");
    };
    let model = fx.model();
    let x = fx.shape("X");
    // Feed the official ΠY so the interpolator is tested on its own.
    let pi_y = fx.get("match.Pi").matmul(fx.get("input.Y.vert")).unwrap();
    let inp = fx.get("act.rn_ec.T0.frame0.input");
    check(
        "rn_ec input [X, PiY-X, t]",
        &Tensor::cat(&[&x.vert, &(&pi_y - &x.vert).unwrap()], 1).unwrap(),
        &inp.narrow(1, 0, 6).unwrap(),
        1e-5,
    );
    let frames = model.interpolate(&x, &pi_y, &[1.0]).unwrap();
    let v = (frames.squeeze(0).unwrap() - &x.vert).unwrap();
    check("rn_ec V(1)", &v, fx.get("act.rn_ec.T0.frame0.fc_c"), 1e-4);
}

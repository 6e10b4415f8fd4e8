//! End-to-end training parity with the official code (fixture `faust_000_001_n500`): the gradient
//! of the total loss w.r.t. every parameter (num_timesteps 1, λ_geo 50) and three Adam steps
//! (num_timesteps 0, λ_geo 50): losses per step and the final weights.

use crate::common;

use std::collections::HashMap;

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::VarMap;
use neuromorph::model::loss::{neuromorph_loss, ArapGraph, LossConfig, LossInputs, LossTerms};
use neuromorph::model::optim::{Adam, ParamsAdam};
use neuromorph::model::{NeuroMorph, NeuroMorphConfig, PairInput, ShapeInput};

/// Per-tensor relative tolerance of the gradients (the fixture's independent PyTorch re-implementation
/// reaches 6.2e-4 on its worst tensor).
const GRAD_REL: f64 = 2e-3;

struct Fixture(HashMap<String, Tensor>);

impl Fixture {
    fn load() -> Option<Self> {
        let path = common::shared_dir()?.join("fixtures/parity/faust_000_001_n500.safetensors");
        path.is_file().then(|| Fixture(candle_core::safetensors::load(&path, &Device::Cpu).expect("fixture loads")))
    }
    fn get(&self, k: &str) -> &Tensor {
        self.0.get(k).unwrap_or_else(|| panic!("fixture lacks {k}"))
    }
    fn faces(&self, s: &str) -> Vec<[u32; 3]> {
        self.get(&format!("input.{s}.faces"))
            .to_vec2::<i64>()
            .unwrap()
            .into_iter()
            .map(|f| [f[0] as u32, f[1] as u32, f[2] as u32])
            .collect()
    }
    fn shape(&self, s: &str) -> ShapeInput {
        let v: Vec<[f32; 3]> = self
            .get(&format!("input.{s}.vert"))
            .to_vec2::<f32>()
            .unwrap()
            .into_iter()
            .map(|v| [v[0], v[1], v[2]])
            .collect();
        let f = self.faces(s);
        let nrm = neuromorph::geometry::vertex_normals_neuromorph(&v, &f);
        ShapeInput::from_arrays(&v, &nrm, &f, DType::F32, &Device::Cpu).unwrap()
    }
    /// A trainable model holding the official initial weights; parameters by official name.
    fn trainable_model(&self) -> (VarMap, NeuroMorph, Vec<(String, Var)>) {
        let (varmap, model) = NeuroMorph::init(NeuroMorphConfig::default(), 0, DType::F32, &Device::Cpu).unwrap();
        let mut params: Vec<(String, Var)> =
            varmap.data().lock().unwrap().iter().map(|(k, v)| (k.clone(), v.clone())).collect();
        params.sort_by(|a, b| a.0.cmp(&b.0));
        assert_eq!(params.len(), 58);
        for (name, var) in &params {
            var.set(self.get(&format!("weights.{name}"))).unwrap();
        }
        (varmap, model, params)
    }
}

fn loss_of(
    model: &NeuroMorph,
    fx: &Fixture,
    x: &ShapeInput,
    y: &ShapeInput,
    graph: &ArapGraph,
    num_timesteps: usize,
) -> LossTerms {
    let input = PairInput { x: x.clone(), y: y.clone(), num_timesteps };
    let out = model.forward(&input).unwrap();
    let inputs = LossInputs {
        x: &x.vert,
        y: &y.vert,
        frames: &out.frames,
        pi_y: &out.pi_y,
        pi: &out.pi,
        pi_inv: &out.pi_inv,
        graph,
        distances: Some((fx.get("input.X.D"), fx.get("input.Y.D"))),
    };
    neuromorph_loss(&inputs, &LossConfig { n_normalize: 201.0, lambda_geo: 50.0, lambda_arap: 1.0 }).unwrap()
}

fn vec64(t: &Tensor) -> Vec<f64> {
    t.to_dtype(DType::F64).unwrap().flatten_all().unwrap().to_vec1::<f64>().unwrap()
}

/// (max|a−b|/max|b|, max|a−b|).
fn err(a: &Tensor, b: &Tensor) -> (f64, f64) {
    assert_eq!(a.dims(), b.dims());
    let (a, b) = (vec64(a), vec64(b));
    let abs = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    let scale = b.iter().map(|y| y.abs()).fold(0.0, f64::max);
    (abs / scale.max(f64::MIN_POSITIVE), abs)
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn gradients_of_every_parameter_match_official() {
    let Some(fx) = Fixture::load() else { return common::skip("parity fixture not found") };
    let (x, y) = (fx.shape("X"), fx.shape("Y"));
    let graph = ArapGraph::from_faces(x.vert.dims()[0], &fx.faces("X")).unwrap();
    let (_vm, model, params) = fx.trainable_model();
    let terms = loss_of(&model, &fx, &x, &y, &graph, 1);
    let total = terms.total.to_scalar::<f32>().unwrap() as f64;
    let expected = vec64(fx.get("T1.loss_total"))[0];
    println!(
        "T1 geo50 total loss: ours {total:.8} official {expected:.8} rel {:.3e}",
        (total - expected).abs() / expected
    );
    assert!((total - expected).abs() <= 1e-4 * expected);
    let grads = terms.total.backward().unwrap();
    let (mut num, mut den, mut ours_sq, mut worst) = (0.0f64, 0.0f64, 0.0f64, (String::new(), 0.0f64));
    for (name, var) in &params {
        let ours = grads.get(var.as_tensor()).unwrap_or_else(|| panic!("no gradient for {name}"));
        let theirs = fx.get(&format!("grad.T1_geo50.{name}"));
        let (rel, abs) = err(ours, theirs);
        println!("grad {name:<40} worst rel {rel:.3e}  worst abs {abs:.3e}");
        let (a, b) = (vec64(ours), vec64(theirs));
        num += a.iter().zip(&b).map(|(p, q)| (p - q).powi(2)).sum::<f64>();
        den += b.iter().map(|q| q * q).sum::<f64>();
        ours_sq += a.iter().map(|p| p * p).sum::<f64>();
        if rel > worst.1 {
            worst = (name.clone(), rel);
        }
    }
    let global = (num / den).sqrt();
    // Official global gradient norm (fixture JSON, scalars.grad_T1_geo50_global_norm).
    let official_norm = 246.75819183860506;
    println!(
        "global rel L2 gradient error {global:.3e}; norm ours {:.6} official {official_norm:.6} (fixture tensors {:.6}); worst tensor {} {:.3e}",
        ours_sq.sqrt(),
        den.sqrt(),
        worst.0,
        worst.1
    );
    assert!((ours_sq.sqrt() - official_norm).abs() <= 1e-4 * official_norm);
    assert!(worst.1 <= GRAD_REL, "worst gradient {} rel {:.3e}", worst.0, worst.1);
    assert!(global <= 1e-4);
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn three_adam_steps_match_official() {
    let Some(fx) = Fixture::load() else { return common::skip("parity fixture not found") };
    let (x, y) = (fx.shape("X"), fx.shape("Y"));
    let graph = ArapGraph::from_faces(x.vert.dims()[0], &fx.faces("X")).unwrap();
    let (_vm, model, params) = fx.trainable_model();
    let mut adam = Adam::new(params.iter().map(|(_, v)| v.clone()).collect(), ParamsAdam::default()).unwrap();
    let loss_ref = vec64(fx.get("adam.loss"));
    let comp_ref = vec64(fx.get("adam.loss_comp"));
    for step in 0..3 {
        let terms = loss_of(&model, &fx, &x, &y, &graph, 0);
        let total = terms.total.to_scalar::<f32>().unwrap() as f64;
        let logged = terms.logged().unwrap();
        println!(
            "Adam step {}: loss {total:.7} official {:.7} (rel {:.2e}); components {logged:?} official {:?}",
            step + 1,
            loss_ref[step],
            (total - loss_ref[step]).abs() / loss_ref[step],
            &comp_ref[3 * step..3 * step + 3]
        );
        assert!((total - loss_ref[step]).abs() <= 1e-4 * loss_ref[step], "step {step}");
        for k in 1..3 {
            assert!(
                (logged[k] - comp_ref[3 * step + k]).abs() <= 1e-4 * comp_ref[3 * step + k].abs(),
                "step {step} comp {k}"
            );
        }
        adam.step(&terms.total.backward().unwrap()).unwrap();
    }
    let after = loss_of(&model, &fx, &x, &y, &graph, 0).total.to_scalar::<f32>().unwrap() as f64;
    let after_ref = vec64(fx.get("adam.loss_after"))[0];
    let after_rel = (after - after_ref).abs() / after_ref;
    println!("loss after 3 steps: {after:.7} official {after_ref:.7} (rel {after_rel:.2e})");
    // Final weights, and the updates θ₃ − θ₀ (≈ 3e-4 each, the meaningful part).
    let (mut worst_w, mut worst_d) = ((String::new(), 0.0f64), (String::new(), 0.0f64));
    let (mut flipped, mut count, mut num_all, mut den_all, mut max_abs) = (0usize, 0usize, 0.0f64, 0.0f64, 0.0f64);
    for (name, var) in &params {
        let ours = var.as_tensor();
        let theirs = fx.get(&format!("adam.weights.{name}"));
        let init = fx.get(&format!("weights.{name}"));
        let (rel_w, abs_w) = err(ours, theirs);
        let (a, b) = (vec64(&(ours - init).unwrap()), vec64(&(theirs - init).unwrap()));
        let num: f64 = a.iter().zip(&b).map(|(p, q)| (p - q).powi(2)).sum();
        let den: f64 = b.iter().map(|q| q * q).sum();
        let rel_d = (num / den.max(f64::MIN_POSITIVE)).sqrt();
        // An element whose update differs by more than lr went a different way in some step
        // (its gradient was within float noise of zero).
        flipped += a.iter().zip(&b).filter(|(p, q)| (*p - *q).abs() > 1e-4).count();
        count += a.len();
        num_all += num;
        den_all += den;
        max_abs = max_abs.max(abs_w);
        println!("adam {name:<40} weights worst rel {rel_w:.3e} abs {abs_w:.3e} | update rel L2 {rel_d:.3e}");
        if rel_w > worst_w.1 {
            worst_w = (name.clone(), rel_w);
        }
        if rel_d > worst_d.1 {
            worst_d = (name.clone(), rel_d);
        }
    }
    println!(
        "worst final-weight rel err {} {:.3e}; worst update rel L2 err {} {:.3e}",
        worst_w.0, worst_w.1, worst_d.0, worst_d.1
    );
    let global = (num_all / den_all).sqrt();
    println!("updates differing by more than lr: {flipped} of {count}; global update rel L2 err {global:.3e}; max |Δθ| {max_abs:.3e}");
    // Adam moves an element by at most ≈ lr per step whatever its gradient, so elements whose
    // gradient is within float noise of zero can legitimately end up to 3·lr apart; everything
    // else must agree. (Missing bias correction alone would give 3.16·lr per step.)
    assert!(max_abs <= 3.0 * 1e-4 + 1e-6, "max weight difference {max_abs:.3e}");
    assert!((flipped as f64) <= 1e-3 * count as f64, "{flipped} of {count} updates differ by > lr");
    assert!(global <= 2e-2, "global update error {global:.3e}");
    assert!(after_rel <= 1e-3, "loss after 3 steps rel {after_rel:.3e}");
}

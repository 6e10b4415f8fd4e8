//! The fast evaluation (split linear maps, collapsed pooled channel, shared time-invariant edge
//! term, fused kernels) against the reference evaluation, in f64 with the official weights on the
//! 500-vertex parity pair: outputs and the gradients of every parameter, both pooling modes.

use crate::common;

use std::collections::HashMap;

use candle_core::{DType, Device, Tensor, Var};
use neuromorph::model::{NeuroMorph, NeuroMorphConfig, PairInput, ShapeInput};
use rand::{Rng, SeedableRng};

fn max_rel(a: &Tensor, b: &Tensor) -> f64 {
    let a: Vec<f64> = a.flatten_all().unwrap().to_vec1().unwrap();
    let b: Vec<f64> = b.flatten_all().unwrap().to_vec1().unwrap();
    let bmax = b.iter().fold(0f64, |m, v| m.max(v.abs())).max(1e-300);
    a.iter().zip(&b).fold(0f64, |m, (x, y)| m.max((x - y).abs())) / bmax
}

fn rand_like(t: &Tensor, rng: &mut rand_chacha::ChaCha8Rng) -> Tensor {
    let v: Vec<f64> = (0..t.elem_count()).map(|_| rng.gen_range(-1.0..1.0)).collect();
    Tensor::from_vec(v, t.shape(), t.device()).unwrap()
}

fn run(global_pool: bool) {
    let Some(shared) = common::shared_dir() else {
        return common::skip("shared folder not found");
    };
    let path = shared.join("fixtures/parity/faust_000_001_n500.safetensors");
    if !path.is_file() {
        return common::skip("parity fixture not found");
    }
    let dev = Device::Cpu;
    let fx = candle_core::safetensors::load(&path, &dev).unwrap();
    let cfg = NeuroMorphConfig { global_pool, ..Default::default() };
    let (varmap, model) = NeuroMorph::init(cfg, 0, DType::F64, &dev).unwrap();
    for (k, v) in &fx {
        if let Some(name) = k.strip_prefix("weights.") {
            varmap.data().lock().unwrap()[name].set(&v.to_dtype(DType::F64).unwrap()).unwrap();
        }
    }
    let shape = |s: &str| {
        let v: Vec<[f32; 3]> =
            fx[&format!("input.{s}.vert")].to_vec2::<f32>().unwrap().into_iter().map(|r| [r[0], r[1], r[2]]).collect();
        let f: Vec<[u32; 3]> = fx[&format!("input.{s}.faces")]
            .to_vec2::<i64>()
            .unwrap()
            .into_iter()
            .map(|r| [r[0] as u32, r[1] as u32, r[2] as u32])
            .collect();
        let n = neuromorph::geometry::vertex_normals_neuromorph(&v, &f);
        ShapeInput::from_arrays(&v, &n, &f, DType::F64, &dev).unwrap()
    };
    let input = PairInput { x: shape("X"), y: shape("Y"), num_timesteps: 1 };
    let fast = model.forward(&input).unwrap();
    let naive = model.forward_reference(&input).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let (wf, wp, wq) =
        (rand_like(&fast.frames, &mut rng), rand_like(&fast.pi, &mut rng), rand_like(&fast.pi_inv, &mut rng));
    let loss = |o: &neuromorph::model::PairOutput| {
        ((&o.frames * &wf).unwrap().sum_all().unwrap()
            + ((&o.pi * &wp).unwrap().sum_all().unwrap() + (&o.pi_inv * &wq).unwrap().sum_all().unwrap()).unwrap())
        .unwrap()
    };
    for (name, a, b) in [
        ("feat_x", &fast.feat_x, &naive.feat_x),
        ("feat_y", &fast.feat_y, &naive.feat_y),
        ("pi", &fast.pi, &naive.pi),
        ("pi_inv", &fast.pi_inv, &naive.pi_inv),
        ("frames", &fast.frames, &naive.frames),
    ] {
        let e = max_rel(a, b);
        println!("global_pool={global_pool} {name:<8} fast vs naive max-rel {e:.2e}");
        assert!(e < 1e-10, "{name}: {e:.2e}");
    }
    let gf = loss(&fast).backward().unwrap();
    let gn = loss(&naive).backward().unwrap();
    let vars: HashMap<String, Var> = varmap.data().lock().unwrap().clone();
    let mut names: Vec<&String> = vars.keys().collect();
    names.sort();
    let mut worst = (0f64, String::new());
    for name in names {
        let (a, b) = (gf.get(&vars[name]).expect("fast grad"), gn.get(&vars[name]).expect("naive grad"));
        let e = max_rel(a, b);
        if e > worst.0 {
            worst = (e, name.clone());
        }
        assert!(e < 1e-8, "gradient of {name}: fast vs naive max-rel {e:.2e}");
    }
    println!("global_pool={global_pool} worst parameter gradient fast vs naive: {:.2e} ({})", worst.0, worst.1);
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn fast_equals_naive_with_gradients_channel_pool() {
    run(false);
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn fast_equals_naive_with_gradients_global_pool() {
    run(true);
}

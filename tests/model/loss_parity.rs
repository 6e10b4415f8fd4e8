//! Parity of the losses with the official PyTorch code (fixture `faust_000_001_n500`): the
//! fixture's own inputs, predictions and Π go in; every loss term, the standalone ARAP energies,
//! rotations and gradients must come out within the fixture's indicative float32 tolerances.

use crate::common;

use std::collections::HashMap;

use candle_core::{DType, Device, Tensor, Var};
use neuromorph::model::loss::{
    align_loss, arap_energy, arap_path_energies, arap_rotations, geodesic_loss, neuromorph_loss, ArapGraph, LossConfig,
    LossInputs,
};

/// Forward values: relative tolerance (fixture's indicative float32 tolerance).
const FWD_REL: f64 = 1e-4;
/// Gradients: relative tolerance per tensor (max|a − b| / max|b|).
const GRAD_REL: f64 = 1e-3;

fn fixture() -> Option<HashMap<String, Tensor>> {
    let Some(shared) = common::shared_dir() else {
        common::skip("../shared not found");
        return None;
    };
    let path = shared.join("fixtures/parity/faust_000_001_n500.safetensors");
    if !path.is_file() {
        common::skip("parity fixture faust_000_001_n500.safetensors missing");
        return None;
    }
    Some(candle_core::safetensors::load(&path, &Device::Cpu).expect("fixture loads"))
}

fn get<'a>(fx: &'a HashMap<String, Tensor>, name: &str) -> &'a Tensor {
    fx.get(name).unwrap_or_else(|| panic!("fixture lacks {name}"))
}

fn faces(fx: &HashMap<String, Tensor>, shape: &str) -> Vec<[u32; 3]> {
    get(fx, &format!("input.{shape}.faces"))
        .to_vec2::<i64>()
        .unwrap()
        .into_iter()
        .map(|f| [f[0] as u32, f[1] as u32, f[2] as u32])
        .collect()
}

/// (max relative error = max|a−b|/max|b|, max absolute error) of two tensors, printed.
fn compare(name: &str, ours: &Tensor, theirs: &Tensor) -> (f64, f64) {
    assert_eq!(ours.dims(), theirs.dims(), "{name}: shape");
    let a = ours.to_dtype(DType::F64).unwrap().flatten_all().unwrap().to_vec1::<f64>().unwrap();
    let b = theirs.to_dtype(DType::F64).unwrap().flatten_all().unwrap().to_vec1::<f64>().unwrap();
    let abs = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    let scale = b.iter().map(|y| y.abs()).fold(0.0, f64::max);
    let rel = abs / scale.max(f64::MIN_POSITIVE);
    eprintln!("{name:<34} worst rel {rel:.3e}  worst abs {abs:.3e}");
    (rel, abs)
}

fn scalar(t: &Tensor) -> Tensor {
    t.flatten_all().unwrap()
}

#[test]
fn arap_standalone_energy_rotations_and_gradients() {
    let Some(fx) = fixture() else { return };
    let x_faces = faces(&fx, "X");
    let v0 = get(&fx, "arap.vert_0");
    let vt = get(&fx, "arap.vert_t");
    let graph = ArapGraph::from_faces(v0.dims()[0], &x_faces).unwrap();
    // The official neigh list gives the same graph.
    let neigh: Vec<[u32; 2]> =
        get(&fx, "input.X.neigh").to_vec2::<i64>().unwrap().into_iter().map(|p| [p[0] as u32, p[1] as u32]).collect();
    assert_eq!(ArapGraph::from_pairs(v0.dims()[0], &neigh).unwrap(), graph);

    let mut worst = 0.0f64;
    for (dir, first, second) in [("fwd", vt, v0), ("rev", v0, vt)] {
        let a = Var::from_tensor(first).unwrap();
        let b = Var::from_tensor(second).unwrap();
        let e = arap_energy(a.as_tensor(), b.as_tensor(), &graph).unwrap();
        let (rel, _) = compare(&format!("arap.{dir}.E"), &scalar(&e), get(&fx, &format!("arap.{dir}.E")));
        assert!(rel <= FWD_REL, "arap.{dir}.E {rel}");
        let r = arap_rotations(first, second, &graph).unwrap();
        let (rel_r, _) = compare(&format!("arap.{dir}.R"), &r, get(&fx, &format!("arap.{dir}.R")));
        assert!(rel_r <= FWD_REL, "arap.{dir}.R {rel_r}");
        let grads = e.backward().unwrap();
        for (k, var) in [(0, &a), (1, &b)] {
            let name = format!("arap.{dir}.grad_arg{k}");
            let (rel, _) = compare(&name, grads.get(var.as_tensor()).unwrap(), get(&fx, &name));
            assert!(rel <= GRAD_REL, "{name} {rel}");
            worst = worst.max(rel);
        }
    }
    eprintln!("worst ARAP gradient rel err {worst:.3e}");
}

/// Frames [T,n,3] from the official point_pred_arr [n,3,T].
fn frames(fx: &HashMap<String, Tensor>, t: usize) -> Tensor {
    get(fx, &format!("T{t}.point_pred_arr")).permute((2, 0, 1)).unwrap().contiguous().unwrap()
}

#[test]
fn every_loss_term_matches_for_recorded_timesteps() {
    let Some(fx) = fixture() else { return };
    let x = get(&fx, "input.X.vert");
    let y = get(&fx, "input.Y.vert");
    let pi = get(&fx, "match.Pi");
    let pi_inv = get(&fx, "match.Pi_inv");
    let d_x = get(&fx, "input.X.D");
    let d_y = get(&fx, "input.Y.D");
    let graph = ArapGraph::from_faces(x.dims()[0], &faces(&fx, "X")).unwrap();
    let pi_y = pi.matmul(y).unwrap();

    for t in [0usize, 1, 3] {
        let fr = frames(&fx, t);
        // The 2(T+1) individual energies, official order.
        let calls = arap_path_energies(x, &fr, &graph).unwrap();
        let (rel, _) = compare(&format!("T{t}.arap_calls"), &calls, get(&fx, &format!("T{t}.arap_calls")));
        assert!(rel <= FWD_REL);
        for (lambda, suffix) in [(50.0, ""), (0.0, "_geo0")] {
            let inputs =
                LossInputs { x, y, frames: &fr, pi_y: &pi_y, pi, pi_inv, graph: &graph, distances: Some((d_x, d_y)) };
            let terms =
                neuromorph_loss(&inputs, &LossConfig { n_normalize: 201.0, lambda_geo: lambda, lambda_arap: 1.0 })
                    .unwrap();
            let (rel, _) = compare(
                &format!("T{t}.loss_total{suffix}"),
                &scalar(&terms.total),
                get(&fx, &format!("T{t}.loss_total{suffix}")),
            );
            assert!(rel <= FWD_REL);
            let comp =
                get(&fx, &format!("T{t}.loss_comp{suffix}")).to_dtype(DType::F64).unwrap().to_vec1::<f64>().unwrap();
            let logged = terms.logged().unwrap();
            let ours = Tensor::new(&logged, &Device::Cpu).unwrap();
            let (_, abs) = compare(
                &format!("T{t}.loss_comp{suffix}"),
                &ours,
                &Tensor::new(comp.as_slice(), &Device::Cpu).unwrap(),
            );
            // Entry 0 is ℓ − ℓ_align − ℓ_geo in float32 on both sides: compare it against a few
            // ulps of the total (cancellation); entries 1, 2 relative.
            let total = terms.total.to_dtype(DType::F64).unwrap().to_scalar::<f64>().unwrap();
            assert!(
                (logged[0] - comp[0]).abs() <= 8.0 * f32::EPSILON as f64 * total,
                "T{t}{suffix} arap part: abs {abs}"
            );
            for k in 1..3 {
                assert!((logged[k] - comp[k]).abs() <= FWD_REL * comp[k].abs().max(1e-30), "T{t}{suffix} comp {k}");
            }
            // The directly summed ARAP term against the official per-call energies.
            let direct: f64 = get(&fx, &format!("T{t}.arap_calls"))
                .to_dtype(DType::F64)
                .unwrap()
                .sum_all()
                .unwrap()
                .to_scalar()
                .unwrap();
            let ours_arap = terms.arap.to_dtype(DType::F64).unwrap().to_scalar::<f64>().unwrap();
            assert!((ours_arap - direct).abs() <= FWD_REL * direct, "T{t} arap {ours_arap} vs {direct}");
            if lambda == 0.0 {
                assert_eq!(logged[2], 0.0);
            }
        }
        // The terms one by one, through the public functions.
        let x_t = fr.get(fr.dims()[0] - 1).unwrap();
        let align = align_loss(&pi_y, &x_t, y, pi_inv, 201.0).unwrap();
        let (rel, _) = compare(
            &format!("T{t}.align"),
            &scalar(&align),
            &get(&fx, &format!("T{t}.loss_comp")).narrow(0, 1, 1).unwrap(),
        );
        assert!(rel <= FWD_REL);
    }
    let geo = geodesic_loss(pi, d_y, d_x, 50.0).unwrap();
    let (rel, _) = compare("geo (λ 50)", &scalar(&geo), &get(&fx, "T0.loss_comp").narrow(0, 2, 1).unwrap());
    assert!(rel <= FWD_REL);
}

//! Construction: official parameter names and count, PyTorch-default init bounds, determinism,
//! the time grid, config defaults and input validation.

use candle_core::{DType, Device, Tensor};
use neuromorph::model::{timesteps, MeshGraph, NeuroMorph, NeuroMorphConfig, PairInput, ShapeInput};

#[test]
fn parameter_names_count_and_init_bounds() {
    let (varmap, _) = NeuroMorph::init(NeuroMorphConfig::default(), 3, DType::F32, &Device::Cpu).unwrap();
    let data = varmap.data().lock().unwrap();
    assert_eq!(data.len(), 58);
    let total: usize = data.values().map(|v| v.elem_count()).sum();
    assert_eq!(total, 1_524_483, "spec §2.4 parameter count");
    for name in [
        "feat_module.fc_pos.weight",
        "feat_module.block_0.nn.fc_0.weight",
        "feat_module.block_4.nn.shortcut.weight",
        "rn_ec.fc_c.bias",
    ] {
        assert!(data.contains_key(name), "missing {name}");
    }
    assert!(!data.contains_key("feat_module.block_0.nn.shortcut.bias"), "the shortcut has no bias");
    assert_eq!(data["rn_ec.block_1.nn.fc_0.weight"].dims(), &[128, 526]);
    assert_eq!(data["feat_module.block_1.nn.fc_0.weight"].dims(), &[128, 524]);
    for (name, v) in data.iter() {
        let fan_in =
            if name.ends_with(".bias") { data[&name.replace(".bias", ".weight")].dims()[1] } else { v.dims()[1] };
        let k = 1.0 / (fan_in as f64).sqrt();
        let vals: Vec<f32> = v.flatten_all().unwrap().to_vec1().unwrap();
        let max = vals.iter().fold(0f32, |m, x| m.max(x.abs())) as f64;
        assert!(max <= k, "{name}: |w| up to {max} > 1/sqrt({fan_in})");
        if vals.len() >= 1000 {
            // Uniform on ±k: the extreme is close to k and the mean square is k²/3.
            let ms = vals.iter().map(|x| (*x as f64).powi(2)).sum::<f64>() / vals.len() as f64;
            assert!(max > 0.95 * k && (ms / (k * k / 3.0) - 1.0).abs() < 0.1, "{name}: not U(±1/sqrt(fan_in))");
        }
    }
    drop(data);
    let (v2, _) = NeuroMorph::init(NeuroMorphConfig::default(), 3, DType::F32, &Device::Cpu).unwrap();
    let (v3, _) = NeuroMorph::init(NeuroMorphConfig::default(), 4, DType::F32, &Device::Cpu).unwrap();
    let get = |m: &candle_nn::VarMap| {
        m.data().lock().unwrap()["rn_ec.block_2.nn.fc_1.weight"].flatten_all().unwrap().to_vec1::<f32>().unwrap()
    };
    assert_eq!(get(&varmap), get(&v2), "same seed, same weights");
    assert_ne!(get(&varmap), get(&v3), "another seed, other weights");
}

#[test]
fn zero_init_fc1_option_zeroes_only_fc1_weights() {
    let cfg = NeuroMorphConfig { zero_init_fc1: true, ..Default::default() };
    let (varmap, _) = NeuroMorph::init(cfg, 0, DType::F32, &Device::Cpu).unwrap();
    let data = varmap.data().lock().unwrap();
    for (name, v) in data.iter() {
        let zero = v.abs().unwrap().sum_all().unwrap().to_scalar::<f32>().unwrap() == 0.0;
        assert_eq!(zero, name.ends_with("fc_1.weight"), "{name}");
    }
}

#[test]
fn time_grid_is_k_over_t() {
    assert_eq!(timesteps(0), vec![1.0]);
    assert_eq!(timesteps(1), vec![0.5, 1.0]);
    assert_eq!(timesteps(3), vec![0.25, 0.5, 0.75, 1.0]);
    let t = timesteps(6);
    assert_eq!(t.len(), 7);
    assert_eq!(t[6], 1.0);
    assert_eq!(t[2], 3.0 / 7.0);
}

#[test]
fn config_defaults_and_serde() {
    let c = NeuroMorphConfig::default();
    assert_eq!((c.hidden, c.sigma, c.global_pool, c.zero_init_fc1), (128, 100.0, false, false));
    let parsed: NeuroMorphConfig = toml::from_str("global_pool = true").unwrap();
    assert!(parsed.global_pool && parsed.hidden == 128);
    assert!(toml::from_str::<NeuroMorphConfig>("hiden = 3").is_err(), "unknown keys are rejected");
}

#[test]
fn mismatched_inputs_are_errors_not_panics() {
    let dev = Device::Cpu;
    let (_, model) =
        NeuroMorph::init(NeuroMorphConfig { hidden: 8, ..Default::default() }, 0, DType::F32, &dev).unwrap();
    let faces = [[0u32, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]];
    let v = [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let good = ShapeInput::from_arrays(&v, &v, &faces, DType::F32, &dev).unwrap();
    let mut bad = good.clone();
    bad.graph = MeshGraph::from_faces(5, &faces).unwrap();
    assert!(model.features(&bad).is_err());
    let out = model.forward(&PairInput { x: good.clone(), y: good.clone(), num_timesteps: 2 }).unwrap();
    assert_eq!(out.frames.dims(), &[3, 4, 3]);
    assert_eq!(out.pi.dims(), &[4, 4]);
    let wrong = Tensor::zeros((3, 3), DType::F32, &dev).unwrap();
    assert!(model.interpolate(&good, &wrong, &[0.5]).is_err());
    assert!(model.interpolate(&good, &out.pi_y, &[]).is_err());
    assert!(ShapeInput::from_arrays(&v, &v[..3], &faces, DType::F32, &dev).is_err());
}

//! `neuromorph inspect-pair` against the official code's recorded outputs (parity fixture
//! `faust_000_001_n500`): the fixture's weights go to a file, the CLI runs on the fixture's
//! meshes, and Π's argmax, the loss and the predicted frames must match the official values.

use crate::common;

use std::collections::HashMap;

use assert_cmd::Command;
use candle_core::{DType, Device, Tensor};

fn fixture() -> Option<HashMap<String, Tensor>> {
    let p = common::shared_dir()?.join("fixtures/parity/faust_000_001_n500.safetensors");
    p.is_file().then(|| candle_core::safetensors::load(&p, &Device::Cpu).expect("fixture loads"))
}

/// `neuromorph inspect-pair` with `weights` on the fixture pair FAUST_r 000 → 001 (n = 500).
pub(crate) fn fixture_pair_command(weights: &std::path::Path) -> Command {
    let shared = common::shared_dir().expect("shared dir");
    let mut cmd = Command::cargo_bin("neuromorph").expect("binary built");
    cmd.arg("inspect-pair")
        .arg("--weights")
        .arg(weights)
        .arg("--x")
        .arg(shared.join("fixtures/parity/faust_000_n500.off"))
        .arg("--y")
        .arg(shared.join("fixtures/parity/faust_001_n500.off"));
    cmd
}

fn run(dir: &std::path::Path, weights: &std::path::Path, extra: &[&str]) -> serde_json::Value {
    let out = dir.join(format!("report{}.json", extra.join("_")));
    fixture_pair_command(weights).args(extra).arg("--json").arg(&out).assert().success();
    serde_json::from_slice(&std::fs::read(&out).expect("report written")).expect("valid JSON")
}

fn f64s(t: &Tensor) -> Vec<f64> {
    t.to_dtype(DType::F64).unwrap().flatten_all().unwrap().to_vec1().unwrap()
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn inspect_pair_matches_official_outputs() {
    let Some(fx) = fixture() else {
        return common::skip("parity fixture not found");
    };
    let dir = tempfile::tempdir().unwrap();
    // Official state-dict names, as a checkpoint converted from PyTorch would have them.
    let w: HashMap<String, Tensor> =
        fx.iter().filter_map(|(k, v)| k.strip_prefix("weights.").map(|s| (s.to_string(), v.clone()))).collect();
    assert_eq!(w.len(), 58);
    let weights = dir.path().join("weights.safetensors");
    candle_core::safetensors::save(&w, &weights).unwrap();

    let r = run(dir.path(), &weights, &["--timesteps", "1"]);
    assert_eq!(r["n_x"], 500);
    assert_eq!(r["num_timesteps"], 1);
    // Loss: official total with λ_geo = 0.
    let total = r["loss"]["total"].as_f64().unwrap();
    let official = f64s(&fx["T1.loss_total_geo0"])[0];
    assert!((total - official).abs() <= 1e-4 * official.abs(), "loss {total} vs official {official}");
    assert_eq!(r["loss"]["geo"].as_f64().unwrap(), 0.0);
    // Π argmax both ways: the official Π's argmax, up to near-ties in float32.
    let pi = &fx["match.Pi"];
    let am: Vec<u32> = pi.argmax(1).unwrap().to_vec1().unwrap();
    let am_inv: Vec<u32> = fx["match.Pi_inv"].argmax(1).unwrap().to_vec1().unwrap();
    let agree = |key: &str, reference: &[u32]| {
        let ours: Vec<u32> = r[key].as_array().unwrap().iter().map(|v| v.as_u64().unwrap() as u32).collect();
        assert_eq!(ours.len(), reference.len());
        let same = ours.iter().zip(reference).filter(|(a, b)| a == b).count();
        assert!(same * 100 >= 99 * reference.len(), "{key}: only {same}/{} agree", reference.len());
    };
    agree("argmax_pi", &am);
    agree("argmax_pi_inv", &am_inv);
    // Frames [T][n][3] against the official point_pred_arr [n, 3, T].
    let pred = f64s(&fx["T1.point_pred_arr"]);
    let frames = r["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 2);
    let mut max_err: f64 = 0.0;
    for (k, fr) in frames.iter().enumerate() {
        for (i, v) in fr.as_array().unwrap().iter().enumerate() {
            for c in 0..3 {
                let ours = v[c].as_f64().unwrap();
                max_err = max_err.max((ours - pred[(i * 3 + c) * 2 + k]).abs());
            }
        }
    }
    assert!(max_err < 1e-4, "frames differ from the official ones by {max_err}");
    assert_eq!(r["times"], serde_json::json!([0.5, 1.0]));

    // With the geodesic term: fast-marching distances stand in for the exact ones, so the
    // term is close to (not equal to) the official 2.2813.
    let r = run(dir.path(), &weights, &["--timesteps", "0", "--lambda-geo", "50"]);
    let geo = r["loss"]["geo"].as_f64().unwrap();
    let official_geo = f64s(&fx["T0.loss_comp"])[2];
    assert!((geo - official_geo).abs() < 0.1 * official_geo, "geo {geo} vs official {official_geo}");
    assert!(r["geodesics"].is_string());
}

#[test]
fn inspect_pair_rejects_missing_weights() {
    let dir = tempfile::tempdir().unwrap();
    Command::cargo_bin("neuromorph")
        .expect("binary built")
        .args(["inspect-pair", "--weights"])
        .arg(dir.path().join("absent.safetensors"))
        .args(["--x", "a.off", "--y", "b.off", "--json"])
        .arg(dir.path().join("o.json"))
        .assert()
        .failure();
    assert!(!dir.path().join("o.json").exists());
}

//! The portable path — the composition of candle's built-in ops that a GPU runs — checked on
//! the CPU: with `NEUROMORPH_PORTABLE_OPS=1` every CPU kernel refuses to run, so a command that
//! succeeds in that mode reached none of them, and its results must equal the kernels' own.
//! `inspect-pair` covers the forward pass and every loss term for T = 0, 1, 3 (the geodesic term
//! at T = 0); `train` covers the backward passes and Adam over a few steps.

use crate::common;

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use assert_cmd::Command;
use candle_core::{Device, Tensor};
use neuromorph::model::kernels::portable::PORTABLE_OPS_ENV;

/// `cmd` with the portable path switched on or off.
fn portable_env(mut cmd: Command, portable: bool) -> Command {
    if portable {
        cmd.env(PORTABLE_OPS_ENV, "1");
    } else {
        cmd.env_remove(PORTABLE_OPS_ENV);
    }
    cmd
}

fn neuromorph(portable: bool) -> Command {
    portable_env(Command::cargo_bin("neuromorph").expect("binary built"), portable)
}

fn fixture_weights(dir: &Path) -> Option<PathBuf> {
    let p = common::shared_dir()?.join("fixtures/parity/faust_000_001_n500.safetensors");
    if !p.is_file() {
        return None;
    }
    let fx = candle_core::safetensors::load(&p, &Device::Cpu).expect("fixture loads");
    let w: HashMap<String, Tensor> =
        fx.iter().filter_map(|(k, v)| k.strip_prefix("weights.").map(|s| (s.to_string(), v.clone()))).collect();
    let out = dir.join("weights.safetensors");
    candle_core::safetensors::save(&w, &out).unwrap();
    Some(out)
}

fn inspect(dir: &Path, weights: &Path, portable: bool, extra: &[&str]) -> serde_json::Value {
    let out = dir.join(format!("report_{portable}_{}.json", extra.join("_")));
    portable_env(super::cli_inspect_pair::fixture_pair_command(weights), portable)
        .args(extra)
        .arg("--json")
        .arg(&out)
        .assert()
        .success();
    serde_json::from_slice(&std::fs::read(&out).expect("report written")).expect("valid JSON")
}

fn u32s(v: &serde_json::Value) -> Vec<u64> {
    v.as_array().unwrap().iter().map(|x| x.as_u64().unwrap()).collect()
}

fn flat(v: &serde_json::Value, out: &mut Vec<f64>) {
    match v {
        serde_json::Value::Array(a) => a.iter().for_each(|x| flat(x, out)),
        x => out.push(x.as_f64().unwrap()),
    }
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn inspect_pair_on_the_portable_path_equals_the_kernels() {
    let dir = tempfile::tempdir().unwrap();
    let Some(weights) = fixture_weights(dir.path()) else {
        return common::skip("parity fixture not found");
    };
    for extra in [&["--timesteps", "0", "--lambda-geo", "50"][..], &["--timesteps", "1"], &["--timesteps", "3"]] {
        let kernels = inspect(dir.path(), &weights, false, extra);
        let portable = inspect(dir.path(), &weights, true, extra);
        for term in ["total", "arap", "align", "geo"] {
            let (a, b) = (kernels["loss"][term].as_f64().unwrap(), portable["loss"][term].as_f64().unwrap());
            assert!((a - b).abs() <= 1e-4 * a.abs().max(1e-12), "{extra:?} loss {term}: kernels {a}, portable {b}");
        }
        for key in ["argmax_pi", "argmax_pi_inv"] {
            let (a, b) = (u32s(&kernels[key]), u32s(&portable[key]));
            let same = a.iter().zip(&b).filter(|(x, y)| x == y).count();
            assert!(same * 1000 >= 999 * a.len(), "{extra:?} {key}: {same}/{} equal", a.len());
        }
        let (mut a, mut b) = (Vec::new(), Vec::new());
        flat(&kernels["frames"], &mut a);
        flat(&portable["frames"], &mut b);
        assert_eq!(a.len(), b.len());
        let max_err = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        assert!(max_err < 1e-4, "{extra:?}: frames differ by {max_err}");
    }
}

/// The total losses of `train_log.csv`'s Adam-step rows.
fn step_losses(out: &Path) -> Vec<f64> {
    let mut rdr = csv::Reader::from_path(out.join("train_log.csv")).expect("train log");
    let head = rdr.headers().unwrap().clone();
    let (kind, loss) =
        (head.iter().position(|h| h == "kind").unwrap(), head.iter().position(|h| h == "total").unwrap());
    rdr.records().map(|r| r.unwrap()).filter(|r| &r[kind] == "train").map(|r| r[loss].parse().unwrap()).collect()
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn training_on_the_portable_path_follows_the_kernels() {
    let Some(shared) = common::shared_dir() else {
        return common::skip("shared folder not found");
    };
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("shapes");
    std::fs::create_dir(&data).unwrap();
    for s in ["faust_000_n500.off", "faust_001_n500.off"] {
        let from = shared.join("fixtures/parity").join(s);
        if !from.is_file() {
            return common::skip("parity meshes not found");
        }
        std::fs::copy(from, data.join(s)).unwrap();
    }
    let mut losses = Vec::new();
    for portable in [false, true] {
        let out = dir.path().join(format!("train_{portable}"));
        neuromorph(portable)
            .arg("train")
            .arg("--data")
            .arg(&data)
            .args(["--resolution", "300", "--epochs", "3", "--pairs-per-epoch", "4", "--pairs-per-step", "2"])
            .args(["--validate-every", "0", "--hidden", "32", "--seed", "3", "--out"])
            .arg(&out)
            .assert()
            .success();
        losses.push(step_losses(&out));
    }
    let (kernels, portable) = (&losses[0], &losses[1]);
    assert!(kernels.len() >= 3, "step rows: {kernels:?}");
    assert_eq!(kernels.len(), portable.len());
    // Same data, seed and pairs: over these Adam steps only summation order differs.
    for (k, (a, b)) in kernels.iter().zip(portable).enumerate() {
        assert!((a - b).abs() <= 1e-5 * a.abs(), "step {k}: kernels {a}, portable {b}");
    }
}

//! The `train` stage in a pipeline: trains on a mesh folder, writes the checkpoint, log and
//! frames, and is cached on the next run; `neuromorph train --pipeline` runs the same stage.

use crate::train_support;

use assert_cmd::Command;

fn neuromorph() -> Command {
    Command::cargo_bin("neuromorph").expect("binary built")
}

#[test]
fn train_stage_runs_caches_and_writes_frames() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    train_support::write_blob_folder(&data, 4, 9);
    let toml = format!(
        r#"
[pipeline]
name = "t"
seed = 5
out = "{out}"

[[stage]]
kind = "train"
preset = "demo"
data = "{data}"
range = [0, 3]
val_data = "{data}"
val_range = [3, 4]
resolution = 60
epochs = 2
pairs_per_epoch = 4
schedule = [{{ from_epoch = 0, num_timesteps = 0, lambda_geo = 50.0 }}, {{ from_epoch = 1, num_timesteps = 1, lambda_geo = 0.0 }}]
frames = {{ pairs = 2, t = [0, 0.5, 1], format = "obj" }}
out = "train"
"#,
        out = dir.path().join("run").display(),
        data = data.display()
    );
    let file = dir.path().join("t.toml");
    std::fs::write(&file, toml).unwrap();
    let o = neuromorph().args(["-q", "run"]).arg(&file).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(stdout.contains("complete"), "{stdout}");
    let run = dir.path().join("run/train");
    assert!(run.join("ckpt_last.safetensors").is_file());
    let log = std::fs::read_to_string(run.join("train_log.csv")).unwrap();
    // 4 pairs per epoch in steps of 16: one step per epoch; validation after epoch 1 (every 2).
    assert_eq!(log.lines().filter(|l| l.starts_with("train,")).count(), 2, "{log}");
    assert_eq!(log.lines().filter(|l| l.starts_with("val,")).count(), 1, "{log}");
    // One validation shape has no X ≠ Y pair: the frames come from training pairs, 2 × 3 times.
    let frames = walk(&run.join("frames"));
    assert_eq!(frames.len(), 6, "{frames:?}");
    assert!(frames.iter().any(|p| p.ends_with("blob_0_to_blob_1/t0.500.obj")), "{frames:?}");
    let f0 = neuromorph::mesh::io::read_mesh(&run.join("frames/blob_0_to_blob_1/t0.000.obj")).unwrap();
    assert_eq!(f0.n_vertices(), 60);
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("run/manifest.json")).unwrap()).unwrap();
    let st = &manifest["stages"][0];
    assert_eq!(st["summary"]["pairs_seen"], 8, "{st}");

    let o = neuromorph().args(["-q", "run"]).arg(&file).output().unwrap();
    assert!(String::from_utf8_lossy(&o.stdout).contains("cached"), "{}", String::from_utf8_lossy(&o.stdout));

    // `train --pipeline` runs the same (cached) stage.
    let o = neuromorph().args(["-q", "train", "--pipeline"]).arg(&file).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("train  train  cached"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
}

fn walk(dir: &std::path::Path) -> Vec<String> {
    let mut v: Vec<String> = walkdir::WalkDir::new(dir)
        .into_iter()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_type().is_file())
        .map(|e| e.path().display().to_string())
        .collect();
    v.sort();
    v
}

/// The test error logged at every validation (`val_error`) is the evaluation protocol carried to
/// the training sub-meshes: on the same pairs it must agree with `match` + `evaluate` at full
/// resolution up to the rounding of the truth to sub-mesh vertices. Test-time adaptation (K Adam
/// steps on the pair) lowers that pair's loss and leaves the trained weights alone.
#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn test_error_in_the_log_matches_the_evaluation_and_adaptation_lowers_the_loss() {
    let dir = tempfile::tempdir().unwrap();
    let toml = format!(
        r#"
[pipeline]
name = "val-error"
seed = 3
out = "{out}"

[[stage]]
kind = "generate"
figure = "humanoid"
count = 4
out = "shapes"

[[stage]]
kind = "train"
preset = "demo"
data = "shapes"
range = [0, 2]
val_data = "shapes"
val_range = [2, 4]
val_truth = "shared_topology"
val_error_pairs = 2
val_error_points = 5000
resolution = 300
epochs = 2
pairs_per_epoch = 8
pairs_per_step = 2
validate_every = 1
out = "train"

[[stage]]
kind = "match"
shapes_dir = "shapes"
pairs = {{ list = [["humanoid_002", "humanoid_003"], ["humanoid_003", "humanoid_002"]] }}
out = "maps"

[[stage]]
kind = "evaluate"
shapes_dir = "shapes"
shapes = ["humanoid_002", "humanoid_003"]
ground_truth = {{ kind = "shared_topology" }}
pairs = "ordered"
methods = [{{ kind = "map_files", label = "neuromorph", dir = "maps", pattern = "{{source}}_to_{{target}}" }}]
out = "evaluation.json"
"#,
        out = dir.path().join("run").display()
    );
    let file = dir.path().join("v.toml");
    std::fs::write(&file, toml).unwrap();
    let o = neuromorph().args(["-q", "run"]).arg(&file).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let run = dir.path().join("run");
    let rows = neuromorph::train::log::TrainLog::read(&run.join("train/train_log.csv")).unwrap();
    let val: Vec<_> = rows.iter().filter(|r| r.kind == "val").collect();
    assert_eq!(val.len(), 2, "{rows:?}");
    for r in &val {
        let e = r.val_error.expect("test error logged");
        assert!((0.0..1.0).contains(&e), "{r:?}");
        assert!((0.0..=1.0).contains(&r.val_error_005.unwrap()), "{r:?}");
    }
    let cpu: Vec<f64> = rows.iter().map(|r| r.cpu_s).collect();
    assert!(cpu[0] > 0.0 && cpu.windows(2).all(|w| w[1] >= w[0]), "{cpu:?}");
    let eval: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("evaluation.json")).unwrap()).unwrap();
    let full = eval["methods"][0]["summary"]["mean_error"].as_f64().unwrap();
    let logged = val[1].val_error.unwrap();
    assert!((logged - full).abs() <= 0.2 * full + 0.02, "logged {logged}, evaluate {full}");

    // Test-time adaptation on one of the pairs, from the trained checkpoint.
    use neuromorph::train::{adapt_sample, adapt_to_pair, load_model, AdaptConfig, PairSample, Phase};
    let device = candle_core::Device::Cpu;
    let loaded = load_model(&run.join("train/ckpt_last.safetensors"), &device).unwrap();
    let prep = |s: &str| {
        let m = neuromorph::mesh::io::read_mesh(&run.join(format!("shapes/{s}.off"))).unwrap();
        neuromorph::infer::prepare_mesh(s, &m, 300).unwrap()
    };
    let (x, y) = (prep("humanoid_003"), prep("humanoid_002"));
    let (sx, sy) = (adapt_sample(&x).unwrap(), adapt_sample(&y).unwrap());
    let pair = PairSample { pair: 0, x: sx.clone(), y: sy.clone(), angle: 0.0 };
    let phase = Phase::new(0, 0, 50.0);
    let loss = |m: &neuromorph::model::NeuroMorph| {
        neuromorph::train::trainer::pair_loss(
            m,
            &pair,
            phase,
            neuromorph::model::loss::N_NORMALIZE,
            neuromorph::train::trainer::Trainable::All,
            &device,
        )
        .unwrap()
        .1
        .total
    };
    let before = loss(&loaded.model);
    let same = adapt_to_pair(&loaded, &sx, &sy, &AdaptConfig::new(0, 1e-3), &device).unwrap();
    assert_eq!(loss(&same), before);
    let adapted = adapt_to_pair(&loaded, &sx, &sy, &AdaptConfig::new(8, 1e-3), &device).unwrap();
    let after = loss(&adapted);
    assert!(after < 0.9 * before, "loss {before} → {after}");
    assert_eq!(loss(&loaded.model), before, "the trained weights changed");
}

/// A second `train` stage fine-tunes the first one's checkpoint (`init`, run-folder relative)
/// with the interpolator alone: it runs after the first, keeps every Φ weight, is cached on the
/// next run, and runs again when the checkpoint it starts from changes.
#[test]
fn interpolator_stage_fine_tunes_the_first_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    train_support::write_blob_folder(&data, 3, 4);
    let toml = |first_epochs: u32| {
        format!(
            r#"
[pipeline]
name = "ft"
seed = 5
out = "{out}"

[[stage]]
kind = "train"
preset = "demo"
data = "{data}"
resolution = 60
epochs = {first_epochs}
pairs_per_epoch = 4
out = "train"

[[stage]]
kind = "train"
name = "interpolator"
preset = "demo"
data = "{data}"
resolution = 60
init = "train/ckpt_last.safetensors"
trainable = "interpolator"
epochs = 1
pairs_per_epoch = 4
schedule = [{{ from_epoch = 0, num_timesteps = 3, lambda_geo = 0.0, lambda_arap = 10.0 }}]
out = "interpolator"
"#,
            out = dir.path().join("run").display(),
            data = data.display()
        )
    };
    let file = dir.path().join("ft.toml");
    let run = |epochs: u32| {
        std::fs::write(&file, toml(epochs)).unwrap();
        let o = neuromorph().args(["-q", "run"]).arg(&file).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout).to_string()
    };
    let first = run(1);
    assert!(!first.contains("cached"), "{first}");
    let params = |stage: &str| {
        let m = neuromorph::train::load_model(
            &dir.path().join("run").join(stage).join("ckpt_last.safetensors"),
            &candle_core::Device::Cpu,
        )
        .unwrap();
        let data = m.varmap.data().lock().unwrap();
        let mut v: Vec<(String, Vec<f32>)> = data
            .iter()
            .map(|(k, t)| (k.clone(), t.as_tensor().flatten_all().unwrap().to_vec1::<f32>().unwrap()))
            .collect();
        v.sort_by(|a, b| a.0.cmp(&b.0));
        v
    };
    let (base, tuned) = (params("train"), params("interpolator"));
    for ((name, a), (_, b)) in base.iter().zip(&tuned) {
        if name.starts_with("feat_module.") {
            assert!(a == b, "{name} changed in the interpolator stage");
        }
    }
    assert!(base.iter().zip(&tuned).any(|((n, a), (_, b))| n.starts_with("rn_ec.") && a != b), "Ψ did not move");
    let again = run(1);
    assert_eq!(again.matches("cached").count(), 2, "{again}");
    // Another first checkpoint: both stages run again.
    let changed = run(2);
    assert!(!changed.contains("cached"), "{changed}");
}

//! The `train` stage in a pipeline: trains on a mesh folder, writes the checkpoint, log and
//! frames, and is cached on the next run; `neuromorph train --pipeline` runs the same stage.

mod train_support;

use assert_cmd::Command;

fn neuromorph() -> Command {
    Command::cargo_bin("neuromorph").expect("binary built")
}

#[test]
fn train_stage_runs_caches_and_writes_frames() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    std::fs::create_dir_all(&data).unwrap();
    for (k, m) in train_support::poses(&train_support::blob(6, 12), 4, 9).iter().enumerate() {
        neuromorph::mesh::io::write_mesh(&data.join(format!("blob_{k}.off")), m).unwrap();
    }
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

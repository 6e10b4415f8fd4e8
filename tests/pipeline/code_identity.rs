//! Caching that sees code changes: the code identity the binary embeds covers its sources, and
//! a run folder written by another build is recomputed, never reused.

use std::path::{Path, PathBuf};

use assert_cmd::Command;
use serde_json::Value;

use crate::common;

/// The source hash `build.rs` computes, recomputed here from the files as they are now: same
/// list (`src/**`, `build.rs`, `Cargo.toml`, `Cargo.lock`, `.cargo/config.toml`), same order
/// (`/`-separated paths), same framing.
fn source_hash_now() -> String {
    let root = common::repo_root();
    let mut names: Vec<String> = walkdir::WalkDir::new(root.join("src"))
        .into_iter()
        .flatten()
        .filter(|e| e.file_type().is_file())
        .map(|e| e.path().strip_prefix(&root).unwrap().to_string_lossy().replace('\\', "/"))
        .collect();
    names.extend(
        ["build.rs", "Cargo.toml", "Cargo.lock", ".cargo/config.toml"]
            .into_iter()
            .filter(|f| root.join(f).is_file())
            .map(String::from),
    );
    names.sort();
    let mut h = blake3::Hasher::new();
    for n in names {
        let bytes = std::fs::read(root.join(&n)).unwrap();
        h.update(n.as_bytes());
        h.update(&[0]);
        h.update(&(bytes.len() as u64).to_le_bytes());
        h.update(&bytes);
    }
    h.finalize().to_hex().to_string()
}

fn version_field(field: &str) -> String {
    let o = Command::cargo_bin("neuromorph").unwrap().arg("--version").output().unwrap();
    let text = String::from_utf8(o.stdout).unwrap();
    text.lines()
        .find_map(|l| l.strip_prefix(&format!("{field}: ")))
        .unwrap_or_else(|| panic!("no {field:?} in --version:\n{text}"))
        .to_string()
}

#[test]
fn the_embedded_source_hash_is_the_hash_of_the_sources_built() {
    let embedded = version_field("source hash");
    assert_eq!(embedded, neuromorph::build_info::SOURCE_HASH);
    assert_eq!(embedded, source_hash_now(), "the binary was built from other sources than these");
    let code = version_field("code id");
    assert_eq!(code.len(), 64);
    assert_ne!(code, embedded, "the code id also covers the compiler and the CPU features");
}

/// The demo up to training, with two epochs.
fn pipeline(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(common::repo_root().join("pipelines/demo.toml")).unwrap();
    let cut = text.match_indices("[[stage]]").nth(4).map(|(i, _)| i).unwrap();
    let p = dir.join("demo.toml");
    std::fs::write(&p, text[..cut].replace("epochs = 40", "epochs = 2")).unwrap();
    p
}

fn run(pipeline: &Path, out: &Path) -> (String, String) {
    let o = Command::cargo_bin("neuromorph").unwrap().arg("run").arg(pipeline).arg("--out").arg(out).output().unwrap();
    let (stdout, stderr) = (String::from_utf8(o.stdout).unwrap(), String::from_utf8(o.stderr).unwrap());
    assert!(o.status.success(), "{stdout}\n{stderr}");
    (stdout, stderr)
}

#[test]
fn outputs_of_another_build_are_recomputed() {
    let d = tempfile::tempdir().unwrap();
    let p = pipeline(d.path());
    let out = d.path().join("run");
    run(&p, &out);
    let manifest_path = out.join("manifest.json");
    let m: Value = serde_json::from_slice(&std::fs::read(&manifest_path).unwrap()).unwrap();
    for s in m["stages"].as_array().unwrap() {
        assert_eq!(s["code"], neuromorph::build_info::CODE_ID, "{}", s["name"]);
    }
    let (stdout, _) = run(&p, &out);
    assert!(stdout.lines().all(|l| l.contains("cached")), "{stdout}");

    // What another build would have left: its code identity in every record (and so another
    // key), and a checkpoint of its own.
    let mut m = m;
    for s in m["stages"].as_array_mut().unwrap() {
        s["code"] = "0123456789abcdef".repeat(4).into();
        s["key"] = "f".repeat(64).into();
    }
    std::fs::write(&manifest_path, serde_json::to_vec_pretty(&m).unwrap()).unwrap();
    let ckpt = out.join("train/ckpt_last.safetensors");
    let mut ck = neuromorph::train::Checkpoint::load(&ckpt, &candle_core::Device::Cpu).unwrap();
    ck.meta.code = "0123456789abcdef".repeat(4);
    ck.save(&ckpt).unwrap();

    let (stdout, stderr) = run(&p, &out);
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines.len(), 4, "{stdout}");
    for l in &lines {
        assert!(l.contains("ran (code changed (outputs of build 0123456789ab, this is "), "{l}");
    }
    assert!(
        stderr.contains("was written by build 0123456789ab") && stderr.contains("training from scratch"),
        "{stderr}"
    );
    assert!(!stderr.contains("resumed"), "{stderr}");
    // Recomputed by this build: the same bytes as before (nothing really changed).
    let m2: Value = serde_json::from_slice(&std::fs::read(&manifest_path).unwrap()).unwrap();
    for (a, b) in m["stages"].as_array().unwrap().iter().zip(m2["stages"].as_array().unwrap()) {
        assert_eq!(a["outputs"], b["outputs"], "{}", a["name"]);
        assert_eq!(b["code"], neuromorph::build_info::CODE_ID);
    }
}

//! `neuromorph run`: outputs and manifest, per-stage caching (a second run is a no-op), re-runs
//! after a parameter change or a deleted/changed output, determinism, dry runs, sharding.

use std::path::{Path, PathBuf};

use assert_cmd::Command;
use serde_json::Value;

/// The demo's first two stages (generate, scan): the later stages (evaluate, report, ...) have
/// their own tests, and these caching tests stay fast and independent of them.
fn demo() -> PathBuf {
    static DEMO: std::sync::OnceLock<(tempfile::TempDir, PathBuf)> = std::sync::OnceLock::new();
    DEMO.get_or_init(|| {
        let text =
            std::fs::read_to_string(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("pipelines/demo.toml")).unwrap();
        let cut = text.match_indices("[[stage]]").nth(2).map_or(text.len(), |(i, _)| i);
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("demo.toml");
        std::fs::write(&p, &text[..cut]).unwrap();
        (d, p)
    })
    .1
    .clone()
}

/// Runs `neuromorph run <pipeline> --out <out> <extra>` and returns (exit code, stdout, stderr).
fn run(pipeline: &Path, out: &Path, extra: &[&str]) -> (i32, String, String) {
    let o = Command::cargo_bin("neuromorph")
        .unwrap()
        .arg("run")
        .arg(pipeline)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap();
    (o.status.code().unwrap_or(-1), String::from_utf8(o.stdout).unwrap(), String::from_utf8(o.stderr).unwrap())
}

fn run_ok(pipeline: &Path, out: &Path, extra: &[&str]) -> String {
    let (code, stdout, stderr) = run(pipeline, out, extra);
    assert_eq!(code, 0, "stdout:\n{stdout}\nstderr:\n{stderr}");
    stdout
}

fn manifest(out: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap()
}

/// The action word of each stage line (`ran`, `cached`, …), by stage name.
fn actions(stdout: &str) -> Vec<(String, String)> {
    stdout
        .lines()
        .map(|l| {
            let mut w = l.split_whitespace();
            let name = w.next().unwrap().to_string();
            let _kind = w.next();
            (name, w.next().unwrap_or("").to_string())
        })
        .collect()
}

fn pairs(v: &[(&str, &str)]) -> Vec<(String, String)> {
    v.iter().map(|(a, b)| (a.to_string(), b.to_string())).collect()
}

fn variant(dir: &Path, from: &str, to: &str) -> PathBuf {
    let text = std::fs::read_to_string(demo()).unwrap();
    assert!(text.contains(from));
    let p = dir.join("variant.toml");
    std::fs::write(&p, text.replace(from, to)).unwrap();
    p
}

fn shape_files(out: &Path) -> Vec<String> {
    let mut v: Vec<String> =
        std::fs::read_dir(out.join("shapes")).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    v.sort();
    v
}

#[test]
fn demo_writes_outputs_and_manifest_and_a_second_run_is_a_no_op() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("run");
    let first = run_ok(&demo(), &out, &[]);
    assert_eq!(actions(&first), pairs(&[("generate", "ran"), ("scan", "ran")]));
    assert_eq!(shape_files(&out).len(), 8);
    let csv = std::fs::read_to_string(out.join("scan.csv")).unwrap();
    assert_eq!(csv.lines().count(), 9, "{csv}");
    let m = manifest(&out);
    assert_eq!(m["pipeline"], "demo");
    assert_eq!(m["seed"], 42);
    for (s, name) in m["stages"].as_array().unwrap().iter().zip(["generate", "scan"]) {
        assert_eq!(s["name"], name);
        assert_eq!(s["status"], "complete");
        assert_eq!(s["cached"], false);
        assert_eq!(s["seed"].as_u64().unwrap(), neuromorph::pipeline::hash::derive_seed(42, name));
        assert!(s["tool_version"].as_str().unwrap().starts_with("neuromorph "));
        assert!(s["wall_s"].as_f64().unwrap() >= 0.0);
        for f in s["outputs"].as_array().unwrap() {
            let (size, hash) = neuromorph::pipeline::hash::hash_file(&out.join(f["path"].as_str().unwrap())).unwrap();
            assert_eq!((f["size"].as_u64().unwrap(), f["blake3"].as_str().unwrap()), (size, hash.as_str()));
        }
    }
    assert_eq!(m["stages"][0]["outputs"].as_array().unwrap().len(), 8);
    assert_eq!(m["stages"][0]["params"]["count"], 8);
    assert_eq!(m["stages"][1]["inputs"], m["stages"][0]["outputs"]);
    assert_eq!(m["stages"][1]["summary"]["ok"], 8);

    let csv_mtime = std::fs::metadata(out.join("scan.csv")).unwrap().modified().unwrap();
    let second = run_ok(&demo(), &out, &[]);
    assert_eq!(actions(&second), pairs(&[("generate", "cached"), ("scan", "cached")]));
    assert_eq!(std::fs::metadata(out.join("scan.csv")).unwrap().modified().unwrap(), csv_mtime);
    let m2 = manifest(&out);
    assert!(m2["stages"].as_array().unwrap().iter().all(|s| s["cached"] == true));
    assert_eq!(m2["stages"][1]["outputs"], m["stages"][1]["outputs"]);

    let dry = run_ok(&demo(), &out, &["--dry-run"]);
    assert_eq!(actions(&dry), pairs(&[("generate", "up"), ("scan", "up")]));
    let forced = run_ok(&demo(), &out, &["--force"]);
    assert_eq!(actions(&forced), pairs(&[("generate", "ran"), ("scan", "ran")]));
}

#[test]
fn a_changed_parameter_reruns_its_stage_and_those_after_it() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("run");
    run_ok(&demo(), &out, &[]);
    let fewer = variant(d.path(), "count = 8", "count = 5");
    let s = run_ok(&fewer, &out, &[]);
    assert_eq!(actions(&s), pairs(&[("generate", "ran"), ("scan", "ran")]));
    assert!(s.contains("parameters changed") && s.contains("inputs changed"), "{s}");
    assert_eq!(
        shape_files(&out),
        (0..5).map(|i| format!("humanoid_{i:03}.off")).collect::<Vec<_>>(),
        "stale shapes removed"
    );
    assert_eq!(std::fs::read_to_string(out.join("scan.csv")).unwrap().lines().count(), 6);
    assert_eq!(actions(&run_ok(&fewer, &out, &[])), pairs(&[("generate", "cached"), ("scan", "cached")]));

    // A parameter of the last stage re-runs only that stage.
    let json = variant(d.path(), "out = \"scan.csv\"", "out = \"scan.json\"");
    let s = run_ok(&json, &out, &[]);
    assert_eq!(actions(&s), pairs(&[("generate", "ran"), ("scan", "ran")]), "count went back to 8: {s}");
    let s = run_ok(&json, &out, &[]);
    assert_eq!(actions(&s), pairs(&[("generate", "cached"), ("scan", "cached")]));
    let pat = variant(d.path(), "dir = \"shapes\"", "dir = \"shapes\"\npatterns = [\"*_00[0-3].off\"]");
    let s = run_ok(&pat, &out, &[]);
    assert_eq!(actions(&s), pairs(&[("generate", "cached"), ("scan", "ran")]));
    assert_eq!(std::fs::read_to_string(out.join("scan.csv")).unwrap().lines().count(), 5);
}

#[test]
fn a_deleted_or_changed_output_reruns_its_stage() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("run");
    run_ok(&demo(), &out, &[]);
    let before = manifest(&out);

    std::fs::remove_file(out.join("scan.csv")).unwrap();
    let s = run_ok(&demo(), &out, &[]);
    assert_eq!(actions(&s), pairs(&[("generate", "cached"), ("scan", "ran")]));
    assert!(out.join("scan.csv").is_file());

    // A lost shape is rewritten (only it: the others come from the item ledger); the scan sees
    // identical content and stays cached.
    std::fs::remove_file(out.join("shapes/humanoid_003.off")).unwrap();
    let s = run_ok(&demo(), &out, &[]);
    assert_eq!(actions(&s), pairs(&[("generate", "ran"), ("scan", "cached")]));
    let m = manifest(&out);
    assert_eq!(m["stages"][0]["items"]["done"], 1);
    assert_eq!(m["stages"][0]["items"]["reused"], 7);
    assert_eq!(m["stages"][0]["outputs"], before["stages"][0]["outputs"]);

    std::fs::write(out.join("shapes/humanoid_001.off"), "tampered").unwrap();
    let s = run_ok(&demo(), &out, &[]);
    assert_eq!(actions(&s), pairs(&[("generate", "ran"), ("scan", "cached")]));
    assert!(s.contains("outputs changed"), "{s}");
    // A stray file in an owned output folder is removed.
    std::fs::write(out.join("shapes/stray.off"), "x").unwrap();
    let s = run_ok(&demo(), &out, &[]);
    assert_eq!(actions(&s), pairs(&[("generate", "ran"), ("scan", "cached")]));
    assert!(!out.join("shapes/stray.off").exists());
}

#[test]
fn same_seed_gives_identical_output_hashes() {
    let d = tempfile::tempdir().unwrap();
    let (a, b) = (d.path().join("a"), d.path().join("b"));
    run_ok(&demo(), &a, &[]);
    run_ok(&demo(), &b, &[]);
    let (ma, mb) = (manifest(&a), manifest(&b));
    for i in 0..2 {
        assert_eq!(ma["stages"][i]["outputs"], mb["stages"][i]["outputs"]);
        assert_eq!(ma["stages"][i]["key"], mb["stages"][i]["key"]);
    }
}

#[test]
fn dry_run_only_and_config_errors() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("run");
    let s = run_ok(&demo(), &out, &["--dry-run"]);
    assert_eq!(actions(&s), pairs(&[("generate", "would"), ("scan", "would")]));
    assert!(!out.exists(), "a dry run writes nothing");

    let (code, _, err) = run(&demo(), &out, &["--only", "scan"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("input shapes does not exist"), "{err}");
    let (code, _, err) = run(&demo(), &out, &["--only", "nope"]);
    assert_eq!(code, 2);
    assert!(err.contains("generate, scan"), "{err}");
    let s = run_ok(&demo(), &out, &["--only", "generate"]);
    assert_eq!(actions(&s), pairs(&[("generate", "ran"), ("scan", "not")]));
    let s = run_ok(&demo(), &out, &[]);
    assert_eq!(actions(&s), pairs(&[("generate", "cached"), ("scan", "ran")]));

    let bad = variant(d.path(), "count = 8", "count = 8\ncolour = \"red\"");
    let (code, _, err) = run(&bad, &out, &[]);
    assert_eq!(code, 2);
    assert!(err.starts_with("error: ") && err.contains("variant.toml:") && err.contains("colour"), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    let bad = variant(d.path(), "dir = \"shapes\"", "dir = \"elsewhere\"");
    let (code, _, err) = run(&bad, &out, &[]);
    assert_eq!(code, 2);
    assert!(err.contains("scan") && err.contains("elsewhere"), "{err}");
}

#[test]
fn shards_split_generation_and_a_full_run_completes_from_the_ledger() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("run");
    let s = run_ok(&demo(), &out, &["--shard", "0/2"]);
    assert_eq!(actions(&s), pairs(&[("generate", "ran"), ("scan", "waiting")]));
    assert_eq!(shape_files(&out), ["humanoid_000.off", "humanoid_002.off", "humanoid_004.off", "humanoid_006.off"]);
    assert!(out.join("manifest.shard-0-of-2.json").is_file() && !out.join("manifest.json").exists());
    run_ok(&demo(), &out, &["--shard", "1/2"]);
    assert_eq!(shape_files(&out).len(), 8);
    let s = run_ok(&demo(), &out, &[]);
    assert_eq!(actions(&s), pairs(&[("generate", "ran"), ("scan", "ran")]));
    let m = manifest(&out);
    assert_eq!(m["stages"][0]["items"]["reused"], 8);
    assert_eq!(m["stages"][0]["items"]["done"], 0);
    let (code, _, _) = run(&demo(), &out, &["--shard", "2/2"]);
    assert_eq!(code, 2);
}

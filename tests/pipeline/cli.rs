//! End-to-end tests of the `neuromorph` binary: help, generate, scan (good and broken files).

use std::path::Path;

use assert_cmd::Command;

fn neuromorph() -> Command {
    Command::cargo_bin("neuromorph").expect("binary built")
}

const TET: &str = "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";

/// Broken files, each with a fragment its error message must contain (loose enough to survive
/// reader rewrites, specific enough to show the cause is named).
fn broken_files() -> Vec<(&'static str, Vec<u8>)> {
    vec![
        ("garbage.off", b"\x00\xff\xfe garbage \x01 not a mesh".to_vec()),
        ("empty.off", Vec::new()),
        ("truncated.off", b"OFF\n4 4 0\n0 0 0\n1 0 0\n".to_vec()),
        ("wrong_counts.off", TET.replace("4 4 0", "4 6 0").into_bytes()),
        ("nan.off", TET.replace("1 0 0\n", "nan 0 0\n").into_bytes()),
        ("out_of_range.off", TET.replace("3 1 2 3", "3 1 2 9").into_bytes()),
        ("bad_number.off", TET.replace("0 1 0\n", "0 one 0\n").into_bytes()),
    ]
}

#[test]
fn help_of_every_subcommand() {
    let out = neuromorph().arg("--help").assert().success().get_output().stdout.clone();
    let text = String::from_utf8(out).unwrap();
    for sub in ["generate", "scan", "run"] {
        assert!(text.contains(sub), "top-level help lacks {sub}");
        let out = neuromorph().args([sub, "--help"]).assert().success().get_output().stdout.clone();
        let help = String::from_utf8(out).unwrap();
        assert!(help.contains("Usage: neuromorph"), "{sub}: {help}");
    }
    neuromorph().arg("frobnicate").assert().code(2);
}

#[test]
fn generate_writes_n_files_that_scan_reads() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("g");
    let stdout = neuromorph()
        .args(["generate", "--kind", "quadruped", "--count", "5", "--seed", "3", "--out"])
        .arg(&out)
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    let mut names: Vec<String> =
        std::fs::read_dir(&out).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    names.sort();
    assert_eq!(names, (0..5).map(|i| format!("quadruped_{i:03}.off")).collect::<Vec<_>>());
    assert_eq!(String::from_utf8(stdout).unwrap().lines().count(), 5);
    let csv = d.path().join("s.csv");
    neuromorph().arg("scan").arg(&out).arg("--out").arg(&csv).assert().success();
    let rows = read_csv(&csv);
    assert_eq!(rows.len(), 5);
    assert!(rows.iter().all(|r| r["status"] == "ok"));

    neuromorph().args(["generate", "--kind", "humanoid", "--count", "0", "--out"]).arg(&out).assert().code(2);
}

fn read_csv(path: &Path) -> Vec<std::collections::HashMap<String, String>> {
    let mut r = csv::Reader::from_path(path).unwrap();
    r.deserialize().map(|x| x.unwrap()).collect()
}

fn mixed_dir() -> tempfile::TempDir {
    let d = tempfile::tempdir().unwrap();
    std::fs::create_dir(d.path().join("sub")).unwrap();
    std::fs::write(d.path().join("good_a.off"), TET).unwrap();
    std::fs::write(d.path().join("sub/good_b.OFF"), TET).unwrap();
    std::fs::write(d.path().join("notes.txt"), "not scanned by default").unwrap();
    for (name, bytes) in broken_files() {
        std::fs::write(d.path().join(name), bytes).unwrap();
    }
    d
}

#[test]
fn scan_reports_every_bad_file_and_still_the_good_ones() {
    let d = mixed_dir();
    let csv = d.path().join("report.csv");
    let assert = neuromorph().arg("scan").arg(d.path()).arg("--out").arg(&csv).assert().success();
    let stderr = String::from_utf8(assert.get_output().stderr.clone()).unwrap();
    let rows = read_csv(&csv);
    let paths: Vec<&str> = rows.iter().map(|r| r["path"].as_str()).collect();
    let mut sorted = paths.clone();
    sorted.sort();
    assert_eq!(paths, sorted, "rows must be in sorted order");
    assert_eq!(rows.len(), 2 + broken_files().len(), "{paths:?}");
    assert!(!paths.contains(&"notes.txt"));
    for good in ["good_a.off", "sub/good_b.OFF"] {
        let r = rows.iter().find(|r| r["path"] == good).unwrap();
        assert_eq!(r["status"], "ok");
        assert_eq!((r["vertices"].as_str(), r["faces"].as_str(), r["genus"].as_str()), ("4", "4", "0"));
        assert_eq!(r["boundary_edges"], "0");
        assert!((r["total_area"].parse::<f64>().unwrap() - (1.5 + 0.5 * 3f64.sqrt())).abs() < 1e-12);
    }
    for (name, _) in broken_files() {
        let r = rows.iter().find(|r| r["path"] == name).unwrap_or_else(|| panic!("{name} missing"));
        assert_ne!(r["status"], "ok", "{name}");
        assert!(!r["status"].is_empty() && r["vertices"].is_empty(), "{name}: {r:?}");
        assert!(stderr.contains(&format!("failed: {name}: ")), "{name} not in summary:\n{stderr}");
    }
    assert!(stderr.contains("2 ok, 7 failed"), "{stderr}");
    let status = |n: &str| rows.iter().find(|r| r["path"] == n).unwrap()["status"].clone();
    assert!(status("nan.off").contains("non-finite"), "{}", status("nan.off"));
    assert!(status("out_of_range.off").contains("vertex 9"), "{}", status("out_of_range.off"));
    assert!(status("bad_number.off").contains("one"), "{}", status("bad_number.off"));
}

#[test]
fn scan_table_json_and_patterns() {
    let d = mixed_dir();
    let out = neuromorph().arg("scan").arg(d.path()).assert().success().get_output().stdout.clone();
    let table = String::from_utf8(out).unwrap();
    assert!(table.lines().next().unwrap().starts_with("path"));
    for (name, _) in broken_files() {
        assert!(table.lines().any(|l| l.starts_with(name) && !l.trim_end().ends_with(" ok")), "{name}:\n{table}");
    }
    let json = d.path().join("r.json");
    neuromorph().arg("scan").arg(d.path()).arg("--out").arg(&json).assert().success();
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    assert_eq!((v["n_ok"].as_u64(), v["n_failed"].as_u64()), (Some(2), Some(7)));
    assert_eq!(v["files"][0]["path"], "bad_number.off");

    let csv = d.path().join("p.csv");
    neuromorph().arg("scan").arg(d.path()).args(["--pattern", "good_*", "--out"]).arg(&csv).assert().success();
    assert_eq!(read_csv(&csv).iter().map(|r| r["path"].clone()).collect::<Vec<_>>(), ["good_a.off"]);
    neuromorph().arg("scan").arg(d.path()).args(["--out", "x.txt"]).assert().code(2);
    neuromorph().arg("scan").arg(d.path()).args(["--pattern", "a["]).assert().code(2);
}

#[test]
fn scan_exit_codes() {
    let d = tempfile::tempdir().unwrap();
    let a = neuromorph().arg("scan").arg(d.path()).assert().code(1);
    assert!(String::from_utf8_lossy(&a.get_output().stderr).contains("no matching files"));
    let a = neuromorph().arg("scan").arg(d.path().join("missing")).assert().code(2);
    let err = String::from_utf8_lossy(&a.get_output().stderr).to_string();
    assert!(err.starts_with("error: ") && err.contains("missing") && err.lines().count() == 1, "{err}");
    std::fs::write(d.path().join("bad.off"), "nope").unwrap();
    neuromorph().arg("scan").arg(d.path()).assert().code(1);
}

use crate::common;

/// Scan of the real collections: every FAUST_r shape is a closed genus-0 surface of unit area
/// (the official normalisation), and the camel's non-manifold edge counts and areas agree with
/// trimesh (independent reference, run live).
#[test]
fn scan_of_real_data_agrees_with_trimesh() {
    let Some(shared) = common::shared_dir() else { return common::skip("../shared not present") };
    let d = tempfile::tempdir().unwrap();
    let faust = d.path().join("faust.csv");
    neuromorph().arg("scan").arg(shared.join("data/faust_r/shapes")).arg("--out").arg(&faust).assert().success();
    let rows = read_csv(&faust);
    assert_eq!(rows.len(), 100);
    for r in &rows {
        assert_eq!((r["status"].as_str(), r["genus"].as_str(), r["components"].as_str()), ("ok", "0", "1"), "{r:?}");
        assert!((r["total_area"].parse::<f64>().unwrap() - 1.0).abs() < 1e-9, "{r:?}");
    }

    let Some(python) = common::oracle_python() else { return common::skip("oracle python not present") };
    let camel = shared.join("data/camel_gallop");
    let csv = d.path().join("camel.csv");
    neuromorph().arg("scan").arg(&camel).arg("--out").arg(&csv).assert().success();
    let rows = read_csv(&csv);
    let script = r#"
import sys, glob, os, numpy as np, trimesh
for f in sorted(glob.glob(os.path.join(sys.argv[1], '*.off'))):
    m = trimesh.load(f, process=False)
    _, c = np.unique(np.sort(m.edges, axis=1), axis=0, return_counts=True)
    print(os.path.basename(f), len(m.vertices), int((c > 2).sum()), int((c == 1).sum()), repr(float(m.area)))
"#;
    let out = std::process::Command::new(python).arg("-c").arg(script).arg(&camel).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(text.lines().count(), rows.len());
    for line in text.lines() {
        let f: Vec<&str> = line.split_whitespace().collect();
        let r = rows.iter().find(|r| r["path"] == f[0]).unwrap();
        assert_eq!(
            (r["vertices"].as_str(), r["non_manifold_edges"].as_str(), r["boundary_edges"].as_str()),
            (f[1], f[2], f[3])
        );
        let (a, b) = (r["total_area"].parse::<f64>().unwrap(), f[4].parse::<f64>().unwrap());
        assert!((a - b).abs() < 1e-9 * b, "{}: {a} vs {b}", f[0]);
        assert_eq!(r["genus"].is_empty(), f[2] != "0", "genus only for closed manifold meshes");
    }
}

//! A nightly benchmark end to end, on generated humanoids (shared topology: the truth is the
//! identity): run from a foreign working directory with data paths relative to the pipeline file,
//! twice with the same maps (both recorded, no regression, a trend with two points per line),
//! then with random maps passed off as the model through `--set` (flagged, exit 3, the metric and
//! the worst pairs named); `neuromorph compare` of the two run folders prints and draws the same.

use std::path::Path;

use assert_cmd::Command;

fn neuromorph(cwd: &Path) -> Command {
    let mut c = Command::cargo_bin("neuromorph").expect("binary built");
    c.current_dir(cwd);
    c
}

const PIPELINE: &str = r#"
[pipeline]
name = "nightly-test"
seed = 3
out = "../runs/night"          # beside the pipeline file's folder

[[stage]]
kind = "refine"
name = "refine_nn"
shapes_dir = "../data"         # relative to this file, not to the run folder or the cwd
init = "nearest_neighbour"
pairs = "unordered"
zoomout = { k_init = 10, k_final = 20, step = 5, subsample = 200 }
out = "refined_nn"

[[stage]]
kind = "evaluate"
shapes_dir = "../data"
shapes = ["humanoid_000", "humanoid_001", "humanoid_002", "humanoid_003"]
ground_truth = { kind = "shared_topology" }
pairs = "unordered"
max_points = 300
methods = [
  { kind = "nearest_neighbour" },
  { kind = "map_files", label = "model", dir = "refined_nn" },
]
out = "evaluation.json"

[[stage]]
kind = "history"
file = "../history/nightly.jsonl"
out = "history"

[[stage]]
kind = "report"
history = "history"
out = "report"
"#;

fn out_str(o: &std::process::Output) -> String {
    format!("{}\n{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))).unwrap()
}

fn history_lines(root: &Path) -> usize {
    std::fs::read_to_string(root.join("history/nightly.jsonl")).unwrap().lines().count()
}

#[test]
fn nightly_runs_are_recorded_compared_and_regressions_exit_3() {
    let root = tempfile::tempdir().unwrap();
    let root = root.path();
    for d in ["pipes", "elsewhere"] {
        std::fs::create_dir_all(root.join(d)).unwrap();
    }
    let o = neuromorph(root)
        .args(["-q", "generate", "--kind", "humanoid", "--count", "4", "--format", "off", "--out", "data"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", out_str(&o));
    std::fs::write(root.join("pipes/nightly.toml"), PIPELINE).unwrap();
    let cwd = root.join("elsewhere");

    // Night 1 and night 2: same inputs, no --out (the file's `out`, relative to the file).
    for night in 1..=2 {
        let o = neuromorph(&cwd).args(["run", "../pipes/nightly.toml", "--fail-on-regression"]).output().unwrap();
        assert_eq!(o.status.code(), Some(0), "night {night}: {}", out_str(&o));
        assert_eq!(history_lines(root), night);
        if night == 2 {
            let s = String::from_utf8_lossy(&o.stdout);
            assert!(s.contains("refine_nn") && s.contains("cached"), "{s}");
        }
    }
    let run = root.join("runs/night");
    let cmp = json(&run.join("history/comparison.json"));
    assert_eq!(cmp["regressed"], false, "{cmp}");
    assert!(cmp["baseline"].is_object(), "{cmp}");
    let record = json(&run.join("history/record.json"));
    assert_eq!(record["benchmark"], "nightly-test");
    assert!(record["git_commit"].as_str().is_some_and(|c| !c.is_empty()));
    assert!(record["machine"]["logical_cpus"].as_u64().unwrap() >= 1);
    let methods = record["evaluations"][0]["methods"].as_array().unwrap();
    assert_eq!(methods.len(), 2);
    assert_eq!(methods[1]["pairs"].as_object().unwrap().len(), 6);
    assert!(record["inputs"].as_object().unwrap().keys().any(|k| k.ends_with("data")), "{record}");
    assert!(!record["inputs"].as_object().unwrap().keys().any(|k| k.contains("refined_nn")), "{record}");
    // The trend: two methods × five plots (mean, three thresholds, AUC), a marker per night.
    let html = std::fs::read_to_string(run.join("report/report.html")).unwrap();
    let trend = &html[html.find("id=\"trend\"").expect("trend section")..];
    let trend = &trend[..trend.find("</section>").unwrap()];
    assert!(trend.contains("No regression"), "{trend:.400}");
    assert_eq!(trend.matches("<circle").count(), 2 * 5 * 2, "{trend:.2000}");

    // Night 3, in another run folder: random maps as the "model".
    let bad = root.join("runs/bad");
    let random_night = |flags: &[&str]| {
        neuromorph(&cwd)
            .args(["run", "../pipes/nightly.toml", "--out"])
            .arg(&bad)
            .args([
                "--set",
                r#"evaluate.methods=[{ kind = "nearest_neighbour" }, { kind = "random", seed = 1, label = "model" }]"#,
            ])
            .args(flags)
            .output()
            .unwrap()
    };
    let o = random_night(&["--fail-on-regression"]);
    let text = out_str(&o);
    assert_eq!(o.status.code(), Some(3), "{text}");
    assert!(
        text.contains("regression: model") && text.contains("mean_error") && text.contains("worst pairs"),
        "{text}"
    );
    assert_eq!(history_lines(root), 3);
    let cmp = json(&bad.join("history/comparison.json"));
    assert_eq!(cmp["regressed"], true);
    assert_eq!(cmp["worst_pairs"]["evaluation.json/model"].as_array().unwrap().len(), 5, "{cmp}");
    assert!(std::fs::read_to_string(bad.join("report/report.html")).unwrap().contains("Regressed"));
    // Without the flag, the same night exits 0 (a warning only).
    let o = random_night(&["-q"]);
    assert_eq!(o.status.code(), Some(0), "{}", out_str(&o));

    // compare: the same verdict between the two folders, as text and as a page with both curves.
    let page = root.join("compare.html");
    let o = neuromorph(&cwd)
        .arg("compare")
        .arg(&run)
        .arg(&bad)
        .arg("--html")
        .arg(&page)
        .arg("--fail-on-regression")
        .output()
        .unwrap();
    let text = out_str(&o);
    assert_eq!(o.status.code(), Some(3), "{text}");
    assert!(text.contains("REGRESSED") && text.contains("model"), "{text}");
    let html = std::fs::read_to_string(&page).unwrap();
    assert!(html.contains("id=\"comparison-curves\"") && html.contains("A: model") && html.contains("B: model"));
    let o = neuromorph(&cwd).arg("compare").arg(&run).arg(&run).arg("--html").arg(&page).output().unwrap();
    assert_eq!(o.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&o.stdout).contains("no regression"));
}

#[test]
fn set_and_skip_are_checked() {
    let root = tempfile::tempdir().unwrap();
    let p = root.path().join("p.toml");
    std::fs::write(&p, PIPELINE).unwrap();
    let o = neuromorph(root.path()).args(["run", "p.toml", "--dry-run", "--set", "nosuch.key=1"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(out_str(&o).contains("no stage named `nosuch`"), "{}", out_str(&o));
    let o = neuromorph(root.path()).args(["run", "p.toml", "--dry-run", "--skip", "nosuch"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", out_str(&o));
    let o = neuromorph(root.path())
        .args(["run", "p.toml", "--dry-run", "--set", "evaluate.max_points=oops"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(out_str(&o).contains("max_points"), "{}", out_str(&o));
}

/// The repository's own pipelines resolve their data against their folder: a dry run of the
/// FAUST_r pipelines from a foreign working directory with a foreign `--out` finds every input.
#[test]
fn repository_pipelines_run_from_anywhere() {
    let repo = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    if !repo.join("../shared/data/faust_r/shapes").is_dir() {
        assert!(std::env::var("CI").map_or(true, |v| v != "true"), "../shared/data is required under CI=true");
        eprintln!("skipped: ../shared/data/faust_r is absent");
        return;
    }
    let elsewhere = tempfile::tempdir().unwrap();
    for (file, extra) in [
        ("pipelines/faust_cpu.toml", &[][..]),
        (
            "pipelines/nightly_faust.toml",
            &["--skip", "train", "--set", "match.checkpoint=/nonexistent/ckpt.safetensors"][..],
        ),
    ] {
        let o = neuromorph(elsewhere.path())
            .arg("run")
            .arg(repo.join(file))
            .arg("--dry-run")
            .arg("--out")
            .arg(elsewhere.path().join("run"))
            .args(extra)
            .output()
            .unwrap();
        let text = out_str(&o);
        if file.contains("faust_cpu") {
            assert_eq!(o.status.code(), Some(0), "{file}: {text}");
            assert!(text.contains("would run") && !text.contains("does not exist"), "{file}: {text}");
        } else {
            // The data resolves; the one missing input is the checkpoint, named as given.
            assert_eq!(o.status.code(), Some(2), "{file}: {text}");
            assert!(
                text.contains("stage `match`: input /nonexistent/ckpt.safetensors does not exist"),
                "{file}: {text}"
            );
        }
    }
}

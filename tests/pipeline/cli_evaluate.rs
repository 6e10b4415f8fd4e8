//! `neuromorph evaluate` and `neuromorph report` on generated shapes (shared topology, so the
//! truth is the identity), and the demo pipeline's `evaluate` and `report` stages.

use std::path::{Path, PathBuf};

use assert_cmd::Command;
use serde_json::Value;

use crate::common;

fn neuromorph() -> Command {
    Command::cargo_bin("neuromorph").expect("binary built")
}

/// (exit code, stdout, stderr).
fn output(cmd: &mut Command) -> (i32, String, String) {
    let o = cmd.output().unwrap();
    (o.status.code().unwrap_or(-1), String::from_utf8(o.stdout).unwrap(), String::from_utf8(o.stderr).unwrap())
}

/// `count` generated humanoids in `dir/shapes`.
fn shapes(dir: &Path, count: usize) -> PathBuf {
    let s = dir.join("shapes");
    neuromorph()
        .args(["-q", "generate", "--kind", "humanoid", "--seed", "5", "--count", &count.to_string(), "--out"])
        .arg(&s)
        .assert()
        .success();
    s
}

fn json(path: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// Equal JSON, numbers within a relative 1e-12.
fn assert_json_close(a: &Value, b: &Value, at: &str) {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            assert!((x - y).abs() <= 1e-12 * x.abs().max(y.abs()), "{at}: {x} vs {y}");
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{at}");
            for (i, (u, v)) in x.iter().zip(y).enumerate() {
                assert_json_close(u, v, &format!("{at}[{i}]"));
            }
        }
        (Value::Object(x), Value::Object(y)) => {
            assert_eq!(x.keys().collect::<Vec<_>>(), y.keys().collect::<Vec<_>>(), "{at}");
            for (k, u) in x {
                assert_json_close(u, &y[k], &format!("{at}.{k}"));
            }
        }
        _ => assert_eq!(a, b, "{at}"),
    }
}

fn method<'a>(ev: &'a Value, label: &str) -> &'a Value {
    ev["methods"].as_array().unwrap().iter().find(|m| m["label"] == label).unwrap_or_else(|| panic!("{label}"))
}

#[test]
fn evaluate_baselines_writes_result_and_report_and_report_re_renders() {
    let d = tempfile::tempdir().unwrap();
    let s = shapes(d.path(), 4);
    let out = d.path().join("eval");
    let (code, stdout, stderr) = output(
        neuromorph()
            .args(["evaluate", "--shapes"])
            .arg(&s)
            .args(["--shared-topology", "--methods", "identity,nn,random", "--max-points", "300", "--out"])
            .arg(&out),
    );
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    assert!(stdout.lines().next().unwrap().starts_with("method"), "{stdout}");
    for f in ["evaluation.json", "pairs.csv", "summary.json", "report.html"] {
        assert!(out.join(f).is_file(), "{f} missing");
        assert!(stdout.contains(f), "{stdout}");
    }
    let ev = json(&out.join("evaluation.json"));
    assert!(ev["failures"].as_array().unwrap().is_empty());
    let mean = |l: &str| method(&ev, l)["summary"]["mean_error"].as_f64().unwrap();
    // The truth is the identity: exactly 0; nearest neighbour in between; random far off.
    assert_eq!(mean("identity"), 0.0);
    assert!(mean("nearest_neighbour") > 0.01 && mean("nearest_neighbour") < 0.3, "{}", mean("nearest_neighbour"));
    assert!(mean("random") > 2.0 * mean("nearest_neighbour"), "{}", mean("random"));
    for m in ["identity", "nearest_neighbour", "random"] {
        assert_eq!(method(&ev, m)["pairs"].as_array().unwrap().len(), 6, "{m}: 4 shapes → 6 unordered pairs");
    }
    let csv = std::fs::read_to_string(out.join("pairs.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 3 * 6, "{csv}");

    // `report` re-renders the same bytes from evaluation.json.
    let html = std::fs::read(out.join("report.html")).unwrap();
    let summary = std::fs::read(out.join("summary.json")).unwrap();
    std::fs::remove_file(out.join("report.html")).unwrap();
    neuromorph().arg("report").arg(&out).assert().success();
    assert_eq!(std::fs::read(out.join("report.html")).unwrap(), html);
    // serde_json (without its `float_roundtrip` feature) may read a float back 1 ulp off.
    assert_json_close(&json(&out.join("summary.json")), &serde_json::from_slice(&summary).unwrap(), "summary");
    let other = d.path().join("elsewhere");
    neuromorph().arg("report").arg(out.join("evaluation.json")).arg("--out").arg(&other).assert().success();
    assert_eq!(std::fs::read(other.join("report.html")).unwrap(), html);
    let (code, _, err) = output(neuromorph().arg("report").arg(d.path().join("nothing")));
    assert_eq!(code, 2);
    assert!(err.starts_with("error: ") && err.contains("evaluation.json") && err.lines().count() == 1, "{err}");
}

#[test]
fn config_file_runs_and_a_bad_config_is_a_one_line_error() {
    let d = tempfile::tempdir().unwrap();
    let s = shapes(d.path(), 3);
    let good = format!(
        "[pipeline]\nname = \"ignored\"\n\n[evaluate]\nshapes_dir = {s:?}\nshapes = [\"humanoid_000\", \"humanoid_001\", \"humanoid_002\"]\n\
         ground_truth = {{ kind = \"shared_topology\" }}\npairs = \"ordered\"\nmax_points = 100\n\
         methods = [{{ kind = \"ground_truth\" }}, {{ kind = \"random\", seed = 3, label = \"rnd\" }}]\n",
        s = s.display().to_string()
    );
    let cfg = d.path().join("eval.toml");
    std::fs::write(&cfg, &good).unwrap();
    let out = d.path().join("e");
    neuromorph().args(["-q", "evaluate", "--config"]).arg(&cfg).arg("--out").arg(&out).assert().success();
    let ev = json(&out.join("evaluation.json"));
    assert_eq!(method(&ev, "rnd")["pairs"].as_array().unwrap().len(), 6, "ordered: 3 · 2 pairs");
    assert_eq!(method(&ev, "ground_truth")["summary"]["mean_error"].as_f64(), Some(0.0));

    let cases = [
        (good.replace("pairs = \"ordered\"", "pairs = \"ordered\"\ncolour = \"red\""), "colour"),
        (good.replace("max_points = 100", "max_points = \"many\""), "invalid type"),
        (good.replace("\"shared_topology\"", "\"telepathy\""), "telepathy"),
        (good.replace("label = \"rnd\"", "label = \"ground_truth\""), "used twice"),
        (good.replace("[evaluate]", "[evaluation]"), "no [evaluate] table"),
    ];
    for (text, needle) in cases {
        std::fs::write(&cfg, &text).unwrap();
        let (code, stdout, err) = output(neuromorph().arg("evaluate").arg("--config").arg(&cfg).arg("--out").arg(&out));
        assert_eq!(code, 2, "{needle}: {stdout}{err}");
        assert!(err.starts_with("error: ") && err.contains(needle) && err.lines().count() == 1, "{needle}: {err}");
    }
    // Unknown key: the message points at its line.
    std::fs::write(&cfg, cases_line(&good)).unwrap();
    let (_, _, err) = output(neuromorph().arg("evaluate").arg("--config").arg(&cfg));
    assert!(err.contains("eval.toml:5:"), "{err}");
    let (code, _, err) = output(neuromorph().arg("evaluate").arg("--shapes").arg(&s));
    assert_eq!(code, 2, "{err}");
}

/// `good` with an unknown key on line 5 (right after `[evaluate]`).
fn cases_line(good: &str) -> String {
    good.replace("[evaluate]\n", "[evaluate]\nbogus = 1\n")
}

#[test]
fn a_missing_map_file_fails_that_pair_only() {
    let d = tempfile::tempdir().unwrap();
    let s = shapes(d.path(), 3);
    let maps = d.path().join("maps");
    std::fs::create_dir_all(&maps).unwrap();
    let n = std::fs::read_to_string(s.join("humanoid_000.off"))
        .unwrap()
        .lines()
        .nth(1)
        .unwrap()
        .split_whitespace()
        .next()
        .unwrap()
        .parse::<usize>()
        .unwrap();
    let identity: String = (0..n).map(|i| format!("{i}\n")).collect();
    // Pairs (0,1), (0,2), (1,2): the map of (0,2) is missing.
    for (a, b) in [(0, 1), (1, 2)] {
        std::fs::write(maps.join(format!("humanoid_{a:03}_to_humanoid_{b:03}")), &identity).unwrap();
    }
    let out = d.path().join("e");
    let (code, stdout, err) = output(
        neuromorph()
            .args(["evaluate", "--shapes"])
            .arg(&s)
            .args(["--shared-topology", "--methods", "nn", "--max-points", "200", "--maps"])
            .arg(&maps)
            .arg("--out")
            .arg(&out),
    );
    assert_eq!(code, 1, "{stdout}\n{err}");
    assert!(err.contains("failed: maps: humanoid_000 → humanoid_002"), "{err}");
    let ev = json(&out.join("evaluation.json"));
    let failures = ev["failures"].as_array().unwrap();
    assert_eq!(failures.len(), 1, "{failures:?}");
    assert_eq!(
        (failures[0]["source"].as_str(), failures[0]["target"].as_str()),
        (Some("humanoid_000"), Some("humanoid_002"))
    );
    let m = method(&ev, "maps");
    assert_eq!(m["pairs"].as_array().unwrap().len(), 2);
    assert_eq!(m["summary"]["mean_error"].as_f64(), Some(0.0), "identity maps are the truth");
    assert_eq!(method(&ev, "nearest_neighbour")["pairs"].as_array().unwrap().len(), 3);
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(
        html.contains("id=\"failures\"") && html.contains("humanoid_000_to_humanoid_002"),
        "failure not in the report"
    );
}

fn run_pipeline(pipeline: &Path, out: &Path) -> (i32, String, String) {
    output(neuromorph().arg("run").arg(pipeline).arg("--out").arg(out))
}

/// Stage name → action word of `neuromorph run`'s stdout.
fn actions(stdout: &str) -> Vec<(String, String)> {
    stdout
        .lines()
        .map(|l| {
            let w: Vec<&str> = l.split_whitespace().collect();
            (w[0].to_string(), w.get(2).unwrap_or(&"").to_string())
        })
        .collect()
}

#[test]
fn demo_pipeline_ends_in_a_report_and_a_second_run_is_cached() {
    let demo_run = common::demo_run();
    let demo = common::repo_root().join("pipelines/demo.toml");
    let out = demo_run.dir.clone();
    let (code, stdout, err) = (demo_run.code, &demo_run.stdout, &demo_run.stderr);
    assert_eq!(code, 0, "{stdout}\n{err}");
    let first = actions(stdout);
    assert!(first.iter().all(|(_, a)| a == "ran"), "{stdout}");
    let names: Vec<&str> = first.iter().map(|(n, _)| n.as_str()).collect();
    assert!(names.ends_with(&["evaluate", "augment", "report"]), "{names:?}");

    let html = std::fs::read_to_string(out.join("report/report.html")).unwrap();
    for id in ["summary", "cumulative-curves", "heat-map", "augment-augment"] {
        assert!(html.contains(&format!("id=\"{id}\"")), "section {id} missing");
    }
    assert!(html.matches("<svg").count() >= 3, "plots missing");
    for m in
        ["identity", "nearest_neighbour", "random", "neuromorph", "neuromorph+zoomout", "nearest_neighbour+zoomout"]
    {
        assert!(html.contains(m), "{m} missing from the report");
    }
    assert!(
        html.contains("<h2>Training</h2>") && html.contains("Test error against training pairs"),
        "training section"
    );
    // No times in the demo's report (`timings` is off): identical runs, identical bytes.
    assert!(!html.contains("Test error against CPU time") && !html.contains("CPU min"), "times in the report");
    let ev = json(&out.join("evaluation.json"));
    assert_eq!(method(&ev, "identity")["pairs"].as_array().unwrap().len(), 28);
    assert_eq!(method(&ev, "identity")["summary"]["mean_error"].as_f64(), Some(0.0));
    // Paths are recorded relative to the run folder.
    assert_eq!(ev["config"]["shapes_dir"], "shapes");
    assert!(ev["inputs"].as_array().unwrap().iter().all(|i| {
        let p = i["path"].as_str().unwrap();
        ["shapes/", "maps/", "refined/", "refined_nn/", "train/frames/"].iter().any(|d| p.starts_with(d))
    }));
    assert_eq!(ev["sequences"].as_array().unwrap().len(), 2, "the train stage's two frame sequences");
    assert_eq!(method(&ev, "neuromorph")["pairs"].as_array().unwrap().len(), 28);
    // What the demo shows a newcomer, held as a test: the network ahead of the trivial baseline,
    // and ZoomOut from the network's maps ahead of ZoomOut from the baseline's.
    let mean = |m: &str| method(&ev, m)["summary"]["mean_error"].as_f64().unwrap();
    assert!(
        mean("neuromorph") < mean("nearest_neighbour"),
        "model {} vs NN {}",
        mean("neuromorph"),
        mean("nearest_neighbour")
    );
    assert!(
        mean("neuromorph+zoomout") < mean("nearest_neighbour+zoomout"),
        "model+zoomout {} vs NN+zoomout {}",
        mean("neuromorph+zoomout"),
        mean("nearest_neighbour+zoomout")
    );
    let log = neuromorph::train::log::TrainLog::read(&out.join("train/train_log.csv")).unwrap();
    assert!(log.iter().filter(|r| r.kind == "val").all(|r| r.val_error.is_some()), "test error logged");
    // The augment stage: 8 shapes × their 2 nearest × 3 times, model and linear rows.
    let poses = neuromorph::augment::read_poses_csv(&out.join("augment/poses.csv")).unwrap();
    assert_eq!(poses.len(), 8 * 2 * 3 * 2);
    assert!(out.join("augment/igr/split_all.json").is_file());

    let m = json(&out.join("manifest.json"));
    let stage = |name: &str| m["stages"].as_array().unwrap().iter().find(|s| s["name"] == name).unwrap().clone();
    let inputs: Vec<String> =
        stage("evaluate")["inputs"].as_array().unwrap().iter().map(|i| i["path"].as_str().unwrap().into()).collect();
    // The eight shapes, the 28 maps of the match stage's folder and of both refine stages', and
    // 2 sequences × 5 frame files.
    assert_eq!(inputs.len(), 8 + 3 * 28 + 10, "{inputs:?}");
    assert!(
        inputs.iter().all(|p| p.starts_with("shapes/humanoid_")
            || p.starts_with("maps/humanoid_")
            || p.starts_with("refined/humanoid_")
            || p.starts_with("refined_nn/humanoid_")
            || p.starts_with("train/frames/humanoid_")),
        "{inputs:?}"
    );
    assert_eq!(stage("evaluate")["outputs"].as_array().unwrap().len(), 1);
    assert_eq!(stage("report")["outputs"].as_array().unwrap().len(), 3);
    // The report reads the evaluation and the augment stage's tables.
    let report_inputs = stage("report")["inputs"].as_array().unwrap().clone();
    assert_eq!(report_inputs[0], stage("evaluate")["outputs"][0]);
    let rest: Vec<&str> = report_inputs[1..].iter().map(|i| i["path"].as_str().unwrap()).collect();
    assert_eq!(rest, ["augment/poses.csv", "augment/failures.csv", "train/train_log.csv"]);
    let cache = out.join(".neuromorph/geodesic-cache");
    assert!(std::fs::read_dir(&cache).unwrap().count() >= 7, "geodesic cache not written");

    let (code, stdout) = (demo_run.rerun_code, &demo_run.rerun_stdout);
    assert_eq!(code, 0, "{stdout}");
    assert!(actions(stdout).iter().all(|(_, a)| a == "cached"), "{stdout}");

    // A deleted report is redone from evaluation.json alone; the evaluation stays cached.
    std::fs::remove_file(out.join("report/report.html")).unwrap();
    let (_, stdout, _) = run_pipeline(&demo, &out);
    let a = actions(&stdout);
    assert!(
        a.iter().any(|(n, w)| n == "evaluate" && w == "cached") && a.iter().any(|(n, w)| n == "report" && w == "ran")
    );
    assert_eq!(std::fs::read_to_string(out.join("report/report.html")).unwrap(), html);
}

#[test]
fn evaluate_stage_with_a_missing_map_is_partial_and_the_report_lists_it() {
    let d = tempfile::tempdir().unwrap();
    let s = shapes(d.path(), 3);
    let maps = d.path().join("maps");
    std::fs::create_dir_all(&maps).unwrap();
    let n = std::fs::read_to_string(s.join("humanoid_001.off"))
        .unwrap()
        .lines()
        .nth(1)
        .unwrap()
        .split_whitespace()
        .next()
        .unwrap()
        .parse::<usize>()
        .unwrap();
    let identity: String = (0..n).map(|i| format!("{i}\n")).collect();
    std::fs::write(maps.join("humanoid_001_to_humanoid_002"), &identity).unwrap();
    let pipeline = d.path().join("p.toml");
    std::fs::write(
        &pipeline,
        format!(
            "[pipeline]\nname = \"p\"\nseed = 1\n\n[[stage]]\nkind = \"evaluate\"\nshapes_dir = {s:?}\n\
             shapes = [\"humanoid_000\", \"humanoid_001\", \"humanoid_002\"]\nground_truth = {{ kind = \"shared_topology\" }}\n\
             max_points = 100\nmethods = [{{ kind = \"map_files\", label = \"ours\", dir = {m:?} }}]\n\n\
             [[stage]]\nkind = \"report\"\n",
            s = s.display().to_string(),
            m = maps.display().to_string()
        ),
    )
    .unwrap();
    let out = d.path().join("run");
    let (code, stdout, err) = run_pipeline(&pipeline, &out);
    assert_eq!(code, 1, "{stdout}\n{err}");
    assert!(stdout.contains("partial") && stdout.contains("2 items failed"), "{stdout}");
    let html = std::fs::read_to_string(out.join("report/report.html")).unwrap();
    assert!(html.contains("humanoid_000_to_humanoid_001"), "failures not in the report");
    let m = json(&out.join("manifest.json"));
    assert_eq!(m["stages"][0]["status"], "partial");
    assert_eq!(m["stages"][0]["failures"].as_array().unwrap().len(), 2);
    // A partial stage runs again; with the maps written it completes.
    for t in ["humanoid_001", "humanoid_002"] {
        std::fs::write(maps.join(format!("humanoid_000_to_{t}")), &identity).unwrap();
    }
    let (code, stdout, err) = run_pipeline(&pipeline, &out);
    assert_eq!(code, 0, "{stdout}\n{err}");
    assert_eq!(json(&out.join("manifest.json"))["stages"][0]["status"], "complete");

    // Stage-table errors are configuration errors.
    let text = std::fs::read_to_string(&pipeline).unwrap();
    std::fs::write(&pipeline, text.replace("max_points = 100", "max_points = 100\nbogus = 2")).unwrap();
    let (code, _, err) = run_pipeline(&pipeline, &out);
    assert_eq!(code, 2);
    assert!(err.contains("p.toml:") && err.contains("bogus") && err.lines().count() == 1, "{err}");
    std::fs::write(&pipeline, text.replace("max_points = 100", "max_points = 0")).unwrap();
    let (code, _, err) = run_pipeline(&pipeline, &out);
    assert_eq!(code, 2);
    assert!(err.contains("max_points"), "{err}");
}

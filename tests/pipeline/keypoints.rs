//! The keypoint benchmark end to end on four SMAL_r test animals (docs/keypoints.md): the
//! `keypoints` stage derives SHREC'20-style keypoint files from the template correspondences,
//! the evaluation scores ground truth, random and nearest-neighbour maps on them, the report
//! shows the fraction within 0.25 per method and per pair. Ground truth scores exactly 100 %
//! (mean 0), random is low, the missing fraction is honoured, every pair keeps three shared
//! keypoints, and a second run writes byte-identical files. A missing, short or out-of-range
//! template file fails only its shape, with a one-line error naming the file. Needs
//! `../shared/data` (skips with a message without it, fails under `CI=true`); the pipeline file
//! is written with absolute paths.

use crate::common;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use assert_cmd::Command;
use neuromorph::eval::keypoints::Keypoints;

const ANIMALS: [&str; 4] = ["00028740_ferrari", "Brown-And-White-Akita-Dog_alph", "cow2", "hippo_alpha"];
const COUNT: usize = 20;
const MISSING: f64 = 0.1;

fn neuromorph() -> Command {
    Command::cargo_bin("neuromorph").expect("binary built")
}

fn smal() -> Option<PathBuf> {
    let Some(shared) = common::shared_dir() else {
        common::skip("../shared/data not found (SMAL_r)");
        return None;
    };
    let d = shared.join("data").join("smal_r");
    if !d.join("corres").is_dir() || !d.join("shapes_test").is_dir() {
        common::skip(&format!("{} has no corres/ and shapes_test/", d.display()));
        return None;
    }
    Some(d)
}

fn list(names: &[&str]) -> String {
    names.iter().map(|n| format!("{n:?}")).collect::<Vec<_>>().join(", ")
}

fn pipeline(smal: &Path, out: &Path) -> String {
    let shapes = smal.join("shapes_test");
    format!(
        r#"
[pipeline]
name = "keypoints-test"
seed = 11
out = "{out}"

[[stage]]
kind = "keypoints"
shapes_dir = "{shapes}"
shapes = [{names}]
template = {{ dir = "{corres}", extension = "vts", one_based = true }}
count = {COUNT}
missing = {MISSING}
out = "keypoints"

[[stage]]
kind = "evaluate"
shapes_dir = "{shapes}"
shapes = [{names}]
ground_truth = {{ kind = "keypoints", dir = "keypoints", extension = "txt" }}
pairs = "unordered"
methods = [{{ kind = "ground_truth" }}, {{ kind = "random", seed = 0 }}, {{ kind = "nearest_neighbour" }}]
curve = {{ max_threshold = 0.5, n_thresholds = 101, report_thresholds = [0.05, 0.1, 0.25] }}
out = "evaluation.json"

[[stage]]
kind = "report"
input = "evaluation.json"
out = "report"
"#,
        out = out.display(),
        shapes = shapes.display(),
        corres = smal.join("corres").display(),
        names = list(&ANIMALS),
    )
}

fn run(file: &Path, extra: &[&str]) -> std::process::Output {
    neuromorph().args(["-q", "run"]).arg(file).args(extra).output().unwrap()
}

fn stage<'a>(manifest: &'a serde_json::Value, name: &str) -> &'a serde_json::Value {
    manifest["stages"].as_array().unwrap().iter().find(|s| s["name"] == name).unwrap()
}

fn read_json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

#[test]
fn keypoint_benchmark_on_smal_r_scores_truth_100_and_random_low() {
    let Some(smal) = smal() else { return };
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().join("run");
    let file = dir.path().join("p.toml");
    std::fs::write(&file, pipeline(&smal, &run_dir)).unwrap();
    let t0 = std::time::Instant::now();
    let o = run(&file, &[]);
    assert!(o.status.success(), "{}\n{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    eprintln!("pipeline: {:.1} s", t0.elapsed().as_secs_f64());

    // The keypoint files: one fixed id set, the missing fraction honoured, three shared per pair.
    let manifest = read_json(&run_dir.join("manifest.json"));
    let summary = &stage(&manifest, "keypoints")["summary"];
    let ids: BTreeSet<u64> = summary["template_ids"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).collect();
    assert_eq!(ids.len(), COUNT, "{summary}");
    assert!(ids.iter().all(|&k| k < 3889));
    let want_dropped = (MISSING * (ANIMALS.len() * COUNT) as f64).round() as usize;
    assert_eq!((summary["dropped"].as_u64(), summary["dropped_requested"].as_u64()), (Some(8), Some(8)));
    assert_eq!(want_dropped, 8);
    let kps: Vec<Keypoints> =
        ANIMALS.iter().map(|a| Keypoints::read(&run_dir.join(format!("keypoints/{a}.txt"))).unwrap()).collect();
    let total: usize = kps.iter().map(Keypoints::len).sum();
    assert_eq!(total, ANIMALS.len() * COUNT - want_dropped);
    assert!(kps.iter().any(|k| k.len() < COUNT), "some shape has a partial annotation");
    for (a, k) in ANIMALS.iter().zip(&kps) {
        // Each keypoint is the template point with that id (1-based .vts line id + 1).
        let vts = std::fs::read_to_string(smal.join(format!("corres/{a}.vts"))).unwrap();
        let lines: Vec<u32> = vts.lines().filter(|l| !l.trim().is_empty()).map(|l| l.trim().parse().unwrap()).collect();
        for (id, v) in k.iter() {
            assert!(ids.contains(&id), "{a}: id {id}");
            assert_eq!(v + 1, lines[id as usize], "{a}: id {id}");
        }
    }
    for a in 0..kps.len() {
        for b in a + 1..kps.len() {
            assert!(kps[a].shared_with(&kps[b]).0.len() >= 3);
        }
    }

    // Scores: ground truth exactly 100 % within 0.25 (mean 0), random low.
    let eval = read_json(&run_dir.join("evaluation.json"));
    let methods = eval["methods"].as_array().unwrap();
    let by_label = |l: &str| methods.iter().find(|m| m["label"] == l).unwrap_or_else(|| panic!("{l}"));
    let within = |m: &serde_json::Value| {
        let under = m["summary"]["under"].as_array().unwrap();
        under.iter().find(|u| u["threshold"] == 0.25).unwrap()["fraction"].as_f64().unwrap()
    };
    let mean = |m: &serde_json::Value| m["summary"]["mean_error"].as_f64().unwrap();
    let gt = by_label("ground_truth");
    assert_eq!((within(gt), mean(gt)), (1.0, 0.0));
    assert_eq!(gt["pairs"].as_array().unwrap().len(), 6);
    for p in gt["pairs"].as_array().unwrap() {
        assert_eq!(p["stats"]["mean"], 0.0);
        assert!(p["stats"]["n_points"].as_u64().unwrap() >= 3);
    }
    let (random, nn) = (by_label("random"), by_label("nearest_neighbour"));
    eprintln!(
        "within 0.25 / mean error: ground truth {:.3} / {:.4}, random {:.3} / {:.4}, nearest neighbour {:.3} / {:.4}",
        within(gt),
        mean(gt),
        within(random),
        mean(random),
        within(nn),
        mean(nn)
    );
    assert!(within(random) < 0.35 && mean(random) > 0.4, "random {} / {}", within(random), mean(random));
    assert!(within(nn) > within(random), "nearest neighbour above random");

    // The report: the fraction within 0.25 per method and per pair, and the curve up to 0.5.
    let csv = std::fs::read_to_string(run_dir.join("report/pairs.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "under_0.25").expect("under_0.25 column");
    let gt_rows: Vec<&str> = csv.lines().filter(|l| l.starts_with("ground_truth,")).collect();
    assert_eq!(gt_rows.len(), 6);
    assert!(gt_rows.iter().all(|l| l.split(',').nth(col) == Some("1")), "{csv}");
    assert_eq!(csv.lines().count(), 1 + 3 * 6);
    let html = std::fs::read_to_string(run_dir.join("report/report.html")).unwrap();
    assert!(html.contains("<th>≤ 0.25</th>") && html.contains("<td>100.0%</td>"));
    let per_pair = &html[html.find("id=\"keypoint-pairs\"").expect("per-pair keypoint section")..];
    let per_pair = &per_pair[..per_pair.find("</table>").unwrap()];
    assert!(per_pair.contains("cow2 → hippo_alpha"), "{per_pair}");
    assert_eq!(per_pair.matches("<tr><td class=\"l\">").count(), 6);
    assert!(html.contains("id=\"cumulative-curves\""));
    let thresholds = eval["thresholds"].as_array().unwrap();
    assert_eq!(thresholds.last().unwrap().as_f64(), Some(0.5));

    // Determinism: a fresh run folder gets byte-identical keypoint files.
    let run2 = dir.path().join("run2");
    let file2 = dir.path().join("p2.toml");
    std::fs::write(&file2, pipeline(&smal, &run2)).unwrap();
    let o = run(&file2, &["--only", "keypoints"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for a in ANIMALS {
        let f = format!("keypoints/{a}.txt");
        assert_eq!(std::fs::read(run_dir.join(&f)).unwrap(), std::fs::read(run2.join(&f)).unwrap(), "{f}");
    }
    // A re-run is cached.
    let o = run(&file, &[]);
    assert!(o.status.success());
    let m = read_json(&run_dir.join("manifest.json"));
    assert_eq!(stage(&m, "keypoints")["cached"], true);
}

#[test]
fn a_broken_template_file_fails_only_its_shape() {
    let Some(smal) = smal() else { return };
    let dir = tempfile::tempdir().unwrap();
    let corres = dir.path().join("corres");
    std::fs::create_dir_all(&corres).unwrap();
    let good = ["00028740_ferrari", "cow2", "fox"];
    for a in good {
        std::fs::copy(smal.join(format!("corres/{a}.vts")), corres.join(format!("{a}.vts"))).unwrap();
    }
    let vts = |a: &str| std::fs::read_to_string(smal.join(format!("corres/{a}.vts"))).unwrap();
    // hippos: one line short; lion_yawn: its first index (1-based 999999) past its last vertex;
    // MaleLion800: no file.
    let hippos = vts("hippos");
    let short: Vec<&str> = hippos.lines().collect();
    std::fs::write(corres.join("hippos.vts"), short[..short.len() - 1].join("\n")).unwrap();
    let mut lion: Vec<String> = vts("lion_yawn").lines().map(String::from).collect();
    lion[0] = "999999".into();
    std::fs::write(corres.join("lion_yawn.vts"), lion.join("\n")).unwrap();
    let names = ["00028740_ferrari", "MaleLion800", "cow2", "fox", "hippos", "lion_yawn"];
    let run_dir = dir.path().join("run");
    let file = dir.path().join("p.toml");
    let text = format!(
        "[pipeline]\nname = \"kp-broken\"\nseed = 2\nout = \"{}\"\n\n[[stage]]\nkind = \"keypoints\"\nshapes_dir = \"{}\"\n\
         shapes = [{}]\ntemplate = {{ dir = \"{}\", one_based = true }}\ncount = 12\nmissing = 0.2\n",
        run_dir.display(),
        smal.join("shapes_test").display(),
        list(&names),
        corres.display()
    );
    std::fs::write(&file, text).unwrap();
    let o = run(&file, &[]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "some items failed: {stderr}");
    let m = read_json(&run_dir.join("manifest.json"));
    let st = stage(&m, "keypoints");
    assert_eq!(st["status"], "partial");
    let failures = st["failures"].as_array().unwrap();
    let error_of = |name: &str| {
        failures
            .iter()
            .find(|f| f["item"].as_str().unwrap().contains(name))
            .unwrap_or_else(|| panic!("{name} not failed: {failures:?}"))["error"]
            .as_str()
            .unwrap()
            .to_string()
    };
    assert_eq!(failures.len(), 3, "{failures:?}");
    for (name, what) in [
        ("hippos", "3888 template points, the other shapes have 3889"),
        ("lion_yawn", "is vertex 999998"),
        ("MaleLion800", "MaleLion800.vts"),
    ] {
        let e = error_of(name);
        assert!(e.contains(&format!("{name}.vts")) && e.contains(what) && !e.contains('\n'), "{name}: {e}");
    }
    for a in good {
        assert!(run_dir.join(format!("keypoints/{a}.txt")).is_file(), "{a}");
    }
    let s = &st["summary"];
    assert_eq!((s["usable_shapes"].as_u64(), s["dropped"].as_u64()), (Some(3), Some(7)), "{s}");
    assert_eq!(std::fs::read_dir(run_dir.join("keypoints")).unwrap().count(), 3);
}

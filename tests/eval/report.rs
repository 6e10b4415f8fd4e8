//! The report of a small evaluation on generated shapes (no shared data needed): the CSV, the
//! summary JSON, the result JSON round trip, and the self-contained HTML page with its four
//! figures.

use std::collections::HashMap;

use neuromorph::eval::config::{GroundTruthConfig, MethodConfig, ShapeList};
use neuromorph::eval::geodesic_error::GeodesicStore;
use neuromorph::eval::sequence::InterpolationSequence;
use neuromorph::eval::{
    run_evaluation, run_evaluation_with, EvaluationConfig, EvaluationInputs, EvaluationResult, InMemoryMaps, PointMap,
};
use neuromorph::geometry::geodesic::GeodesicMethod;
use neuromorph::math::Vec3;
use neuromorph::mesh::io::write_mesh;
use neuromorph::mesh::Mesh;

/// A closed, bumpy sphere-like shape (UV sphere, `n` rings), deformed by `bend`.
fn blob(n: usize, bend: f64) -> Mesh {
    let mut v = vec![Vec3::new(0.0, 1.0, 0.0)];
    for i in 1..n {
        let th = std::f64::consts::PI * i as f64 / n as f64;
        for j in 0..2 * n {
            let ph = std::f64::consts::PI * j as f64 / n as f64;
            let r = 1.0 + 0.15 * (3.0 * ph).sin() * th.sin();
            let p = Vec3::new(r * th.sin() * ph.cos(), th.cos() * 1.6, r * th.sin() * ph.sin());
            v.push(Vec3::new(p.x + bend * p.y * p.y, p.y, p.z));
        }
    }
    v.push(Vec3::new(0.0, -1.6, 0.0));
    let ring = |i: usize, j: usize| (1 + (i - 1) * 2 * n + j % (2 * n)) as u32;
    let last = v.len() as u32 - 1;
    let mut f = Vec::new();
    for j in 0..2 * n {
        f.push([0, ring(1, j + 1), ring(1, j)]);
        f.push([last, ring(n - 1, j), ring(n - 1, j + 1)]);
    }
    for i in 1..n - 1 {
        for j in 0..2 * n {
            let (a, b, c, d) = (ring(i, j), ring(i, j + 1), ring(i + 1, j + 1), ring(i + 1, j));
            f.push([a, b, c]);
            f.push([a, c, d]);
        }
    }
    v[0].y = 1.6;
    Mesh::new(v, f).unwrap()
}

#[test]
fn report_of_a_small_evaluation_has_every_output_and_figure() {
    let tmp = tempfile::tempdir().unwrap();
    let shapes = tmp.path().join("shapes");
    let gt = tmp.path().join("gt");
    let names = ["a", "b", "c"];
    let meshes: Vec<Mesh> = [0.0, 0.25, -0.3].iter().map(|&b| blob(12, b)).collect();
    for (n, m) in names.iter().zip(&meshes) {
        write_mesh(&shapes.join(format!("{n}.off")), m).unwrap();
        // Template ground truth: every vertex is its own template point (shared numbering).
        let vts: String = (0..m.n_vertices()).map(|i| format!("{i}\n")).collect();
        std::fs::create_dir_all(&gt).unwrap();
        std::fs::write(gt.join(format!("{n}.vts")), vts).unwrap();
    }
    let cfg = EvaluationConfig {
        shapes_dir: shapes,
        shape_extension: "off".into(),
        shapes: ShapeList::Names(names.iter().map(|s| s.to_string()).collect()),
        ground_truth: GroundTruthConfig::Template { dir: gt, extension: "vts".into(), one_based: false },
        pairs: Default::default(),
        methods: vec![
            MethodConfig::GroundTruth { label: None },
            MethodConfig::NearestNeighbour { label: Some("nn <3D>".into()) },
            MethodConfig::Random { label: None, seed: 1 },
        ],
        geodesics: Default::default(),
        curve: Default::default(),
        max_points: None,
        heat_map_shape: Some("b".into()),
        sequences: vec![],
    };
    // In-memory predictions: a map shifted by one vertex.
    let n = meshes[0].n_vertices();
    let shifted = PointMap::new((0..n as u32).map(|i| (i + 1) % n as u32).collect(), n).unwrap();
    let mut mem = InMemoryMaps { maps: HashMap::new() };
    for (i, s) in names.iter().enumerate() {
        for t in &names[i + 1..] {
            mem.maps.insert((s.to_string(), t.to_string()), shifted.clone());
        }
    }
    let frames: Vec<Vec<Vec3>> = (1..=5)
        .map(|k| {
            let t = k as f64 / 5.0;
            meshes[0].vertices().iter().zip(meshes[1].vertices()).map(|(a, b)| a * (1.0 - t) + b * t).collect()
        })
        .collect();
    let seq = InterpolationSequence {
        name: "a → b".into(),
        reference: meshes[0].clone(),
        frames,
        target: Some(meshes[1].clone()),
    };
    let store = GeodesicStore::new(GeodesicMethod::FastMarching, Some(tmp.path().join("cache")), false);
    let inputs = EvaluationInputs { maps: vec![("shifted".into(), &mem)], sequences: vec![seq] };
    let r = run_evaluation_with(&cfg, &store, inputs).unwrap();
    assert_eq!(r.methods.len(), 4);
    assert!(r.failures.is_empty());
    assert_eq!(r.method("ground_truth").unwrap().summary.mean_error, 0.0);
    assert!(r.method("shifted").unwrap().summary.mean_error > 0.0);
    assert_eq!(r.heat_map.as_ref().unwrap().shape, "b");
    // The disk cache was filled (two targets: b and c); a plain run reads it back, same numbers.
    assert_eq!(std::fs::read_dir(tmp.path().join("cache")).unwrap().count(), 2);
    let mut cfg2 = cfg.clone();
    cfg2.geodesics.cache_dir = Some(tmp.path().join("cache"));
    let r2 = run_evaluation(&cfg2).unwrap();
    assert_eq!(r2.timing.rows_from_disk, 2);
    assert_eq!(r2.methods[..3], r.methods[..3]);

    let out = tmp.path().join("report");
    let files = neuromorph::report::write_report(&r, &out).unwrap();

    // CSV: a header and one row per (method, pair).
    let csv = std::fs::read_to_string(&files.pairs_csv).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(
        lines[0],
        "method,source,target,n_points,n_unreachable,mean,median,p90,max,under_0.05,under_0.1,under_0.25,auc"
    );
    assert_eq!(lines.len(), 1 + 4 * 3);
    assert!(lines[1].starts_with("ground_truth,a,b,"));

    // Summary JSON.
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(&files.summary_json).unwrap()).unwrap();
    assert_eq!(s["n_pairs"], 3);
    assert_eq!(s["methods"].as_array().unwrap().len(), 4);
    assert_eq!(s["methods"][2]["curve"].as_array().unwrap().len(), 101);
    assert_eq!(s["methods"][0]["mean_error"], 0.0);
    assert_eq!(s["sequences"][0]["conformal_distortion"].as_array().unwrap().len(), 5);
    let inputs = s["inputs"].as_array().unwrap();
    assert_eq!(inputs.len(), 6, "3 meshes + 3 ground-truth files");
    assert!(inputs.iter().all(|i| i["blake3"].as_str().unwrap().len() == 64));
    assert_eq!(s["config"]["heat_map_shape"], "b");

    // The result round-trips through JSON (what the report stage reads).
    let rj = tmp.path().join("evaluation.json");
    r.write_json(&rj).unwrap();
    let back = EvaluationResult::read_json(&rj).unwrap();
    // serde_json's default float parser may differ in the last bit: compare up to 1e-15.
    assert!(back.config == r.config && back.inputs == r.inputs && back.failures == r.failures);
    assert_eq!(back.methods.len(), r.methods.len());
    for (a, b) in back.methods.iter().zip(&r.methods) {
        assert_eq!((a.label.as_str(), a.pairs.len()), (b.label.as_str(), b.pairs.len()));
        for (p, q) in a.pairs.iter().zip(&b.pairs) {
            assert!((p.stats.mean - q.stats.mean).abs() <= 1e-15 * q.stats.mean.abs().max(1.0));
            assert_eq!(p.stats.n_points, q.stats.n_points);
        }
    }
    assert_eq!(back.sequences.len(), 1);
    assert_eq!(back.heat_map.as_ref().map(|h| h.mesh.faces.len()), r.heat_map.as_ref().map(|h| h.mesh.faces.len()));

    // HTML: self-contained, four figures.
    let html = std::fs::read_to_string(&files.html).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>") && html.ends_with("</html>"));
    for banned in ["<script", "<link", "src=\"http", "href=\"http", "url(http", "@import"] {
        assert!(!html.contains(banned), "external reference {banned}");
    }
    let section = |id: &str| {
        let start = html.find(&format!("id=\"{id}\"")).unwrap_or_else(|| panic!("section {id} missing"));
        let rest = &html[start..];
        let end = rest[1..].find("<h2").map_or(rest.len(), |e| e + 1);
        rest[..end].to_string()
    };
    let curves = section("cumulative-curves");
    assert!(curves.contains("<svg"));
    assert!(curves.matches("<polyline").count() >= 4, "one line per method");
    for label in ["ground_truth", "nn &lt;3D&gt;", "random", "shifted"] {
        assert!(curves.contains(label), "legend entry {label}");
    }
    let heat = section("heat-map");
    assert!(heat.matches("<path").count() > 4 * 300, "a drawn mesh per method and view");
    assert!(heat.contains("linearGradient"), "colour bar");
    let cd = section("conformal-distortion");
    assert!(cd.contains("<svg") && cd.contains("<polyline") && cd.contains("a → b"));
    let strip = section("interpolation-strip");
    assert_eq!(strip.matches("<figure>").count(), 6, "5 frames + target");
    assert!(strip.contains("target"));
    assert!(!html.contains("NaN"));
}

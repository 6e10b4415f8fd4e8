//! The `refine` stage in a pipeline on generated humanoids: ZoomOut of the nearest-neighbour
//! baseline, then of an earlier stage's map folder (as after `match`), both scored by the
//! evaluation; a re-run is cached; a new ZoomOut schedule redoes the pairs; a broken mesh and a
//! wrong-length map fail only their pairs, with one-line errors naming the files.

use std::path::Path;

use assert_cmd::Command;

fn neuromorph() -> Command {
    Command::cargo_bin("neuromorph").expect("binary built")
}

fn pipeline(out: &Path, k_final: usize) -> String {
    format!(
        r#"
[pipeline]
name = "refine-test"
seed = 5
out = "{out}"

[[stage]]
kind = "generate"
figure = "humanoid"
count = 3
out = "shapes"

[[stage]]
kind = "refine"
name = "refine_nn"
init = "nearest_neighbour"
pairs = "ordered"
zoomout = {{ k_init = 10, k_final = {k_final}, step = 5 }}
out = "refined_nn"

[[stage]]
kind = "refine"
name = "refine_again"
init = {{ maps = "refined_nn" }}
pairs = "ordered"
zoomout = {{ k_init = 10, k_final = 20, step = 5 }}
out = "refined_twice"

[[stage]]
kind = "evaluate"
shapes_dir = "shapes"
shapes = ["humanoid_000", "humanoid_001", "humanoid_002"]
ground_truth = {{ kind = "shared_topology" }}
pairs = "ordered"
max_points = 100
methods = [
  {{ kind = "nearest_neighbour" }},
  {{ kind = "map_files", label = "nn+zoomout", dir = "refined_nn" }},
  {{ kind = "map_files", label = "twice", dir = "refined_twice" }},
]
out = "evaluation.json"
"#,
        out = out.display()
    )
}

fn run(file: &Path) -> (String, serde_json::Value) {
    let o = neuromorph().args(["-q", "run"]).arg(file).output().unwrap();
    assert!(o.status.success(), "{}\n{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    let out = file.parent().unwrap().join("run");
    let manifest = serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    (String::from_utf8_lossy(&o.stdout).to_string(), manifest)
}

fn summary<'a>(manifest: &'a serde_json::Value, name: &str) -> &'a serde_json::Value {
    &manifest["stages"].as_array().unwrap().iter().find(|s| s["name"] == name).unwrap()["summary"]
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn refine_stage_runs_caches_and_redoes_on_a_new_schedule() {
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().join("run");
    let file = dir.path().join("p.toml");
    std::fs::write(&file, pipeline(&run_dir, 30)).unwrap();
    let (_, manifest) = run(&file);
    for name in ["refine_nn", "refine_again"] {
        assert_eq!(summary(&manifest, name)["done"], 6, "{manifest}");
        assert_eq!(summary(&manifest, name)["eigen_shapes_computed"], 3, "{manifest}");
    }
    let n = neuromorph::mesh::io::read_mesh(&run_dir.join("shapes/humanoid_001.off")).unwrap().n_vertices();
    let map = neuromorph::mesh::io::read_point_map(
        &run_dir.join("refined_nn/humanoid_000_to_humanoid_001"),
        neuromorph::mesh::io::IndexBase::Zero,
    )
    .unwrap();
    assert!(map.len() > 100 && map.iter().all(|&v| (v as usize) < n));
    // One eigenpair file per shape and setting (k_final 30 and 20), in the run's shared cache.
    let cached = std::fs::read_dir(run_dir.join(".neuromorph/eigen-cache")).unwrap().count();
    let n_shapes = std::fs::read_dir(run_dir.join("shapes")).unwrap().count();
    assert_eq!(cached, 2 * n_shapes);

    // The evaluation scores the refined folders; shared topology makes the truth the identity.
    let eval: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run_dir.join("evaluation.json")).unwrap()).unwrap();
    let text = eval.to_string();
    assert!(text.contains("nn+zoomout") && text.contains("twice"), "{text:.2000}");
    let s = &summary(&manifest, "evaluate");
    println!("evaluate summary: {s}");

    // Second run: every stage cached.
    let (stdout, _) = run(&file);
    for line in stdout.lines().filter(|l| !l.trim().is_empty() && !l.contains("manifest")) {
        assert!(line.contains("cached"), "{stdout}");
    }

    // A new schedule for the first stage redoes its pairs (new eigenpairs: k_final changed), and
    // the second stage's, whose input maps changed.
    std::fs::write(&file, pipeline(&run_dir, 25)).unwrap();
    let (_, manifest) = run(&file);
    assert_eq!(summary(&manifest, "refine_nn")["done"], 6, "{manifest}");
    assert_eq!(summary(&manifest, "refine_nn")["eigen_shapes_computed"], 3, "{manifest}");
    let again = summary(&manifest, "refine_again");
    assert_eq!(again["done"].as_u64().unwrap() + again["reused"].as_u64().unwrap(), 6, "{manifest}");
    assert_eq!(again["eigen_shapes_computed"], 0, "same meshes and k: eigenpairs from the cache: {manifest}");
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn bad_meshes_and_maps_fail_their_pairs_only() {
    let d = tempfile::tempdir().unwrap();
    let shapes = d.path().join("gen");
    neuromorph()
        .args(["-q", "generate", "--kind", "humanoid", "--count", "2", "--out"])
        .arg(&shapes)
        .assert()
        .success();
    std::fs::write(shapes.join("humanoid_009.off"), "OFF\n3 1 0\n0 0 0\n1 0\n").unwrap();
    let maps = d.path().join("maps");
    std::fs::create_dir_all(&maps).unwrap();
    std::fs::write(maps.join("humanoid_000_to_humanoid_001"), "0\n1\n2\n").unwrap();
    // The generated figures share one triangulation: the identity is a valid map.
    let n = neuromorph::mesh::io::read_mesh(&shapes.join("humanoid_001.off")).unwrap().n_vertices();
    let identity: String = (0..n).map(|i| format!("{i}\n")).collect();
    std::fs::write(maps.join("humanoid_001_to_humanoid_000"), identity).unwrap();
    let file = d.path().join("p.toml");
    let text = format!(
        r#"
[pipeline]
name = "refine-bad"
seed = 1
out = "{out}"

[[stage]]
kind = "refine"
name = "nn"
shapes_dir = "{shapes}"
init = "nearest_neighbour"
zoomout = {{ k_init = 10, k_final = 20, step = 5 }}
out = "nn"

[[stage]]
kind = "refine"
name = "from_maps"
shapes_dir = "{shapes}"
shapes = ["humanoid_000", "humanoid_001"]
init = {{ maps = "{maps}" }}
pairs = {{ list = [["humanoid_000", "humanoid_001"], ["humanoid_001", "humanoid_000"]] }}
zoomout = {{ k_init = 10, k_final = 20, step = 5 }}
out = "from_maps"
"#,
        out = d.path().join("run").display(),
        shapes = shapes.display(),
        maps = maps.display()
    );
    std::fs::write(&file, text).unwrap();
    let o = neuromorph().args(["-q", "run"]).arg(&file).output().unwrap();
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.path().join("run/manifest.json")).unwrap()).unwrap();
    let stage = |n: &str| manifest["stages"].as_array().unwrap().iter().find(|s| s["name"] == n).unwrap().clone();
    let nn = stage("nn");
    assert_eq!((nn["summary"]["done"].as_u64(), nn["summary"]["failed"].as_u64()), (Some(1), Some(2)), "{nn}");
    for f in nn["failures"].as_array().unwrap() {
        let e = f["error"].as_str().unwrap();
        assert!(e.contains("humanoid_009.off") && !e.contains('\n'), "{e}");
    }
    let fm = stage("from_maps");
    assert_eq!((fm["summary"]["done"].as_u64(), fm["summary"]["failed"].as_u64()), (Some(1), Some(1)), "{fm}");
    let errors: Vec<&str> = fm["failures"].as_array().unwrap().iter().map(|f| f["error"].as_str().unwrap()).collect();
    assert!(errors[0].contains("humanoid_000_to_humanoid_001") && errors[0].contains("3 entries"), "{errors:?}");
    println!("failures: {} / {errors:?}", nn["failures"]);
}

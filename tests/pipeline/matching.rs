//! The `match` stage in a pipeline: generate → preprocess → train (tiny) → match → evaluate. Every
//! pair gets a map file in the `map_files` layout (line i = target vertex of source vertex i,
//! 0-based), the same bytes `neuromorph match` writes for (X = target, Y = source), the
//! evaluation scores it, a re-run is cached, and a lost map is redone alone.

use std::path::Path;

use assert_cmd::Command;

fn neuromorph() -> Command {
    Command::cargo_bin("neuromorph").expect("binary built")
}

const SHAPES: [&str; 3] = ["humanoid_000", "humanoid_001", "humanoid_002"];

fn pipeline(out: &Path) -> String {
    format!(
        r#"
[pipeline]
name = "match-test"
seed = 11
out = "{out}"

[[stage]]
kind = "generate"
figure = "humanoid"
count = 3
format = "off"
out = "shapes"

[[stage]]
kind = "preprocess"
input = "shapes"
out = "preprocessed"
target_vertices = 150
remeshings = {{ count = 2, r_min = 100 }}

[[stage]]
kind = "train"
preset = "demo"
data = "preprocessed"
range = [0, 2]
resolution = 150
epochs = 1
pairs_per_epoch = 4
out = "train"

[[stage]]
kind = "match"
checkpoint = "train/ckpt_last.safetensors"
shapes_dir = "shapes"
pairs = "ordered"
out = "maps"

[[stage]]
kind = "evaluate"
shapes_dir = "shapes"
shapes = ["humanoid_000", "humanoid_001", "humanoid_002"]
ground_truth = {{ kind = "shared_topology" }}
pairs = "ordered"
max_points = 50
methods = [
  {{ kind = "nearest_neighbour" }},
  {{ kind = "map_files", label = "neuromorph", dir = "maps", pattern = "{{source}}_to_{{target}}" }},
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

fn stage<'a>(manifest: &'a serde_json::Value, name: &str) -> &'a serde_json::Value {
    manifest["stages"].as_array().unwrap().iter().find(|s| s["name"] == name).unwrap()
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn match_stage_writes_every_pair_is_scored_and_cached() {
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().join("run");
    let file = dir.path().join("p.toml");
    std::fs::write(&file, pipeline(&run_dir)).unwrap();
    let (stdout, manifest) = run(&file);
    assert!(stdout.contains("match") && stdout.contains("complete"), "{stdout}");
    assert_eq!(stage(&manifest, "match")["summary"]["done"], 6, "{manifest}");

    let n_vertices =
        |s: &str| neuromorph::mesh::io::read_mesh(&run_dir.join(format!("shapes/{s}.off"))).unwrap().n_vertices();
    let mut files =
        std::fs::read_dir(run_dir.join("maps")).unwrap().map(|e| e.unwrap().file_name()).collect::<Vec<_>>();
    files.sort();
    assert_eq!(files.len(), 6, "{files:?}");
    for s in SHAPES {
        for t in SHAPES.iter().filter(|&&t| t != s) {
            let text = std::fs::read_to_string(run_dir.join(format!("maps/{s}_to_{t}"))).unwrap();
            let map: Vec<usize> = text.lines().map(|l| l.parse().unwrap()).collect();
            // One line per source vertex, each a target vertex.
            assert_eq!(map.len(), n_vertices(s), "{s} → {t}");
            let nt = n_vertices(t);
            assert!(map.iter().all(|&v| v < nt), "{s} → {t}: index out of range");
            assert!(map.iter().collect::<std::collections::HashSet<_>>().len() > 1, "{s} → {t}: constant map");
        }
    }

    // The stage writes what the command writes for X = target, Y = source.
    let cli_map = dir.path().join("cli_map");
    let o = neuromorph()
        .args(["-q", "match", "--checkpoint"])
        .arg(run_dir.join("train/ckpt_last.safetensors"))
        .arg(run_dir.join("shapes/humanoid_002.off"))
        .arg(run_dir.join("shapes/humanoid_000.off"))
        .arg("--out")
        .arg(&cli_map)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read(&cli_map).unwrap(),
        std::fs::read(run_dir.join("maps/humanoid_000_to_humanoid_002")).unwrap()
    );

    let eval: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run_dir.join("evaluation.json")).unwrap()).unwrap();
    let text = eval.to_string();
    assert!(text.contains("\"neuromorph\""), "method missing: {text:.2000}");
    assert!(stage(&manifest, "evaluate")["failures"].as_array().is_none_or(|f| f.is_empty()), "{manifest}");

    // Second run: everything cached.
    let (stdout, _) = run(&file);
    for line in stdout.lines().filter(|l| !l.trim().is_empty() && !l.contains("manifest")) {
        assert!(line.contains("cached"), "{stdout}");
    }

    // A lost map is redone alone; the other pairs come from the ledger.
    let lost = run_dir.join("maps/humanoid_001_to_humanoid_000");
    let before = std::fs::read(&lost).unwrap();
    std::fs::remove_file(&lost).unwrap();
    let (_, manifest) = run(&file);
    let m = &stage(&manifest, "match")["summary"];
    assert_eq!((m["done"].as_u64(), m["reused"].as_u64()), (Some(1), Some(5)), "{m}");
    assert_eq!(std::fs::read(&lost).unwrap(), before, "re-computed map differs: not deterministic");
}

/// A match stage's `adapt` tunes the correspondences: adapting the interpolator alone would leave
/// every map as it was, so it is refused when the file is read.
#[test]
fn match_adapt_of_the_interpolator_alone_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let file = d.path().join("p.toml");
    let text = |trainable: &str| {
        format!(
            "[pipeline]\nname = \"p\"\nseed = 1\n\n[[stage]]\nkind = \"match\"\nshapes = [\"a\", \"b\"]\n\
             adapt = {{ steps = 2, trainable = \"{trainable}\" }}\nout = \"maps\"\n"
        )
    };
    std::fs::write(&file, text("interpolator")).unwrap();
    let Err(e) = neuromorph::pipeline::Plan::load(&file) else { panic!("an interpolator-only adapt was accepted") };
    let e = e.to_string();
    assert!(e.contains("the interpolator alone does not change a map"), "{e}");
    std::fs::write(&file, text("all")).unwrap();
    assert!(neuromorph::pipeline::Plan::load(&file).is_ok());
}

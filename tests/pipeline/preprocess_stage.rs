//! `neuromorph preprocess` and the `preprocess` stage: bad shapes fail alone and are named,
//! several components are handled, an interrupted run resumes without redoing finished shapes,
//! a changed parameter or input redoes them, and the artifacts depend neither on the order nor
//! on the number of threads.

use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

use assert_cmd::Command;
use neuromorph::math::Vec3;
use neuromorph::mesh::io::write_mesh;
use neuromorph::mesh::{Mesh, Topology};
use neuromorph::preprocess::ShapeArtifact;
use neuromorph::shapes::{generate_with, FigureKind, GenerateConfig, GenerateOptions};
use serde_json::Value;

use crate::common;

fn bin() -> Command {
    Command::cargo_bin("neuromorph").expect("binary built")
}

/// Runs the binary with `args` (and `env`) and returns (exit code, stdout, stderr).
fn run(args: &[&str], env: &[(&str, &str)]) -> (i32, String, String) {
    let mut c = bin();
    c.args(args);
    for (k, v) in env {
        c.env(k, v);
    }
    let o = c.output().unwrap();
    (o.status.code().unwrap_or(-1), String::from_utf8(o.stdout).unwrap(), String::from_utf8(o.stderr).unwrap())
}

fn humanoids(count: usize, vertices: usize) -> Vec<Mesh> {
    let cfg = GenerateConfig::new(FigureKind::Humanoid, count, 11);
    let shapes = generate_with(&cfg, &GenerateOptions { target_vertices: vertices }).unwrap();
    shapes.into_iter().map(|s| s.mesh).collect()
}

/// Two good shapes and the bad ones: a non-manifold fin, a 3-vertex mesh, garbage bytes, a
/// zero-area mesh, and a two-component mesh (handled).
fn mixed_folder(dir: &Path) {
    std::fs::create_dir_all(dir).unwrap();
    let h = humanoids(3, 600);
    write_mesh(&dir.join("good_a.off"), &h[0]).unwrap();
    write_mesh(&dir.join("good_b.ply"), &h[1]).unwrap();

    let (mut v, mut f) = h[2].clone().into_parts();
    let [a, b, _] = f[0];
    v.push(Vec3::new(5.0, 5.0, 5.0));
    f.push([a, b, v.len() as u32 - 1]);
    write_mesh(&dir.join("fin.off"), &Mesh::new(v, f).unwrap()).unwrap();

    std::fs::write(dir.join("tri.off"), "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n").unwrap();
    std::fs::write(dir.join("garbage.off"), b"\x00\xff not a mesh at all \x01").unwrap();
    // Degenerate: every face has zero area (collinear vertices), though the connectivity is a
    // closed tetrahedron.
    std::fs::write(
        dir.join("flat.off"),
        "OFF\n4 4 0\n0 0 0\n1 0 0\n2 0 0\n3 0 0\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n",
    )
    .unwrap();

    let (v0, f0) = h[0].clone().into_parts();
    let n0 = v0.len() as u32;
    let mut v = v0.clone();
    v.extend(v0.iter().map(|p| p + Vec3::new(3.0, 0.0, 0.0)));
    let mut f = f0.clone();
    f.extend(f0.iter().map(|t| [t[0] + n0, t[1] + n0, t[2] + n0]));
    write_mesh(&dir.join("two.off"), &Mesh::new(v, f).unwrap()).unwrap();
}

const SMALL: [&str; 6] = ["--vertices", "300", "--remeshings", "4", "--r-min", "100"];

fn args<'a>(input: &'a Path, out: &'a Path, extra: &[&'a str]) -> Vec<&'a str> {
    let mut a = vec!["preprocess", input.to_str().unwrap(), "--out", out.to_str().unwrap()];
    a.extend_from_slice(extra);
    a
}

/// "N done, M up to date, K failed" of the summary line.
fn counts(stderr: &str) -> (usize, usize, usize) {
    let line = stderr.lines().find(|l| l.starts_with("preprocessed ")).unwrap_or_else(|| panic!("{stderr}"));
    let num = |word: &str| -> usize {
        let before = line.split(word).next().unwrap();
        before.rsplit(|c: char| !c.is_ascii_digit()).find(|s| !s.is_empty()).unwrap().parse().unwrap()
    };
    (num(" done"), num(" up to date"), num(" failed"))
}

fn assert_components_separated(a: &ShapeArtifact) {
    let topo = Topology::of(&a.sub);
    assert_eq!(topo.n_components, 2);
    let n = a.geodesics.n;
    for i in (0..n).step_by(7) {
        for j in 0..n {
            let d = a.geodesics.data[i * n + j];
            let same = topo.component_of[i] == topo.component_of[j];
            assert_eq!(d.is_finite(), same, "({i}, {j}) = {d}");
        }
    }
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn bad_shapes_fail_alone_with_one_named_line_and_the_others_are_made() {
    let d = tempfile::tempdir().unwrap();
    let input = d.path().join("in");
    let out = d.path().join("out");
    mixed_folder(&input);
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("notes.txt"), "the user's file").unwrap();

    let (code, stdout, stderr) = run(&args(&input, &out, &SMALL), &[]);
    assert_eq!(code, 1, "{stderr}");
    let made: Vec<&str> = stdout.lines().collect();
    let want: Vec<String> = ["good_a", "good_b", "two"]
        .iter()
        .map(|s| out.join(format!("{s}.safetensors")).display().to_string())
        .collect();
    assert_eq!(made, want, "{stderr}");
    assert_eq!(counts(&stderr), (3, 0, 4), "{stderr}");
    assert!(!stderr.contains("panic"), "{stderr}");

    let failed: Vec<&str> = stderr.lines().filter(|l| l.starts_with("failed: ")).collect();
    assert_eq!(failed.len(), 4, "{stderr}");
    for (file, cause) in
        [("fin.off", "edge-manifold"), ("flat.off", "degenerate"), ("garbage.off", ""), ("tri.off", "too small")]
    {
        let path = input.join(file).display().to_string();
        let line = failed.iter().find(|l| l.contains(&path)).unwrap_or_else(|| panic!("{file} not named: {stderr}"));
        assert!(line.to_lowercase().contains(cause), "{line}");
        assert_eq!(line.matches(&path).count(), 1, "file named once: {line}");
        assert!(!out.join(file.replace(".off", ".safetensors")).exists());
    }
    assert!(stderr.lines().any(|l| l.starts_with("handled: two.off: 2 components")), "{stderr}");

    let two = ShapeArtifact::load(&out.join("two.safetensors")).unwrap();
    assert_eq!(two.sub.n_vertices(), 300);
    assert_components_separated(&two);
    let a = ShapeArtifact::load(&out.join("good_b.safetensors")).unwrap();
    assert_eq!((a.sub.n_vertices(), a.remeshings.len(), a.name.as_str()), (300, 4, "good_b"));
    assert_eq!(std::fs::read_to_string(out.join("notes.txt")).unwrap(), "the user's file");

    // The good shapes are up to date; the bad ones are tried again (and fail again).
    let (code, _, stderr) = run(&args(&input, &out, &SMALL), &[]);
    assert_eq!(code, 1);
    assert_eq!(counts(&stderr), (0, 3, 4), "{stderr}");

    // Nothing to do at all is exit 1 with a message, a missing folder a usage error.
    let (code, _, stderr) = run(&args(&input, &out, &["--pattern", "*.nothing"]), &[]);
    assert_eq!(code, 1);
    assert!(stderr.contains("no mesh files"), "{stderr}");
    let (code, _, _) = run(&args(&d.path().join("nope"), &out, &[]), &[]);
    assert_eq!(code, 2);
    let (code, _, stderr) = run(&args(&input, &out, &["--vertices", "2"]), &[]);
    assert_eq!(code, 2, "{stderr}");
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn the_stage_goes_on_past_bad_shapes_and_the_manifest_lists_them() {
    let d = tempfile::tempdir().unwrap();
    let input = d.path().join("in");
    mixed_folder(&input);
    let toml = format!(
        "[pipeline]\nname = \"bad\"\nseed = 5\n\n[[stage]]\nkind = \"preprocess\"\ninput = {:?}\n\
         out = \"pre\"\ntarget_vertices = 300\nremeshings = {{ count = 3, r_min = 100 }}\ngeodesic = \"dijkstra\"\n",
        input.display().to_string()
    );
    let pipeline = d.path().join("bad.toml");
    std::fs::write(&pipeline, toml).unwrap();
    let run_dir = d.path().join("run");
    let run_args = ["run", pipeline.to_str().unwrap(), "--out", run_dir.to_str().unwrap()];
    let (code, stdout, stderr) = run(&run_args, &[]);
    assert_eq!(code, 1, "{stdout}\n{stderr}");
    assert!(stdout.contains("partial") && stdout.contains("4 items failed"), "{stdout}");
    assert!(stderr.contains("7 shapes: 3 done, 0 up to date, 4 skipped"), "{stderr}");
    for bad in ["fin.off", "flat.off", "garbage.off", "tri.off"] {
        let path = input.join(bad).display().to_string();
        assert!(stderr.lines().any(|l| l.contains("skipped") && l.contains(&path)), "{bad}: {stderr}");
    }

    let m: Value = serde_json::from_slice(&std::fs::read(run_dir.join("manifest.json")).unwrap()).unwrap();
    let s = &m["stages"][0];
    assert_eq!((s["kind"].as_str(), s["status"].as_str()), (Some("preprocess"), Some("partial")));
    assert_eq!(s["items"]["failed"], 4);
    assert_eq!(s["summary"]["ok"], 3);
    let failed = s["summary"]["failed"].as_array().unwrap();
    let names: Vec<&str> = failed.iter().map(|f| f["shape"].as_str().unwrap()).collect();
    assert_eq!(names, ["fin.off", "flat.off", "garbage.off", "tri.off"]);
    for f in failed {
        let e = f["error"].as_str().unwrap();
        assert!(e.contains(&input.join(f["shape"].as_str().unwrap()).display().to_string()), "{e}");
        assert!(!e.contains('\n'));
    }
    assert_eq!(s["summary"]["handled"][0]["shape"], "two.off");
    let outputs: Vec<&str> = s["outputs"].as_array().unwrap().iter().map(|o| o["path"].as_str().unwrap()).collect();
    assert_eq!(outputs, ["pre/good_a.safetensors", "pre/good_b.safetensors", "pre/two.safetensors"]);
    let two = ShapeArtifact::load(&run_dir.join("pre/two.safetensors")).unwrap();
    assert_eq!(two.params["geodesic"], "dijkstra");
    assert_components_separated(&two);

    // A partial stage runs again, redoing only the failed shapes; once they are gone it completes.
    for bad in ["fin.off", "flat.off", "garbage.off", "tri.off"] {
        std::fs::remove_file(input.join(bad)).unwrap();
    }
    std::fs::write(run_dir.join("pre/stray.bin"), "x").unwrap();
    let (code, stdout, stderr) = run(&run_args, &[]);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let m: Value = serde_json::from_slice(&std::fs::read(run_dir.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["stages"][0]["status"], "complete");
    assert_eq!(
        (m["stages"][0]["items"]["reused"].as_u64(), m["stages"][0]["items"]["done"].as_u64()),
        (Some(3), Some(0))
    );
    assert!(!run_dir.join("pre/stray.bin").exists(), "the stage owns its folder");
    let (_, stdout, _) = run(&run_args, &[]);
    assert!(stdout.contains("cached"), "{stdout}");
}

fn artifact_bytes(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "safetensors"))
        .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap()))
        .collect();
    v.sort();
    v
}

fn ledger_entries(out: &Path) -> usize {
    // Finished records only: a kill may leave a hidden temporary file of the atomic write.
    std::fs::read_dir(out.join(".neuromorph/items/preprocess"))
        .map(|d| d.filter(|e| e.as_ref().is_ok_and(|e| !e.file_name().to_string_lossy().starts_with('.'))).count())
        .unwrap_or(0)
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn an_interrupted_run_resumes_and_a_change_redoes_exactly_what_it_affects() {
    let d = tempfile::tempdir().unwrap();
    let input = d.path().join("in");
    std::fs::create_dir_all(&input).unwrap();
    let shapes = humanoids(6, 2000);
    for (i, m) in shapes.iter().enumerate() {
        write_mesh(&input.join(format!("h{i}.off")), m).unwrap();
    }
    let work = ["--vertices", "1500", "--remeshings", "4", "--r-min", "200", "--seed", "9"];

    // Reference on one thread.
    let reference = d.path().join("ref");
    let (code, _, stderr) = run(&args(&input, &reference, &work), &[("RAYON_NUM_THREADS", "1")]);
    assert_eq!(code, 0, "{stderr}");
    let want = artifact_bytes(&reference);
    assert_eq!(want.len(), 6);

    // Kill a two-thread run as soon as its first shape is recorded.
    let out = d.path().join("out");
    let exe = assert_cmd::cargo::cargo_bin("neuromorph");
    let mut child = std::process::Command::new(exe)
        .args(args(&input, &out, &work))
        .env("RAYON_NUM_THREADS", "2")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while ledger_entries(&out) == 0 && t0.elapsed() < Duration::from_secs(300) {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().ok();
    child.wait().unwrap();
    let finished = ledger_entries(&out);
    assert!((1..6).contains(&finished), "killed after {finished} shapes");

    let (code, _, stderr) = run(&args(&input, &out, &work), &[]);
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(counts(&stderr), (6 - finished, finished, 0), "{stderr}");
    assert!(artifact_bytes(&out) == want, "artifacts differ from the one-thread run");
    let (_, _, stderr) = run(&args(&input, &out, &work), &[]);
    assert_eq!(counts(&stderr), (0, 6, 0), "{stderr}");

    // One edited input redoes that shape only; a changed parameter or seed redoes them all.
    let (mut v, f) = shapes[2].clone().into_parts();
    v[0] += Vec3::new(1e-3, 0.0, 0.0);
    write_mesh(&input.join("h2.off"), &Mesh::new(v, f).unwrap()).unwrap();
    let (_, _, stderr) = run(&args(&input, &out, &work), &[]);
    assert_eq!(counts(&stderr), (1, 5, 0), "{stderr}");
    let mut changed = work.to_vec();
    changed[3] = "5";
    let (_, _, stderr) = run(&args(&input, &out, &changed), &[]);
    assert_eq!(counts(&stderr), (6, 0, 0), "{stderr}");
    assert_eq!(ShapeArtifact::load(&out.join("h0.safetensors")).unwrap().remeshings.len(), 5);
    changed[7] = "10";
    let (_, _, stderr) = run(&args(&input, &out, &changed), &[]);
    assert_eq!(counts(&stderr), (6, 0, 0), "{stderr}");
    let (_, _, stderr) = run(&args(&input, &out, &[&changed[..], &["--force"]].concat()), &[]);
    assert_eq!(counts(&stderr), (6, 0, 0), "{stderr}");
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn the_demo_pipeline_preprocesses_its_shapes() {
    let demo = common::demo_run();
    assert_eq!(demo.code, 0, "{}\n{}", demo.stdout, demo.stderr);
    let out = &demo.dir;
    let m: Value = serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    let stage = m["stages"].as_array().unwrap().iter().find(|s| s["kind"] == "preprocess").expect("preprocess stage");
    assert_eq!(stage["status"], "complete");
    let outputs = stage["outputs"].as_array().unwrap();
    assert_eq!(outputs.len(), 8);
    for o in outputs {
        let a = ShapeArtifact::load(&out.join(o["path"].as_str().unwrap())).unwrap();
        assert_eq!(a.sub.n_vertices(), stage["params"]["target_vertices"].as_u64().unwrap() as usize);
        assert_eq!(a.remeshings.len(), stage["params"]["remeshings"]["count"].as_u64().unwrap() as usize);
    }
    assert_eq!(demo.rerun_code, 0);
    assert!(demo.rerun_stdout.lines().all(|l| l.contains("cached")), "{}", demo.rerun_stdout);
}

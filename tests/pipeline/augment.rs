//! The augment stage and `neuromorph augment`: full-resolution lifting (t = 0, rigid motions,
//! topology kept), bad input failing only its pairs, shards merged byte for byte, kill -9 at
//! random moments resuming to the same bytes, `nearest` pairs, the dry run's estimate, and the
//! IGR clouds checked with numpy and trimesh.

use crate::common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command as Process;
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use assert_cmd::Command;
use neuromorph::augment::AugmentShape;
use neuromorph::geometry::bounding_box;
use neuromorph::math::Vec3;
use neuromorph::mesh::Mesh;

fn neuromorph() -> Command {
    let mut c = Command::cargo_bin("neuromorph").expect("binary built");
    c.env("RAYON_NUM_THREADS", "2");
    c
}

/// Six generated humanoids (2000 vertices, one triangulation) and a demo-preset checkpoint
/// trained on them for one short epoch, made once per test binary.
struct Fixture {
    _dir: tempfile::TempDir,
    shapes: PathBuf,
    checkpoint: PathBuf,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let shapes = dir.path().join("shapes");
        neuromorph()
            .args(["-q", "generate", "--kind", "humanoid", "--count", "6", "--seed", "5", "--format", "off", "--out"])
            .arg(&shapes)
            .assert()
            .success();
        let train = dir.path().join("train");
        neuromorph()
            .args(["-q", "train", "--preset", "demo", "--epochs", "1", "--pairs-per-epoch", "4", "--range", "0..6"])
            .arg("--data")
            .arg(&shapes)
            .arg("--out")
            .arg(&train)
            .assert()
            .success();
        Fixture { checkpoint: train.join("ckpt_last.safetensors"), shapes, _dir: dir }
    })
}

fn diag(m: &Mesh) -> f64 {
    bounding_box(m).unwrap().diagonal()
}

fn max_dist(a: &[Vec3], b: &[Vec3]) -> f64 {
    a.iter().zip(b).map(|(p, q)| (p - q).norm()).fold(0.0, f64::max)
}

/// t = 0 gives the source; a rigid motion of the sub-mesh gives the rigidly moved full mesh;
/// faces and vertex order are the source's.
fn check_lifting(name: &str, mesh: &Mesh, resolution: usize) {
    let s = AugmentShape::new(name, mesh, resolution, None, &candle_core::Device::Cpu).unwrap();
    let n_sub = s.prepared.sub.n_vertices();
    let d = diag(mesh);
    let rest = s.lift(&vec![Vec3::zeros(); n_sub]).unwrap();
    assert_eq!(rest.faces(), mesh.faces());
    let e0 = max_dist(rest.vertices(), mesh.vertices()) / d;
    assert!(e0 <= 1e-6, "{name}: t = 0 pose differs from the source by {e0} of the diagonal");

    // A rotation R and translation τ of the normalised sub-mesh moves original vertices by
    // v ↦ c + R(v − c) + τ/s.
    let r = nalgebra::Rotation3::from_euler_angles(0.4, 1.3, -0.7);
    let tau = Vec3::new(0.3, -0.1, 0.2);
    let disp: Vec<Vec3> = s.prepared.sub.vertices().iter().map(|x| r * x + tau - x).collect();
    let moved = s.lift(&disp).unwrap();
    let c = Vec3::from(s.prepared.norm.center);
    let want: Vec<Vec3> = mesh.vertices().iter().map(|v| c + r * (v - c) + tau / s.prepared.norm.scale).collect();
    let e1 = max_dist(moved.vertices(), &want) / d;
    assert!(e1 <= 1e-6, "{name}: rigid motion lifted with error {e1} of the diagonal");
    assert_eq!(moved.faces(), mesh.faces());
    println!("{name}: {} vertices on a {n_sub}-vertex sub-mesh: t=0 error {e0:.2e}, rigid error {e1:.2e} (of the bbox diagonal)", mesh.n_vertices());
}

#[test]
fn lifting_keeps_the_source_at_t0_and_rigid_motions_rigid() {
    let f = fixture();
    let m = neuromorph::mesh::io::read_mesh(&f.shapes.join("humanoid_000.off")).unwrap();
    check_lifting("humanoid_000", &m, 300);
    match common::shared_dir() {
        Some(shared) => {
            let reg = shared.join("data/faust_reg/tr_reg_000.ply");
            let m = neuromorph::mesh::io::read_mesh(&reg).unwrap();
            check_lifting("tr_reg_000", &m, 2000);
        }
        None => common::skip("../shared (FAUST registrations) not found"),
    }
}

/// Every regular file below `dir` (hidden state and manifests excluded) with its bytes.
fn tree(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    for e in walkdir::WalkDir::new(dir)
        .into_iter()
        .filter_entry(|e| e.depth() == 0 || !e.file_name().to_string_lossy().starts_with('.'))
    {
        let e = e.unwrap();
        let rel = e.path().strip_prefix(dir).unwrap().to_string_lossy().into_owned();
        if e.file_type().is_file() && !rel.starts_with("manifest") {
            out.insert(rel, std::fs::read(e.path()).unwrap());
        }
    }
    out
}

fn hidden_temp_files(dir: &Path) -> Vec<PathBuf> {
    walkdir::WalkDir::new(dir)
        .into_iter()
        .filter_map(Result::ok)
        .filter(|e| e.file_type().is_file() && e.file_name().to_string_lossy().ends_with(".tmp"))
        .map(|e| e.path().to_path_buf())
        .collect()
}

fn augment_args(f: &Fixture, out: &Path, extra: &[&str]) -> Vec<String> {
    let mut v: Vec<String> = ["-q", "augment", "--pairs", "ordered", "--times", "0,0.5,1", "--format", "ply,off"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    v.extend([
        "--shapes".into(),
        f.shapes.display().to_string(),
        "--checkpoint".into(),
        f.checkpoint.display().to_string(),
    ]);
    v.extend(["--igr-points".into(), "3000".into(), "--out".into(), out.display().to_string()]);
    v.extend(extra.iter().map(|s| s.to_string()));
    v
}

fn compare(a: &BTreeMap<String, Vec<u8>>, b: &BTreeMap<String, Vec<u8>>, what: &str) {
    let ka: Vec<&String> = a.keys().collect();
    let kb: Vec<&String> = b.keys().collect();
    assert_eq!(ka, kb, "{what}: different file sets");
    for (k, v) in a {
        assert!(v == &b[k], "{what}: {k} differs");
    }
}

#[test]
fn shards_merged_by_an_unsharded_run_equal_one_unsharded_run_byte_for_byte() {
    let f = fixture();
    let d = tempfile::tempdir().unwrap();
    let (a, b) = (d.path().join("a"), d.path().join("b"));
    neuromorph().args(augment_args(f, &a, &[])).assert().success();
    for k in 0..3 {
        neuromorph().args(augment_args(f, &b, &["--shard", &format!("{k}/3")])).assert().success();
    }
    assert!(b.join("manifest.shard-2-of-3.json").is_file());
    let out = neuromorph().args(augment_args(f, &b, &[])).assert().success().get_output().stdout.clone();
    let manifest: serde_json::Value = serde_json::from_slice(&std::fs::read(b.join("manifest.json")).unwrap()).unwrap();
    let items = &manifest["stages"][0]["items"];
    assert_eq!(
        (items["done"].as_u64(), items["reused"].as_u64()),
        (Some(0), Some(36)),
        "{}",
        String::from_utf8_lossy(&out)
    );
    let (ta, tb) = (tree(&a), tree(&b));
    compare(&ta, &tb, "sharded vs unsharded");
    // 30 ordered pairs × 3 times × 2 formats + 6 originals' and 90 poses' clouds + 4 IGR tables + 3 stage tables.
    assert_eq!(ta.len(), 30 * 3 * 2 + 96 + 4 + 3, "{:?}", ta.keys().take(5).collect::<Vec<_>>());
    let bytes: usize = ta.values().map(Vec::len).sum();
    println!("sharded (3) + merge vs unsharded: {} files, {} bytes, all equal", ta.len(), bytes);
    // A damaged pose of a recorded pair: the next run redoes that pair alone (its shapes prepared
    // for it on the spot) and the bytes come back.
    let damaged = b.join("poses/humanoid_003/humanoid_003_to_humanoid_001_t0.5000.ply");
    std::fs::write(&damaged, b"not a mesh").unwrap();
    neuromorph().args(augment_args(f, &b, &[])).assert().success();
    let manifest: serde_json::Value = serde_json::from_slice(&std::fs::read(b.join("manifest.json")).unwrap()).unwrap();
    let items = &manifest["stages"][0]["items"];
    assert_eq!((items["done"].as_u64(), items["reused"].as_u64()), (Some(1), Some(35)));
    compare(&ta, &tree(&b), "repaired vs unsharded");
}

#[test]
fn kill_minus_9_at_random_moments_resumes_to_the_same_bytes() {
    let f = fixture();
    let d = tempfile::tempdir().unwrap();
    let (a, b) = (d.path().join("a"), d.path().join("b"));
    let t0 = Instant::now();
    neuromorph().args(augment_args(f, &a, &["--resolution", "600"])).assert().success();
    let full = t0.elapsed();
    let bin = assert_cmd::cargo::cargo_bin("neuromorph");
    let ledger = b.join(".neuromorph/items/augment");
    let recorded = || {
        std::fs::read_dir(&ledger)
            .map(|r| r.filter_map(Result::ok).filter(|e| !e.file_name().to_string_lossy().starts_with('.')).count())
            .unwrap_or(0)
    };
    // Kill moments spread over the run (seeded), each run killed with SIGKILL and restarted, until
    // a run finishes on its own; that run must reuse every recorded item and redo the others.
    let mut rng_state = 0x9e3779b97f4a7c15u64;
    let mut kills = 0;
    let mut before_last = None;
    for _ in 0..20 {
        rng_state = rng_state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        let frac = 0.1 + 0.6 * ((rng_state >> 33) as f64 / (1u64 << 31) as f64);
        let before = recorded();
        // A moment within the work left (finished items are skipped), after the process start.
        let left = 1.0 - before as f64 / 36.0;
        let frac = 0.05 + frac * left;
        let mut child = Process::new(&bin)
            .args(augment_args(f, &b, &["--resolution", "600"]))
            .env("RAYON_NUM_THREADS", "2")
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(full.mul_f64(frac).min(Duration::from_secs(30)));
        if child.try_wait().unwrap().is_none() {
            child.kill().unwrap(); // SIGKILL
            child.wait().unwrap();
            kills += 1;
        } else {
            assert!(child.wait().unwrap().success());
            before_last = Some(before);
            break;
        }
    }
    let before_last = match before_last {
        Some(b) => b,
        None => {
            let before = recorded();
            neuromorph().args(augment_args(f, &b, &["--resolution", "600"])).assert().success();
            before
        }
    };
    let manifest: serde_json::Value = serde_json::from_slice(&std::fs::read(b.join("manifest.json")).unwrap()).unwrap();
    let items = &manifest["stages"][0]["items"];
    let (done, reused) = (items["done"].as_u64().unwrap(), items["reused"].as_u64().unwrap());
    assert_eq!(done + reused, 36);
    assert_eq!(reused as usize, before_last, "every recorded item is reused, only unrecorded ones redone");
    compare(&tree(&a), &tree(&b), "killed and resumed vs uninterrupted");
    assert!(hidden_temp_files(&b.join("poses")).is_empty() && hidden_temp_files(&b.join("igr")).is_empty());
    println!("{kills} SIGKILLs during an augment run of {:.1} s; final run redid {done} and reused {reused} items; all outputs byte-identical", full.as_secs_f64());
    assert!(kills >= 5, "too few kills landed ({kills})");
}

#[test]
fn bad_shapes_fail_their_pairs_and_the_others_go_on() {
    let f = fixture();
    let d = tempfile::tempdir().unwrap();
    let shapes = d.path().join("shapes");
    std::fs::create_dir_all(&shapes).unwrap();
    for n in ["humanoid_000", "humanoid_001", "humanoid_002"] {
        std::fs::copy(f.shapes.join(format!("{n}.off")), shapes.join(format!("{n}.off"))).unwrap();
    }
    std::fs::write(shapes.join("broken.off"), "OFF\n3 1 0\n0 0 0\n1 0\n").unwrap();
    // A valid mesh with fewer vertices than the model's resolution (300).
    let tiny = Mesh::from_arrays(
        &[[0., 0., 0.], [1., 0., 0.], [0., 1., 0.], [0., 0., 1.]],
        &[[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    )
    .unwrap();
    neuromorph::mesh::io::write_mesh(&shapes.join("tiny.off"), &tiny).unwrap();
    let out = d.path().join("out");
    let r = neuromorph()
        .args(["-q", "augment", "--shapes"])
        .arg(&shapes)
        .arg("--checkpoint")
        .arg(&f.checkpoint)
        .arg("--out")
        .arg(&out)
        .assert()
        .code(1);
    let stdout = String::from_utf8_lossy(&r.get_output().stdout).into_owned();
    assert!(stdout.contains("items failed"), "{stdout}");
    let failures = std::fs::read_to_string(out.join("failures.csv")).unwrap();
    let lines: Vec<&str> = failures.lines().skip(1).collect();
    // 5 shapes → 10 pairs; those with broken (4) or tiny (4, one shared) fail: 7.
    assert_eq!(lines.len(), 7, "{failures}");
    assert!(lines.iter().filter(|l| l.contains("broken")).all(|l| l.contains("broken.off")), "{failures}");
    assert!(failures.contains("fewer than the model's resolution 300"), "{failures}");
    let in_ledger = std::fs::read_dir(out.join(".neuromorph/items/augment"))
        .unwrap()
        .filter_map(Result::ok)
        .filter(|e| e.file_name().to_string_lossy().ends_with(".failed.json"))
        .count();
    assert_eq!(in_ledger, 7, "each failed pair's error is kept in the ledger");
    let poses = neuromorph::augment::read_poses_csv(&out.join("poses.csv")).unwrap();
    let pairs: std::collections::BTreeSet<(String, String)> =
        poses.iter().map(|p| (p.source.clone(), p.target.clone())).collect();
    assert_eq!(pairs.len(), 3, "the three good pairs are done: {pairs:?}");
    println!("{} failed pairs, one line each, e.g. {}", lines.len(), lines[0]);
}

#[test]
fn nearest_pairs_and_the_dry_run_estimate() {
    let f = fixture();
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("out");
    let base = |extra: &[&str]| {
        let mut c = neuromorph();
        c.args([
            "-q",
            "augment",
            "--pairs",
            "nearest:2",
            "--correspondence",
            "shared_topology",
            "--interpolation",
            "linear",
        ])
        .arg("--shapes")
        .arg(&f.shapes)
        .arg("--out")
        .arg(&out)
        .args(extra);
        c
    };
    let dry = base(&["--dry-run"]).assert().success().get_output().stdout.clone();
    let dry = String::from_utf8_lossy(&dry).into_owned();
    assert!(dry.contains("12 pairs of 6 shapes: 36 files"), "{dry}");
    assert!(!out.join("poses").exists(), "a dry run writes nothing");
    base(&[]).assert().success();
    let poses = neuromorph::augment::read_poses_csv(&out.join("poses.csv")).unwrap();
    assert_eq!(poses.len(), 36);
    let written: u64 = walkdir::WalkDir::new(out.join("poses"))
        .into_iter()
        .filter_map(Result::ok)
        .filter(|e| e.file_type().is_file())
        .map(|e| e.metadata().unwrap().len())
        .sum();
    let mb: f64 = dry.split("files, ").nth(1).unwrap().split(" MB").next().unwrap().parse().unwrap();
    assert!(
        (mb * 1e6 - written as f64).abs() <= 0.05e6 + 0.01 * written as f64,
        "estimate {mb} MB, written {written} bytes"
    );
    for s in 0..6 {
        assert_eq!(poses.iter().filter(|p| p.source == format!("humanoid_{s:03}")).count(), 6);
    }
    println!("nearest:2 → 12 pairs; dry run said {mb} MB, {written} bytes written");
}

#[test]
fn igr_clouds_pass_numpy_and_trimesh_checks() {
    let Some(py) = common::oracle_python() else {
        return common::skip("oracle python (.venv-oracle) not found");
    };
    let f = fixture();
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("out");
    neuromorph()
        .args([
            "-q",
            "augment",
            "--shape",
            "humanoid_000",
            "--shape",
            "humanoid_003",
            "--shape",
            "humanoid_004",
            "--igr-points",
            "20000",
        ])
        .arg("--shapes")
        .arg(&f.shapes)
        .arg("--checkpoint")
        .arg(&f.checkpoint)
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    let o = Process::new(py)
        .arg(common::repo_root().join("tests/oracle/igr_check.py"))
        .arg(&out)
        .arg(&f.shapes)
        .arg("20000")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    assert_eq!(r["clouds"], 3 + 3 * 3);
    println!("IGR clouds (numpy + trimesh): {}", stdout.trim());
}

#[test]
fn identity_maps_give_the_shared_topology_poses() {
    // The generated humanoids share one vertex order, so the identity map per pair is their true
    // correspondence: `maps` must then make exactly the poses `shared_topology` makes.
    let f = fixture();
    let d = tempfile::tempdir().unwrap();
    let maps = d.path().join("maps");
    std::fs::create_dir_all(&maps).unwrap();
    let n = neuromorph::mesh::io::read_mesh(&f.shapes.join("humanoid_000.off")).unwrap().n_vertices();
    let identity: String = (0..n).map(|i| format!("{i}\n")).collect();
    for (s, t) in [(0, 1), (0, 2), (1, 2)] {
        std::fs::write(maps.join(format!("humanoid_{s:03}_to_humanoid_{t:03}")), &identity).unwrap();
    }
    let run = |corr: String, out: &Path| {
        neuromorph()
            .args(["-q", "augment", "--shape", "humanoid_000", "--shape", "humanoid_001", "--shape", "humanoid_002"])
            .arg("--shapes")
            .arg(&f.shapes)
            .arg("--checkpoint")
            .arg(&f.checkpoint)
            .args(["--correspondence", &corr])
            .arg("--out")
            .arg(out)
            .assert()
            .success();
    };
    let (a, b) = (d.path().join("shared"), d.path().join("maps_out"));
    run("shared_topology".into(), &a);
    run(format!("maps:{}", maps.display()), &b);
    let (ta, tb) = (tree(&a.join("poses")), tree(&b.join("poses")));
    assert_eq!(ta.len(), 9);
    compare(&ta, &tb, "maps (identity) vs shared_topology");
    // A map of the wrong length fails its pair with a message; the others go on.
    std::fs::write(maps.join("humanoid_000_to_humanoid_002"), "0\n1\n").unwrap();
    let c = d.path().join("bad_map");
    let r = neuromorph()
        .args(["-q", "augment", "--shape", "humanoid_000", "--shape", "humanoid_001", "--shape", "humanoid_002"])
        .arg("--shapes")
        .arg(&f.shapes)
        .arg("--checkpoint")
        .arg(&f.checkpoint)
        .arg("--correspondence")
        .arg(format!("maps:{}", maps.display()))
        .arg("--out")
        .arg(&c)
        .assert()
        .code(1);
    drop(r);
    let failures = std::fs::read_to_string(c.join("failures.csv")).unwrap();
    assert!(failures.contains("maps/humanoid_000_to_humanoid_002: map has 2 entries"), "{failures}");
    assert_eq!(failures.lines().count(), 2, "{failures}");
    println!(
        "identity maps = shared_topology: 9 pose files equal; a short map fails its pair: {}",
        failures.lines().nth(1).unwrap()
    );
}

#[test]
fn a_second_writer_is_refused_at_once_and_a_killed_ones_lock_does_not_block() {
    let f = fixture();
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("out");
    let bin = assert_cmd::cargo::cargo_bin("neuromorph");
    let mut first = Process::new(&bin)
        .args(augment_args(f, &out, &["--resolution", "1000"]))
        .env("RAYON_NUM_THREADS", "2")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let owner = out.join(".neuromorph/run.owner");
    let t0 = Instant::now();
    while !owner.is_file() && t0.elapsed() < Duration::from_secs(20) {
        std::thread::sleep(Duration::from_millis(20));
    }
    let t1 = Instant::now();
    let second = neuromorph().args(augment_args(f, &out, &[])).output().unwrap();
    let refused_in = t1.elapsed();
    let err = String::from_utf8_lossy(&second.stderr).into_owned();
    let still_running = first.try_wait().unwrap().is_none();
    first.kill().unwrap(); // SIGKILL: the kernel drops its lock
    first.wait().unwrap();
    assert!(still_running, "the first run ended before the second started; nothing was tested");
    assert_eq!(second.status.code(), Some(2), "{err}");
    assert!(err.contains("in use") && err.contains(&format!("pid {}", first.id())), "{err}");
    assert!(refused_in < Duration::from_secs(2), "refused after {refused_in:?}");
    // The killed run held the lock: the next run takes it and completes (resuming its items).
    neuromorph().args(augment_args(f, &out, &[])).assert().success();
    println!("second writer refused in {:.0} ms: {}", refused_in.as_secs_f64() * 1e3, err.trim());
}

/// The stderr of `run --dry-run` on a one-stage augment pipeline (in `dir`, on the fixture) with
/// the extra stage line `line`, asserting that it fails.
fn dry_run_refusal(f: &Fixture, dir: &Path, line: &str) -> String {
    let file = dir.join("p.toml");
    std::fs::write(
        &file,
        format!(
            "[pipeline]\nname = \"p\"\nseed = 1\nout = \"{}\"\n\n[[stage]]\nkind = \"augment\"\ncheckpoint = \"{}\"\n\
             shapes_dir = \"{}\"\n{line}\n",
            dir.join("run").display(),
            f.checkpoint.display(),
            f.shapes.display()
        ),
    )
    .unwrap();
    let o = neuromorph().args(["-q", "run", "--dry-run"]).arg(&file).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!o.status.success(), "the dry run passed: {err}");
    err
}

/// `--adapt-steps` tunes a copy of Ψ on each pair (Φ untouched): the model's poses change, the
/// correspondences do not (the linear baseline on the same ΠY is the same to the byte), and the
/// run is deterministic. A pipeline `adapt` that would tune Φ is refused.
#[test]
fn interpolator_adaptation_changes_the_frames_not_the_map() {
    let f = fixture();
    let d = tempfile::tempdir().unwrap();
    let run = |extra: &[&str], out: &Path| {
        neuromorph()
            .args(["-q", "augment", "--shape", "humanoid_000", "--shape", "humanoid_003", "--times", "0.5,1"])
            .arg("--shapes")
            .arg(&f.shapes)
            .arg("--checkpoint")
            .arg(&f.checkpoint)
            .args(extra)
            .arg("--out")
            .arg(out)
            .assert()
            .success();
        neuromorph::augment::read_poses_csv(&out.join("poses.csv")).unwrap()
    };
    let adapt = ["--adapt-steps", "4", "--adapt-lr", "1e-3", "--adapt-lambda-arap", "3"];
    let plain = run(&[], &d.path().join("plain"));
    let tuned = run(&adapt, &d.path().join("tuned"));
    let again = run(&adapt, &d.path().join("again"));
    assert_eq!(tree(&d.path().join("tuned/poses")), tree(&d.path().join("again/poses")), "not deterministic");
    let pick = |rows: &[neuromorph::augment::PoseRecord], interp: &str| -> Vec<(f64, Option<f64>, Option<f64>)> {
        rows.iter()
            .filter(|r| r.interpolation == interp)
            .map(|r| (r.t, r.conformal_distortion, r.chamfer_x1_to_y))
            .collect()
    };
    assert_eq!(pick(&plain, "linear"), pick(&tuned, "linear"), "the correspondences changed");
    assert_ne!(pick(&plain, "model"), pick(&tuned, "model"), "the adaptation did not change the frames");
    assert_eq!(pick(&tuned, "model"), pick(&again, "model"));

    let err = dry_run_refusal(f, d.path(), "adapt = { steps = 2 }");
    assert!(err.contains("adapt tunes the interpolator"), "{err}");
}

/// `--interpolation arap` needs no checkpoint: with a dense correspondence it fits the full mesh
/// to the target, so its frame at t = 1 lies on the target and its frame at t = 0.5 keeps the
/// figure's shape where the straight line does not; identity maps give the same bytes as the
/// shared vertex order; the weight is part of what a run is; `arap` without it is refused.
#[test]
fn arap_interpolation_fits_the_full_mesh_and_keeps_its_shape() {
    let f = fixture();
    let d = tempfile::tempdir().unwrap();
    let run = |extra: &[&str], out: &Path| {
        neuromorph()
            .args(["-q", "augment", "--shape", "humanoid_000", "--shape", "humanoid_003", "--times", "0.5,1"])
            .args(["--interpolation", "arap"])
            .arg("--shapes")
            .arg(&f.shapes)
            .args(extra)
            .arg("--out")
            .arg(out)
            .assert()
            .success();
        neuromorph::augment::read_poses_csv(&out.join("poses.csv")).unwrap()
    };
    let rows = run(&["--correspondence", "shared_topology"], &d.path().join("shared"));
    let get = |interp: &str, t: f64| rows.iter().find(|r| r.interpolation == interp && r.t == t).unwrap().clone();
    let (arap, linear) = (get("arap", 0.5), get("linear", 0.5));
    let (a, l) = (arap.conformal_distortion.unwrap(), linear.conformal_distortion.unwrap());
    assert!(a < 0.5 * l, "t = 0.5: ARAP {a}, linear {l}");
    assert!(arap.conformal_distortion_sub.is_some());
    // At t = 1 the pose reaches the target: its vertices are far nearer theirs than the source's
    // are, and its surface lies on the target's. Both in normalised coordinates (each shape
    // centred and scaled by its own parameters, the pose by its source's), where the poses are made.
    use neuromorph::geometry::normalize_official;
    let read = |p: &Path| neuromorph::mesh::io::read_mesh(p).unwrap();
    let (source, params) = normalize_official(&read(&f.shapes.join("humanoid_000.off")), 0.44).unwrap();
    let target = normalize_official(&read(&f.shapes.join("humanoid_003.off")), 0.44).unwrap().0;
    let end = read(&d.path().join("shared/poses/humanoid_000/humanoid_000_to_humanoid_003_t1.0000.ply"));
    let c = Vec3::from(params.center);
    let end: Vec<Vec3> = end.vertices().iter().map(|v| (v - c) * params.scale).collect();
    let mean_miss =
        |v: &[Vec3]| v.iter().zip(target.vertices()).map(|(a, b)| (a - b).norm()).sum::<f64>() / v.len() as f64;
    let (miss, still) = (mean_miss(&end), mean_miss(source.vertices()));
    let still_chamfer =
        neuromorph::eval::interpolation::chamfer_one_sided(source.vertices(), target.vertices()).unwrap();
    let chamfer = get("arap", 1.0).chamfer_x1_to_y.unwrap();
    assert!(miss < 0.25 * still, "t = 1 misses its vertices by {miss} on average; not moving, by {still}");
    assert!(chamfer < 0.2 * still_chamfer, "Chamfer X(1) -> Y {chamfer}; not moving, {still_chamfer}");

    let n = target.n_vertices();
    let maps = d.path().join("maps");
    std::fs::create_dir_all(&maps).unwrap();
    std::fs::write(maps.join("humanoid_000_to_humanoid_003"), (0..n).map(|i| format!("{i}\n")).collect::<String>())
        .unwrap();
    run(&["--correspondence", &format!("maps:{}", maps.display())], &d.path().join("maps_out"));
    compare(&tree(&d.path().join("shared/poses")), &tree(&d.path().join("maps_out/poses")), "identity maps, ARAP");

    let stiff = run(&["--correspondence", "shared_topology", "--arap-weight", "2000"], &d.path().join("stiff"));
    let stiff_end = stiff.iter().find(|r| r.interpolation == "arap" && r.t == 1.0).unwrap();
    assert!(
        stiff_end.chamfer_x1_to_y.unwrap() < get("arap", 1.0).chamfer_x1_to_y.unwrap(),
        "a stiffer fit should reach the target more closely"
    );

    let err = dry_run_refusal(f, d.path(), "arap = { weight = 10 }");
    assert!(err.contains("interpolation is not \"arap\""), "{err}");
    println!(
        "ARAP t = 0.5: {a:.4} against linear {l:.4}; t = 1: vertex miss {miss:.4} (still {still:.4}), \
         Chamfer {chamfer:.5} (still {still_chamfer:.5})"
    );
}

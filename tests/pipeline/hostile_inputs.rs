//! Hostile and broken inputs, everywhere (docs/io.md, "Hostile inputs").
//!
//! The corpus of `tests/hostile/mod.rs` (60 kinds of broken, strange or foreign files) goes
//! through every command that reads meshes: `scan` (the folder, and each file alone),
//! `preprocess`, `match` (each file as Y and as X), `interpolate`, `refine` (the files refused
//! when read), `augment`, `evaluate`, and a `run` pipeline holding the scan, preprocess, match,
//! augment and evaluate stages. Each run: no panic and no signal, the documented exit code, a
//! one-line error naming the file and its cause, and batches that go on, make the good outputs and
//! list every failure.
//!
//! The second half damages the pipeline's own files (artifacts, checkpoints, map files, the eigen
//! and geodesic caches, the item ledger, the manifest): a file the user names is refused with a
//! clear one-line error; what the pipeline owns is recomputed.

use crate::hostile;

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use hostile::{Case, Expect};
use serde_json::Value;

fn neuromorph() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_neuromorph"));
    c.env("RAYON_NUM_THREADS", "2").env_remove("RUST_LOG");
    c
}

/// What a run of the binary left.
struct Out {
    code: i32,
    stdout: String,
    stderr: String,
}

/// Runs `cmd`; a signal (a crash, an abort) or a panic message fails the test.
fn run(cmd: &mut Command, what: &str) -> Out {
    let o = cmd.output().expect("the binary runs");
    let code = o.status.code().unwrap_or_else(|| panic!("{what}: killed by a signal ({:?})", o.status));
    let out = Out {
        code,
        stdout: String::from_utf8_lossy(&o.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&o.stderr).into_owned(),
    };
    assert!(!out.stderr.contains("panicked") && !out.stdout.contains("panicked"), "{what}: panic\n{}", out.stderr);
    out
}

/// A path as one-line messages show it (the error chain turns a newline into a space).
fn shown(p: &Path) -> String {
    p.display().to_string().replace(['\n', '\r'], " ")
}

fn has_cause(text: &str, case: &Case) -> bool {
    let t = text.to_lowercase();
    case.causes().iter().any(|c| t.contains(c))
}

fn json(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))).unwrap()
}

/// The corpus and a tiny checkpoint (hidden width 8, 100-vertex sub-meshes, one epoch of two
/// pairs on three other humanoids), made once per test binary.
struct Fixture {
    dir: tempfile::TempDir,
    corpus: PathBuf,
    cases: Vec<Case>,
    checkpoint: PathBuf,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let corpus = dir.path().join("corpus");
        let cases = hostile::write_corpus(&corpus);
        let shapes = dir.path().join("train_shapes");
        std::fs::create_dir_all(&shapes).unwrap();
        for (i, m) in hostile::humanoids(3, 5).iter().enumerate() {
            neuromorph::mesh::io::write_mesh(&shapes.join(format!("h{i}.off")), m).unwrap();
        }
        let train = dir.path().join("train");
        let o = run(
            neuromorph()
                .args(["-q", "train", "--preset", "demo", "--epochs", "1", "--pairs-per-epoch", "2"])
                .args(["--resolution", "100", "--hidden", "8", "--data"])
                .arg(&shapes)
                .arg("--out")
                .arg(&train),
            "train",
        );
        assert_eq!(o.code, 0, "{}", o.stderr);
        Fixture { checkpoint: train.join("ckpt_last.safetensors"), corpus, cases, dir }
    })
}

impl Fixture {
    fn listed(&self) -> Vec<&Case> {
        self.cases.iter().filter(|c| c.listed()).collect()
    }
    fn path(&self, c: &Case) -> PathBuf {
        self.corpus.join(&c.name)
    }
}

#[test]
fn the_corpus_has_at_least_thirty_kinds_of_each_sort() {
    let f = fixture();
    let n = |p: fn(&Expect) -> bool| f.cases.iter().filter(|c| p(&c.expect)).count();
    let bad = n(|e| !matches!(e, Expect::Good));
    println!(
        "corpus: {} files: {} good, {} unusable, {} unreadable, {} not a file",
        f.cases.len(),
        n(|e| matches!(e, Expect::Good)),
        n(|e| matches!(e, Expect::Unusable(_))),
        n(|e| matches!(e, Expect::Unreadable(_))),
        n(|e| matches!(e, Expect::NotAFile(_)))
    );
    assert!(f.cases.len() >= 60 && bad >= 30, "{} cases, {bad} bad", f.cases.len());
    let names: BTreeSet<&str> = f.cases.iter().map(|c| c.stem()).collect();
    assert_eq!(names.len(), f.cases.len(), "stems are unique");
}

#[test]
fn scan_reports_every_file_once_with_its_cause() {
    let f = fixture();
    let o = run(neuromorph().arg("scan").arg(&f.corpus), "scan");
    assert_eq!(o.code, 0, "{}", o.stderr);
    let listed = f.listed();
    assert!(o.stderr.contains(&format!("scanned {} files", listed.len())), "{}", o.stderr);
    let failed: Vec<&str> = o.stderr.lines().filter(|l| l.starts_with("failed: ")).collect();
    for c in &listed {
        // Control characters of names are escaped: every file stays on one line.
        let prefix = format!("failed: {}: ", c.name.replace('\n', "\\n"));
        let lines: Vec<&&str> = failed.iter().filter(|l| l.starts_with(&prefix)).collect();
        match &c.expect {
            Expect::Unreadable(_) => {
                assert_eq!(lines.len(), 1, "{}: {lines:?}\n{}", c.name, o.stderr);
                assert!(has_cause(lines[0], c), "{}: {}", c.name, lines[0]);
            }
            _ => assert!(lines.is_empty(), "{} ({}) reported: {lines:?}", c.name, c.what),
        }
    }
    let unreadable = listed.iter().filter(|c| matches!(c.expect, Expect::Unreadable(_))).count();
    assert_eq!(failed.len(), unreadable, "{}", o.stderr);
    // One table row per listed file (and none for the folder named like a mesh).
    assert_eq!(o.stdout.lines().count(), 1 + listed.len(), "{}", o.stdout);
    assert!(!o.stdout.contains("folder.off"));

    // The CSV report: the same statuses.
    let csv = f.dir.path().join("scan.csv");
    assert_eq!(run(neuromorph().args(["-q", "scan"]).arg(&f.corpus).arg("--out").arg(&csv), "scan --out").code, 0);
    let mut r = csv::Reader::from_path(&csv).unwrap();
    let status: BTreeMap<String, String> =
        r.records().map(|r| r.unwrap()).map(|r| (r[0].to_string(), r[2].to_string())).collect();
    assert_eq!(status.len(), listed.len());
    for c in &listed {
        let s = &status[&c.name];
        assert_eq!(s == "ok", !matches!(c.expect, Expect::Unreadable(_)), "{}: {s}", c.name);
    }

    // Each file alone: exit 0 when it reads, 1 with its one failure line when it does not.
    for c in &f.cases {
        let o = run(neuromorph().arg("scan").arg(f.path(c)), &c.name);
        match &c.expect {
            Expect::Good | Expect::Unusable(_) => assert_eq!(o.code, 0, "{}: {}", c.name, o.stderr),
            Expect::Unreadable(_) => {
                assert_eq!(o.code, 1, "{}: {}", c.name, o.stderr);
                let failed: Vec<&str> = o.stderr.lines().filter(|l| l.starts_with("failed: ")).collect();
                assert!(failed.len() == 1 && has_cause(failed[0], c), "{}: {}", c.name, o.stderr);
            }
            // A folder is scanned as a folder: here an empty one.
            Expect::NotAFile(_) => assert!(o.code == 1 && o.stderr.contains("no matching files"), "{}", o.stderr),
        }
    }
}

#[test]
fn preprocess_makes_the_good_shapes_and_names_every_bad_one() {
    let f = fixture();
    let out = tempfile::tempdir().unwrap();
    let args = |c: &mut Command| {
        c.env("RUST_LOG", "off").arg("preprocess").arg(&f.corpus).arg("--out").arg(out.path()).args([
            "--vertices",
            "100",
            "--remeshings",
            "2",
            "--r-min",
            "50",
        ]);
    };
    let mut c = neuromorph();
    args(&mut c);
    let o = run(&mut c, "preprocess");
    assert_eq!(o.code, 1, "{}", o.stderr);
    let listed = f.listed();
    let good: Vec<&&Case> = listed.iter().filter(|c| c.expect == Expect::Good).collect();
    let made: BTreeSet<String> = o.stdout.lines().map(String::from).collect();
    let want: BTreeSet<String> =
        good.iter().map(|c| out.path().join(format!("{}.safetensors", c.stem())).display().to_string()).collect();
    assert_eq!(made, want, "{}", o.stderr);
    let failed: Vec<&str> = o.stderr.lines().filter(|l| l.starts_with("failed: ")).collect();
    for c in listed.iter().filter(|c| c.expect != Expect::Good) {
        let path = shown(&f.path(c));
        let lines: Vec<&&str> = failed.iter().filter(|l| l.contains(&format!("{path}: "))).collect();
        assert_eq!(lines.len(), 1, "{}: {lines:?}\n{}", c.name, o.stderr);
        assert!(has_cause(lines[0], c), "{}: {}", c.name, lines[0]);
        assert_eq!(lines[0].matches(&path).count(), 1, "file named once: {}", lines[0]);
    }
    let bad = listed.len() - good.len();
    assert_eq!(failed.len(), bad, "{}", o.stderr);
    let summary = format!("preprocessed {} shapes", listed.len());
    assert!(
        o.stderr.contains(&summary) && o.stderr.contains(&format!("{} done, 0 up to date, {bad} failed", good.len()))
    );

    // Again: the good ones are up to date, the bad ones tried (and failed) again.
    let mut c = neuromorph();
    args(&mut c);
    let o = run(&mut c, "preprocess again");
    assert_eq!(o.code, 1);
    assert!(o.stderr.contains(&format!("0 done, {} up to date, {bad} failed", good.len())), "{}", o.stderr);
}

/// Training reads every shape before it starts, so one bad mesh stops it: exit 2, one line
/// naming a file of the folder and why.
#[test]
fn train_on_the_corpus_stops_naming_a_bad_file() {
    let f = fixture();
    let out = tempfile::tempdir().unwrap();
    let mut c = neuromorph();
    c.args(["-q", "train", "--preset", "demo", "--epochs", "1", "--resolution", "100", "--data"]).arg(&f.corpus);
    let o = run(c.arg("--out").arg(out.path()), "train");
    assert_eq!(o.code, 2, "{}", o.stderr);
    let lines: Vec<&str> = o.stderr.lines().collect();
    assert!(lines.len() == 1 && lines[0].contains(&shown(&f.corpus)), "{}", o.stderr);
    let named = f.cases.iter().find(|c| lines[0].contains(&shown(&f.path(c)))).expect("a file named");
    assert!(named.expect != Expect::Good && has_cause(lines[0], named), "{}", lines[0]);
}

/// A single-pair command on `path`: a good file succeeds, any other exits 2 with one line naming
/// it and its cause.
fn check_single(o: &Out, c: &Case, path: &Path, what: &str) {
    match c.expect {
        Expect::Good => assert_eq!(o.code, 0, "{what} {}: {}", c.name, o.stderr),
        _ => {
            assert_eq!(o.code, 2, "{what} {} ({}) should fail: {}{}", c.name, c.what, o.stdout, o.stderr);
            let lines: Vec<&str> = o.stderr.lines().collect();
            assert_eq!(lines.len(), 1, "{what} {}: not one line: {:?}", c.name, o.stderr);
            assert!(
                lines[0].starts_with("error: ") && lines[0].contains(&shown(path)),
                "{what} {}: {}",
                c.name,
                lines[0]
            );
            assert!(has_cause(lines[0], c), "{what} {}: cause missing: {}", c.name, lines[0]);
        }
    }
}

#[test]
fn match_interpolate_and_refine_refuse_each_bad_file_on_one_line() {
    let f = fixture();
    let out = tempfile::tempdir().unwrap();
    let good = f.corpus.join("good_a.off");
    let mut runs = 0;
    for (k, c) in f.cases.iter().enumerate() {
        let p = f.path(c);
        for (side, (x, y)) in [("Y", (&good, &p)), ("X", (&p, &good))] {
            let map = out.path().join(format!("map_{k}_{side}"));
            let mut cmd = neuromorph();
            cmd.args(["-q", "match", "--checkpoint"]).arg(&f.checkpoint).arg(x).arg(y).arg("--out").arg(&map);
            let o = run(&mut cmd, &c.name);
            check_single(&o, c, &p, &format!("match ({side})"));
            if c.expect == Expect::Good {
                let n = neuromorph::mesh::io::read_mesh(y).unwrap().n_vertices();
                assert_eq!(std::fs::read_to_string(&map).unwrap().lines().count(), n, "{}", c.name);
            }
            runs += 1;
        }
        let frames = out.path().join(format!("frames_{k}"));
        let mut cmd = neuromorph();
        cmd.args(["-q", "interpolate", "--checkpoint"]).arg(&f.checkpoint).arg(&p).arg(&good);
        let o = run(cmd.args(["--t", "0,0.5"]).arg("--out").arg(&frames), &c.name);
        check_single(&o, c, &p, "interpolate");
        if c.expect == Expect::Good {
            assert_eq!(std::fs::read_dir(&frames).unwrap().count(), 2);
        }
        runs += 1;
        // ZoomOut needs no normalisation, so the unusable meshes are not all refused by it; the
        // files refused when read are.
        if !matches!(c.expect, Expect::Unusable(_)) {
            let map = out.path().join(format!("refined_{k}"));
            let mut cmd = neuromorph();
            cmd.args(["-q", "refine"]).arg(&good).arg(&p).arg("--out").arg(&map);
            let o = run(cmd.args(["--k-init", "4", "--k-final", "8", "--step", "2"]), &c.name);
            check_single(&o, c, &p, "refine");
            runs += 1;
        }
    }
    println!("{runs} single-pair runs");
}

/// `good_a` to every other listed file whose name fits on a line.
fn pairs_from_good(f: &Fixture) -> Vec<&Case> {
    f.listed().into_iter().filter(|c| c.plain_name() && c.name != "good_a.off").collect()
}

/// Checks the failures of a per-pair stage's manifest record: exactly the pairs `good_a → bad`,
/// each naming the bad file and its cause.
fn check_pair_failures(f: &Fixture, record: &Value, targets: &[&Case], stage: &str) {
    let failures: BTreeMap<String, String> = record["failures"]
        .as_array()
        .unwrap_or_else(|| panic!("{stage}: no failures: {record}"))
        .iter()
        .map(|x| (x["item"].as_str().unwrap().to_string(), x["error"].as_str().unwrap().to_string()))
        .collect();
    for c in targets {
        let item = failures.iter().find(|(id, _)| id.ends_with(&format!("good_a_to_{}", c.stem())));
        match (&c.expect, item) {
            (Expect::Good, None) => {}
            (Expect::Good, Some(e)) => panic!("{stage}: good pair failed: {e:?}"),
            (_, None) => panic!("{stage}: good_a → {} ({}) did not fail: {failures:?}", c.name, c.what),
            (_, Some((_, e))) => {
                assert!(e.contains(&shown(&f.path(c))) && has_cause(e, c), "{stage}: {}: {e}", c.name);
                assert!(!e.contains('\n'), "{e:?}");
            }
        }
    }
    let bad = targets.iter().filter(|c| c.expect != Expect::Good).count();
    assert_eq!(failures.len(), bad, "{stage}: {failures:?}");
}

#[test]
fn augment_goes_on_past_the_bad_pairs() {
    let f = fixture();
    let d = tempfile::tempdir().unwrap();
    let targets = pairs_from_good(f);
    let list = d.path().join("pairs.txt");
    std::fs::write(&list, targets.iter().map(|c| format!("good_a {}\n", c.stem())).collect::<String>()).unwrap();
    let out = d.path().join("aug");
    let mut cmd = neuromorph();
    cmd.env("RUST_LOG", "off").args(["augment", "--shapes"]).arg(&f.corpus).arg("--checkpoint").arg(&f.checkpoint);
    let o = run(
        cmd.arg(format!("--pairs=list:{}", list.display())).args(["--times", "0.5"]).arg("--out").arg(&out),
        "augment",
    );
    assert_eq!(o.code, 1, "{}{}", o.stdout, o.stderr);
    let bad = targets.iter().filter(|c| c.expect != Expect::Good).count();
    println!("augment: {} pairs, {bad} failed", targets.len());
    assert!(o.stdout.contains("partial in") && o.stdout.contains(&format!("{bad} items failed")), "{}", o.stdout);
    let m = json(&out.join("manifest.json"));
    check_pair_failures(f, &m["stages"][0], &targets, "augment");
    let poses: Vec<String> = std::fs::read_dir(out.join("poses/good_a"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    for c in targets.iter().filter(|c| c.expect == Expect::Good) {
        let prefix = format!("good_a_to_{}_", c.stem());
        assert!(poses.iter().any(|p| p.starts_with(&prefix)), "{}: no pose in {poses:?}", c.name);
    }
}

#[test]
fn evaluate_scores_the_good_pairs_and_fails_the_others() {
    let f = fixture();
    let out = tempfile::tempdir().unwrap();
    let mut cmd = neuromorph();
    cmd.env("RUST_LOG", "off").args(["evaluate", "--shapes"]).arg(&f.corpus);
    let o = run(
        cmd.args(["--shape-ext", "off", "--shared-topology", "--methods", "nn", "--max-points", "20", "--out"])
            .arg(out.path()),
        "evaluate",
    );
    assert_eq!(o.code, 1, "{}{}", o.stdout, o.stderr);
    // The shapes: every listed `.off` (exactly that extension); scored: the good ones with the
    // humanoids' vertex count (shared topology is the ground truth).
    let shapes: Vec<&Case> = f.listed().into_iter().filter(|c| c.name.ends_with(".off")).collect();
    let k = shapes.iter().filter(|c| evaluable(f, c)).count();
    let n = shapes.len();
    println!("evaluate: {n} shapes, {} pairs, {} of them scored", n * (n - 1) / 2, k * (k - 1) / 2);
    assert!(k >= 6, "{k} good shapes");
    let ev = json(&out.path().join("evaluation.json"));
    for m in ev["methods"].as_array().unwrap() {
        assert_eq!(m["pairs"].as_array().unwrap().len(), k * (k - 1) / 2, "{}", m["label"]);
    }
    let failures = ev["failures"].as_array().unwrap();
    assert_eq!(failures.len(), n * (n - 1) / 2 - k * (k - 1) / 2, "{}", o.stderr);
    for c in shapes.iter().filter(|c| matches!(c.expect, Expect::Unreadable(_))) {
        let with_good = |x: &&Value| {
            (x["source"] == c.stem() && x["target"] == "good_a") || (x["source"] == "good_a" && x["target"] == c.stem())
        };
        let e = failures.iter().find(with_good).unwrap_or_else(|| panic!("{}: no failure", c.name));
        let e = e["error"].as_str().unwrap();
        assert!(e.contains(&shown(&f.path(c))) && has_cause(e, c), "{}: {e}", c.name);
    }
    let lines: Vec<&str> = o.stderr.lines().filter(|l| l.starts_with("failed: ")).collect();
    assert_eq!(lines.len(), failures.len());
}

/// True when the evaluation scores the shape: it reads, has the humanoids' vertex count (shared
/// topology is the ground truth) and an area; the geodesic error does not need a manifold, so a
/// duplicated face is scored.
fn evaluable(f: &Fixture, c: &Case) -> bool {
    let manifold_only = matches!(c.expect, Expect::Unusable(causes) if causes.iter().all(|x| x.ends_with("-manifold")));
    (c.expect == Expect::Good || manifold_only)
        && neuromorph::mesh::io::read_mesh(&f.path(c)).is_ok_and(|m| m.n_vertices() == hostile::VERTICES)
}

/// TOML for a pair list `[["good_a", t], …]`.
fn toml_pairs(targets: &[&Case]) -> String {
    let items: Vec<String> = targets.iter().map(|c| format!("[\"good_a\", {:?}]", c.stem())).collect();
    format!("{{ list = [{}] }}", items.join(", "))
}

#[test]
fn a_pipeline_on_the_corpus_goes_on_and_lists_every_failure() {
    let f = fixture();
    let d = tempfile::tempdir().unwrap();
    let targets = pairs_from_good(f);
    let corpus = f.corpus.display().to_string();
    let ckpt = f.checkpoint.display().to_string();
    // The evaluation names its shapes, and a named input must exist and be readable (a broken
    // link, or a file without read permission when not run as root, is a configuration error
    // there, exit 2, checked below).
    let evaluated: Vec<&Case> = targets
        .iter()
        .copied()
        .filter(|c| {
            let named_input_error = ["broken symbolic link", "permission denied"].map(Expect::Unreadable);
            c.name.ends_with(".off") && !named_input_error.contains(&c.expect)
        })
        .collect();
    let names: Vec<String> =
        std::iter::once("\"good_a\"".to_string()).chain(evaluated.iter().map(|c| format!("{:?}", c.stem()))).collect();
    let eval_pairs: Vec<&Case> = evaluated.clone();
    let pipeline = format!(
        r#"[pipeline]
name = "hostile"
seed = 3

[[stage]]
kind = "scan"
dir = {corpus:?}
out = "scan.csv"

[[stage]]
kind = "preprocess"
input = {corpus:?}
out = "pre"
target_vertices = 100
remeshings = {{ count = 2, r_min = 50 }}

[[stage]]
kind = "match"
checkpoint = {ckpt:?}
shapes_dir = {corpus:?}
pairs = {pairs}
out = "maps"

[[stage]]
kind = "augment"
checkpoint = {ckpt:?}
shapes_dir = {corpus:?}
pairs = {pairs}
times = [0.5]
out = "augment"

[[stage]]
kind = "evaluate"
shapes_dir = {corpus:?}
shapes = [{names}]
ground_truth = {{ kind = "shared_topology" }}
pairs = {eval_pairs}
max_points = 20
methods = [{{ kind = "nearest_neighbour" }}]
out = "evaluation.json"
"#,
        pairs = toml_pairs(&targets),
        eval_pairs = toml_pairs(&eval_pairs),
        names = names.join(", "),
    );
    let file = d.path().join("hostile.toml");
    std::fs::write(&file, pipeline).unwrap();
    let run_dir = d.path().join("run");
    let go = || {
        let mut c = neuromorph();
        run(c.env("RUST_LOG", "off").arg("run").arg(&file).arg("--out").arg(&run_dir), "run")
    };
    let o = go();
    assert_eq!(o.code, 1, "{}{}", o.stdout, o.stderr);
    print!("run:\n{}", o.stdout);
    let m = json(&run_dir.join("manifest.json"));
    let stage = |name: &str| m["stages"].as_array().unwrap().iter().find(|s| s["name"] == name).unwrap().clone();
    assert_eq!(stage("scan")["status"], "complete");
    for s in ["preprocess", "match", "augment", "evaluate"] {
        assert_eq!(stage(s)["status"], "partial", "{s}: {}", stage(s));
    }
    check_pair_failures(f, &stage("match"), &targets, "match");
    check_pair_failures(f, &stage("augment"), &targets, "augment");
    let bad_listed = f.listed().iter().filter(|c| c.expect != Expect::Good).count();
    assert_eq!(stage("preprocess")["failures"].as_array().unwrap().len(), bad_listed);
    let scan = std::fs::read_to_string(run_dir.join("scan.csv")).unwrap();
    assert_eq!(csv::Reader::from_reader(scan.as_bytes()).records().count(), f.listed().len());
    for c in targets.iter().filter(|c| c.expect == Expect::Good) {
        assert!(run_dir.join(format!("maps/good_a_to_{}", c.stem())).is_file(), "{}", c.name);
    }
    let ev = json(&run_dir.join("evaluation.json"));
    let scored = ev["methods"][0]["pairs"].as_array().unwrap().len();
    assert_eq!(scored, evaluated.iter().filter(|c| evaluable(f, c)).count());
    assert_eq!(stage("evaluate")["failures"].as_array().unwrap().len(), evaluated.len() - scored);

    // Again: the partial stages run again, the good items come from the ledger.
    let o = go();
    assert_eq!(o.code, 1, "{}{}", o.stdout, o.stderr);
    let m = json(&run_dir.join("manifest.json"));
    let stage = |name: &str| m["stages"].as_array().unwrap().iter().find(|s| s["name"] == name).unwrap().clone();
    assert_eq!(stage("scan")["cached"], true);
    for s in ["preprocess", "match", "augment"] {
        let items = &stage(s)["items"];
        assert_eq!(items["done"], 0, "{s}: {items}");
        assert!(items["reused"].as_u64().unwrap() > 0, "{s}: {items}");
    }

    // A shape named by the evaluation that is a broken link: a configuration error naming it.
    let text =
        std::fs::read_to_string(&file).unwrap().replace("shapes = [\"good_a\"", "shapes = [\"good_a\", \"dangling\"");
    std::fs::write(&file, text).unwrap();
    let o = go();
    assert_eq!(o.code, 2, "{}{}", o.stdout, o.stderr);
    assert!(o.stderr.lines().count() == 1 && o.stderr.contains("dangling.off"), "{}", o.stderr);
}

// ---------------------------------------------------------------------------------------------
// The pipeline's own files, damaged.
// ---------------------------------------------------------------------------------------------

fn flip_bit(p: &Path, at_from_end: usize) {
    let mut b = std::fs::read(p).unwrap();
    let at = b.len() - at_from_end;
    b[at] ^= 0x08;
    std::fs::write(p, b).unwrap();
}

fn truncate(p: &Path, keep: f64) {
    let b = std::fs::read(p).unwrap();
    std::fs::write(p, &b[..(b.len() as f64 * keep) as usize]).unwrap();
}

/// Damaged checkpoints named on the command line: one line naming the file and what is wrong.
#[test]
fn damaged_checkpoints_are_refused_naming_the_file() {
    let f = fixture();
    let d = tempfile::tempdir().unwrap();
    let good = std::fs::read(&f.checkpoint).unwrap();
    let artifact = d.path().join("artifact_dir");
    std::fs::create_dir_all(&artifact).unwrap();
    let shapes = f.corpus.join("good_a.off");
    let o = run(
        neuromorph()
            .env("RUST_LOG", "off")
            .arg("preprocess")
            .arg(&f.corpus)
            .args([
                "--pattern",
                "good_a.off",
                "--pattern",
                "crlf_off.off",
                "--vertices",
                "100",
                "--remeshings",
                "1",
                "--out",
            ])
            .arg(&artifact),
        "preprocess",
    );
    assert_eq!(o.code, 0, "{}", o.stderr);
    // The version in the header, changed in place (same length).
    let key = b"\"format_version\":\"1\"";
    let at = good.windows(key.len()).position(|w| w == key).expect("the checkpoint header holds format_version");
    let mut version = good.clone();
    version[at + key.len() - 2] = b'9';
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("empty", vec![], "checkpoint"),
        ("truncated", good[..good.len() / 2].to_vec(), "checkpoint"),
        (
            "bit_flip",
            {
                let mut b = good.clone();
                let at = b.len() - 100;
                b[at] ^= 0x40;
                b
            },
            "checksum mismatch",
        ),
        ("wrong_version", version, "format version"),
        ("foreign", std::fs::read(artifact.join("good_a.safetensors")).unwrap(), "format"),
        ("garbage", b"\x89PNG\r\n\x1a\nnot a checkpoint".to_vec(), "checkpoint"),
    ];
    for (name, bytes, cause) in cases {
        let p = d.path().join(format!("{name}.safetensors"));
        std::fs::write(&p, bytes).unwrap();
        for what in ["match", "interpolate"] {
            let out = d.path().join(format!("{what}_{name}"));
            let mut c = neuromorph();
            c.args(["-q", what, "--checkpoint"]).arg(&p).arg(&shapes).arg(&shapes).arg("--out").arg(&out);
            let o = run(&mut c, name);
            assert_eq!(o.code, 2, "{what} {name}: {}", o.stderr);
            let lines: Vec<&str> = o.stderr.lines().collect();
            assert!(lines.len() == 1 && lines[0].contains(&p.display().to_string()), "{what} {name}: {}", o.stderr);
            assert!(lines[0].contains(cause), "{what} {name}: {} lacks {cause:?}", lines[0]);
        }
        // augment: every pair needs the model, so the stage fails, naming it.
        let out = d.path().join(format!("augment_{name}"));
        let mut c = neuromorph();
        c.args(["-qq", "augment", "--shapes"]).arg(&f.corpus).args(["--shape", "good_a", "--shape", "crlf_off"]);
        let o = run(c.arg("--checkpoint").arg(&p).arg("--out").arg(&out), name);
        assert_eq!(o.code, 2, "augment {name}: {}", o.stderr);
        assert!(o.stderr.lines().count() == 1 && o.stderr.contains(&p.display().to_string()), "{}", o.stderr);
    }
    // A missing one, and a folder.
    for p in [d.path().join("absent.safetensors"), artifact.clone()] {
        let mut c = neuromorph();
        let o = run(
            c.args(["-q", "match", "--checkpoint"])
                .arg(&p)
                .arg(&shapes)
                .arg(&shapes)
                .arg("--out")
                .arg(d.path().join("m")),
            "missing",
        );
        assert!(
            o.code == 2 && o.stderr.lines().count() == 1 && o.stderr.contains(&p.display().to_string()),
            "{}",
            o.stderr
        );
    }

    // Training again over a damaged last checkpoint starts over (with a warning) instead of failing.
    let train = d.path().join("train");
    let train_args = |c: &mut Command| {
        c.args(["train", "--preset", "demo", "--epochs", "1", "--pairs-per-epoch", "2", "--resolution", "100"])
            .args(["--hidden", "8", "--data"])
            .arg(&artifact)
            .arg("--out")
            .arg(&train);
    };
    let mut c = neuromorph();
    train_args(&mut c);
    assert_eq!(run(&mut c, "train").code, 0);
    truncate(&train.join("ckpt_last.safetensors"), 0.6);
    let mut c = neuromorph();
    train_args(&mut c);
    let o = run(&mut c, "train over a damaged checkpoint");
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(o.stderr.contains("starting over"), "{}", o.stderr);
    assert!(neuromorph::train::read_checkpoint_meta(&train.join("ckpt_last.safetensors")).is_ok());

    // A damaged artifact given to train: refused, naming it.
    flip_bit(&artifact.join("good_a.safetensors"), 50);
    let mut c = neuromorph();
    train_args(&mut c);
    let o = run(c.arg("--fresh"), "train on a damaged artifact");
    assert_eq!(o.code, 2, "{}", o.stderr);
    assert!(o.stderr.contains("good_a.safetensors") && o.stderr.contains("checksum mismatch"), "{}", o.stderr);
}

/// Damaged map files given to `refine --map` and `evaluate --maps`.
#[test]
fn damaged_map_files_are_refused_naming_the_file() {
    let f = fixture();
    let d = tempfile::tempdir().unwrap();
    let x = f.corpus.join("good_a.off");
    let y = f.corpus.join("crlf_off.off");
    let map = d.path().join("good.map");
    let mut c = neuromorph();
    let o =
        run(c.args(["-q", "match", "--checkpoint"]).arg(&f.checkpoint).arg(&x).arg(&y).arg("--out").arg(&map), "match");
    assert_eq!(o.code, 0, "{}", o.stderr);
    let text = std::fs::read_to_string(&map).unwrap();
    let n = hostile::VERTICES;
    let lines: Vec<&str> = text.lines().collect();
    let out_of_range: String = lines
        .iter()
        .enumerate()
        .map(|(i, l)| if i == 7 { format!("{}\n", 10 * n) } else { format!("{l}\n") })
        .collect();
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("truncated", lines[..n / 2].iter().map(|l| format!("{l}\n")).collect::<String>().into_bytes(), "entries"),
        ("cut_mid_line", (text[..text.len() / 2].to_string() + "x").into_bytes(), "bad number"),
        ("out_of_range", out_of_range.into_bytes(), "is vertex"),
        ("negative", format!("-3\n{}", text.split_once('\n').unwrap().1).into_bytes(), "negative index"),
        ("empty", Vec::new(), "0 entries"),
        (
            "utf16",
            [b"\xFF\xFE".as_slice(), &text.encode_utf16().flat_map(|u| u.to_le_bytes()).collect::<Vec<u8>>()].concat(),
            "utf-16",
        ),
        ("garbage", b"\x89PNG\r\n\x1a\n\0\0".to_vec(), "invalid utf-8"),
    ];
    for (name, bytes, cause) in cases {
        let p = d.path().join(format!("{name}.map"));
        std::fs::write(&p, bytes).unwrap();
        let mut c = neuromorph();
        c.args(["-q", "refine"]).arg(&x).arg(&y).arg("--map").arg(&p).arg("--out").arg(d.path().join("r"));
        let o = run(c.args(["--k-init", "4", "--k-final", "8", "--step", "2"]), name);
        assert_eq!(o.code, 2, "refine {name}: {}", o.stderr);
        assert!(o.stderr.lines().count() == 1 && o.stderr.contains(&p.display().to_string()), "{name}: {}", o.stderr);
        assert!(o.stderr.to_lowercase().contains(cause), "{name}: {} lacks {cause:?}", o.stderr);
    }
}

/// The pipeline's own outputs damaged between runs: found by their hashes and recomputed; the
/// caches under `.neuromorph/` are checked and recomputed, never trusted; a damaged ledger record
/// or manifest costs a recomputation, not a failure.
#[test]
fn damaged_pipeline_files_are_recomputed() {
    let f = fixture();
    let d = tempfile::tempdir().unwrap();
    let shapes = d.path().join("shapes");
    std::fs::create_dir_all(&shapes).unwrap();
    for (i, m) in hostile::humanoids(3, 17).iter().enumerate() {
        neuromorph::mesh::io::write_mesh(&shapes.join(format!("h{i}.off")), m).unwrap();
    }
    let pipeline = format!(
        r#"[pipeline]
name = "damage"
seed = 9

[[stage]]
kind = "preprocess"
input = {shapes:?}
out = "pre"
target_vertices = 100
remeshings = {{ count = 2, r_min = 50 }}

[[stage]]
kind = "match"
checkpoint = {ckpt:?}
shapes_dir = {shapes:?}
pairs = "unordered"
out = "maps"

[[stage]]
kind = "refine"
shapes_dir = {shapes:?}
pairs = "unordered"
init = {{ maps = "maps" }}
zoomout = {{ k_init = 4, k_final = 8, step = 2 }}
out = "refined"

[[stage]]
kind = "evaluate"
shapes_dir = {shapes:?}
shapes = ["h0", "h1", "h2"]
ground_truth = {{ kind = "shared_topology" }}
max_points = 20
methods = [{{ kind = "map_files", label = "refined", dir = "refined" }}]
out = "evaluation.json"

[[stage]]
kind = "augment"
checkpoint = {ckpt:?}
shapes_dir = {shapes:?}
pairs = "unordered"
times = [0.5]
out = "augment"
"#,
        shapes = shapes.display().to_string(),
        ckpt = f.checkpoint.display().to_string(),
    );
    let file = d.path().join("damage.toml");
    std::fs::write(&file, pipeline).unwrap();
    let run_dir = d.path().join("run");
    let go = |extra: &[&str]| {
        let mut c = neuromorph();
        let o = run(c.arg("run").arg(&file).arg("--out").arg(&run_dir).args(extra), "run");
        assert_eq!(o.code, 0, "{}{}", o.stdout, o.stderr);
        (o, json(&run_dir.join("manifest.json")))
    };
    let stage =
        |m: &Value, name: &str| m["stages"].as_array().unwrap().iter().find(|s| s["name"] == name).unwrap().clone();
    let action = |o: &Out, name: &str| {
        o.stdout.lines().find(|l| l.split_whitespace().next() == Some(name)).unwrap_or_default().to_string()
    };
    let (_, m) = go(&[]);
    let artifact = run_dir.join("pre/h0.safetensors");
    let artifact_bytes = std::fs::read(&artifact).unwrap();
    let map = run_dir.join("maps/h0_to_h1");
    let map_bytes = std::fs::read(&map).unwrap();
    let evaluation = std::fs::read(run_dir.join("evaluation.json")).unwrap();
    assert_eq!(stage(&m, "refine")["summary"]["eigen_shapes_computed"], 3);

    // A bit flip in an artifact: the stage's output hash differs, the stage runs, the damaged
    // shape alone is redone (the ledger re-hashes outputs), to the same bytes.
    flip_bit(&artifact, 1000);
    let (o, m) = go(&[]);
    assert!(action(&o, "preprocess").contains("outputs changed"), "{}", o.stdout);
    let items = &stage(&m, "preprocess")["items"];
    assert_eq!((items["done"].as_u64(), items["reused"].as_u64()), (Some(1), Some(2)), "{items}");
    assert_eq!(std::fs::read(&artifact).unwrap(), artifact_bytes);
    assert!(action(&o, "match").contains("cached"), "{}", o.stdout);

    // A truncated map: match redoes that pair, to the same bytes, so refine (which reads the
    // maps) finds its inputs as recorded and stays cached.
    truncate(&map, 0.5);
    let (o, m) = go(&[]);
    assert!(action(&o, "match").contains("outputs changed"), "{}", o.stdout);
    assert_eq!(stage(&m, "match")["items"]["done"], 1);
    assert_eq!(std::fs::read(&map).unwrap(), map_bytes);
    assert!(action(&o, "refine").contains("cached"), "{}", o.stdout);

    // Eigen cache entries: a flipped bit, a truncated file, a foreign file (another shape's
    // entry, another resolution) are recomputed, with a warning, to the same maps.
    let cache: Vec<PathBuf> = std::fs::read_dir(run_dir.join(".neuromorph/eigen-cache"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "safetensors"))
        .collect();
    assert_eq!(cache.len(), 3);
    let refined_before = std::fs::read(run_dir.join("refined/h0_to_h1")).unwrap();
    flip_bit(&cache[0], 200);
    truncate(&cache[1], 0.7);
    std::fs::copy(&cache[0], &cache[2]).unwrap();
    let (o, m) = go(&["--force", "--only", "refine"]);
    assert_eq!(stage(&m, "refine")["summary"]["eigen_shapes_computed"], 3, "{}", o.stderr);
    assert!(o.stderr.contains("recomputing eigenpairs") && o.stderr.contains("checksum mismatch"), "{}", o.stderr);
    assert_eq!(std::fs::read(run_dir.join("refined/h0_to_h1")).unwrap(), refined_before);
    let (_, m) = go(&["--force", "--only", "refine"]);
    assert_eq!(stage(&m, "refine")["summary"]["eigen_shapes_computed"], 0, "the recomputed entries are good");

    // A damaged geodesic-row cache file is recomputed: the evaluation is the same.
    let geo: Vec<PathBuf> = std::fs::read_dir(run_dir.join(".neuromorph/geodesic-cache"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "geod"))
        .collect();
    assert!(!geo.is_empty());
    let geo_bytes = std::fs::read(&geo[0]).unwrap();
    flip_bit(&geo[0], 100);
    let _ = go(&["--force", "--only", "evaluate"]);
    assert_eq!(std::fs::read(&geo[0]).unwrap(), geo_bytes);
    assert_eq!(std::fs::read(run_dir.join("evaluation.json")).unwrap(), evaluation);

    // Augment's outputs: a damaged pose and a damaged table are found by their hashes; the pose's
    // pair alone is redone and the table rewritten, both to the same bytes.
    let pose = run_dir.join("augment/poses/h0/h0_to_h2_t0.5000.ply");
    let table = run_dir.join("augment/poses.csv");
    let (pose_bytes, table_bytes) = (std::fs::read(&pose).unwrap(), std::fs::read(&table).unwrap());
    truncate(&pose, 0.5);
    std::fs::write(&table, b"source,target\n").unwrap();
    let (o, m) = go(&[]);
    assert!(action(&o, "augment").contains("outputs changed"), "{}", o.stdout);
    let items = &stage(&m, "augment")["items"];
    assert_eq!((items["done"].as_u64(), items["reused"].as_u64()), (Some(1), Some(2)), "{items}");
    assert_eq!((std::fs::read(&pose).unwrap(), std::fs::read(&table).unwrap()), (pose_bytes, table_bytes));

    // A garbage ledger record of one pair, and another pair's map damaged (so the stage runs):
    // both are redone, the third reused.
    let record = std::fs::read_dir(run_dir.join(".neuromorph/items/match"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.file_name().unwrap().to_string_lossy().starts_with("maps_h0_to_h2-"))
        .expect("the ledger record of h0 → h2");
    std::fs::write(&record, b"{\"item\": 12, trunc").unwrap();
    std::fs::write(&map, b"damaged").unwrap();
    let (_, m) = go(&[]);
    let items = &stage(&m, "match")["items"];
    assert_eq!((items["done"].as_u64(), items["reused"].as_u64()), (Some(2), Some(1)), "{items}");
    assert_eq!(std::fs::read(&map).unwrap(), map_bytes);

    // A truncated manifest: ignored with a warning; every stage runs, every item from the ledger.
    truncate(&run_dir.join("manifest.json"), 0.3);
    let (o, m) = go(&[]);
    assert!(o.stderr.contains("ignoring unreadable manifest"), "{}", o.stderr);
    for s in ["preprocess", "match", "refine"] {
        assert!(action(&o, s).contains("never run"), "{s}: {}", o.stdout);
        assert_eq!(stage(&m, s)["items"]["done"], 0, "{s}");
    }
    assert_eq!(std::fs::read(run_dir.join("evaluation.json")).unwrap(), evaluation);
    // A manifest of another format (valid JSON): the same.
    std::fs::write(run_dir.join("manifest.json"), b"{\"tool_version\": 7}").unwrap();
    let (o, _) = go(&[]);
    assert!(o.stderr.contains("ignoring unreadable manifest"), "{}", o.stderr);
}

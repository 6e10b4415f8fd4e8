//! The pipeline's promises, end to end on the demo pipeline (shapes generated, no downloads):
//!
//! - **Byte-identical reruns**: two runs from scratch in fresh folders give the same bytes for
//!   every output of every stage (every output hash in the two manifests, and every file of the
//!   run folders apart from the manifest, the lock owner and the hidden timing sidecars).
//! - **Chaos**: SIGKILL at ≥ 20 (of 30 planned) seeded moments spread over every stage, a rerun after each; then
//!   every output equals the uninterrupted run's byte for byte, no temporary file remains, and
//!   the manifest and the item ledgers agree with the files.
//! - **Ctrl-C** (SIGINT) during training and during augment: exit 130 after a checkpoint / the
//!   ledger is written, and the rerun continues from there (the training resumes, finished
//!   augment items are reused).
//!
//! The demo is cut short here (`common::SHORT_DEMO_SETS`: 6 epochs, the switch to one
//! intermediate time step at epoch 5, a shorter ZoomOut schedule): the same code paths in a
//! fraction of the time. The
//! uninterrupted reference run is shared with the full-disk tests of this binary.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::Value;

use crate::common;

fn command(out: &Path) -> Command {
    common::short_demo_command(out)
}

/// Runs the demo to completion in `out`; returns stderr.
fn run_to_end(out: &Path) -> String {
    let o = command(out).output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(
        o.status.success(),
        "run in {} failed ({:?}):\n{}\n{stderr}",
        out.display(),
        o.status,
        String::from_utf8_lossy(&o.stdout)
    );
    stderr
}

/// The uninterrupted reference run, shared by the tests of this binary.
fn reference() -> &'static Path {
    common::short_demo_reference()
}

fn manifest(out: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap()
}

fn stages(m: &Value) -> &Vec<Value> {
    m["stages"].as_array().unwrap()
}

/// Stage name → its recorded outputs (path → blake3).
fn output_hashes(m: &Value) -> BTreeMap<String, BTreeMap<String, String>> {
    stages(m)
        .iter()
        .map(|s| {
            let files = s["outputs"]
                .as_array()
                .unwrap()
                .iter()
                .map(|f| (f["path"].as_str().unwrap().to_string(), f["blake3"].as_str().unwrap().to_string()))
                .collect();
            (s["name"].as_str().unwrap().to_string(), files)
        })
        .collect()
}

/// Files whose content legitimately differs between identical runs: the manifest (wall times),
/// the lock's owner (pid, start time) and the timing sidecars (hidden, never hashed).
fn varies_by_design(rel: &str) -> bool {
    let name = rel.rsplit('/').next().unwrap_or(rel);
    rel == "manifest.json"
        || rel.starts_with(".neuromorph/") && name.ends_with(".owner")
        || name.ends_with(".timing.json")
        || name.ends_with(".timing.csv")
}

/// Every file of a run folder (hidden ones included) → blake3, or `None` for files whose content
/// varies by design (their presence still counts). Item ledger records count by what they
/// record (item, key, output hashes): their `data` holds the item's wall time.
fn tree(out: &Path) -> BTreeMap<String, Option<String>> {
    let mut m = BTreeMap::new();
    for e in walkdir::WalkDir::new(out).sort_by_file_name() {
        let e = e.unwrap();
        if !e.file_type().is_file() {
            continue;
        }
        let rel = e.path().strip_prefix(out).unwrap().to_string_lossy().replace('\\', "/");
        let mut bytes = std::fs::read(e.path()).unwrap();
        if rel.starts_with(".neuromorph/items/") {
            let mut v: Value = serde_json::from_slice(&bytes).unwrap();
            v.as_object_mut().unwrap().remove("data");
            bytes = serde_json::to_vec(&v).unwrap();
        }
        let h = (!varies_by_design(&rel)).then(|| blake3::hash(&bytes).to_hex().to_string());
        m.insert(rel, h);
    }
    m
}

/// Asserts `out` holds exactly the reference's files with the reference's bytes, and that its
/// manifest records the same outputs.
fn assert_same_as_reference(out: &Path) {
    let reference = reference();
    let (a, b) = (output_hashes(&manifest(reference)), output_hashes(&manifest(out)));
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>(), "stages differ");
    let mut differ = Vec::new();
    for (stage, files) in &a {
        assert_eq!(files.len(), b[stage].len(), "stage {stage}: output counts differ");
        for (path, h) in files {
            if b[stage].get(path) != Some(h) {
                differ.push(format!("{stage}: {path}"));
            }
        }
    }
    assert!(
        differ.is_empty(),
        "{} outputs differ from the reference run: {:?}",
        differ.len(),
        &differ[..differ.len().min(20)]
    );
    let (ta, tb) = (tree(reference), tree(out));
    let only_ref: Vec<_> = ta.keys().filter(|k| !tb.contains_key(*k)).collect();
    let only_out: Vec<_> = tb.keys().filter(|k| !ta.contains_key(*k)).collect();
    assert!(
        only_ref.is_empty() && only_out.is_empty(),
        "files only in the reference: {only_ref:?}; only here: {only_out:?}"
    );
    let changed: Vec<_> = ta.iter().filter(|(k, h)| tb[*k] != **h).map(|(k, _)| k).collect();
    assert!(changed.is_empty(), "files that differ from the reference run: {changed:?}");
}

/// The manifest and the item ledgers agree with the files: every stage complete, every recorded
/// output (stage and item) on disk with its recorded size and hash, no failure records.
fn assert_consistent(out: &Path) {
    let m = manifest(out);
    for s in stages(&m) {
        assert_eq!(s["status"], "complete", "stage {}: {}", s["name"], s["status"]);
        for f in s["outputs"].as_array().unwrap() {
            let p = out.join(f["path"].as_str().unwrap());
            let bytes = std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            assert_eq!(bytes.len() as u64, f["size"].as_u64().unwrap(), "{}", p.display());
            assert_eq!(blake3::hash(&bytes).to_hex().to_string(), f["blake3"].as_str().unwrap(), "{}", p.display());
        }
    }
    let items = out.join(".neuromorph/items");
    let mut records = 0;
    for e in walkdir::WalkDir::new(&items).into_iter().flatten().filter(|e| e.file_type().is_file()) {
        let name = e.file_name().to_string_lossy().into_owned();
        assert!(!name.ends_with(".failed.json"), "a failure record remains: {}", e.path().display());
        let rec: Value = serde_json::from_slice(&std::fs::read(e.path()).unwrap()).unwrap();
        for f in rec["outputs"].as_array().unwrap() {
            let p = out.join(f["path"].as_str().unwrap());
            let bytes =
                std::fs::read(&p).unwrap_or_else(|err| panic!("ledger {}: {}: {err}", e.path().display(), p.display()));
            assert_eq!(blake3::hash(&bytes).to_hex().to_string(), f["blake3"].as_str().unwrap(), "{}", p.display());
        }
        records += 1;
    }
    assert!(records > 0, "no item ledger records under {}", items.display());
}

fn no_temp_files(out: &Path) -> Vec<PathBuf> {
    walkdir::WalkDir::new(out)
        .into_iter()
        .flatten()
        .filter(|e| {
            e.file_type().is_file() && neuromorph::atomic::is_atomic_temp_name(&e.file_name().to_string_lossy())
        })
        .map(|e| e.path().to_path_buf())
        .collect()
}

/// The stage the manifest shows running, if any.
fn running_stage(out: &Path) -> Option<String> {
    let bytes = std::fs::read(out.join("manifest.json")).ok()?;
    let m: Value = serde_json::from_slice(&bytes).ok()?;
    stages(&m).iter().find(|s| s["status"] == "running").map(|s| s["name"].as_str().unwrap().to_string())
}

/// The manifest's inode and modification time: every atomic rewrite makes a new file, so a
/// changed stamp means the process started after the last look has written it (a killed run's
/// manifest still says `running` for the stage it was in). The time matters because a freed
/// inode is soon reused.
fn manifest_stamp(out: &Path) -> Option<(u64, std::time::SystemTime)> {
    use std::os::unix::fs::MetadataExt;
    std::fs::metadata(out.join("manifest.json")).ok().map(|m| (m.ino(), m.modified().unwrap()))
}

fn signal(child: &Child, sig: i32) {
    // SAFETY: kill(2) on our own child's pid; it has not been waited for, so the pid is its own.
    let r = unsafe { libc::kill(child.id() as libc::pid_t, sig) };
    assert_eq!(r, 0, "kill({}, {sig})", child.id());
}

fn spawn(out: &Path) -> Child {
    command(out).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap()
}

/// Polls a run started after the manifest had the stamp `stale` until `want(stage)` holds for the
/// stage it shows running; `None` when the run ended first.
fn wait_for_stage(
    child: &mut Child,
    out: &Path,
    stale: Option<(u64, std::time::SystemTime)>,
    want: &dyn Fn(&str) -> bool,
) -> Option<String> {
    let t = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() || t.elapsed() > Duration::from_secs(600) {
            return None;
        }
        if manifest_stamp(out) != stale {
            if let Some(s) = running_stage(out).filter(|s| want(s)) {
                return Some(s);
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// Starts the demo in `out` and waits until the manifest shows `stage` running.
fn start_until(out: &Path, stage: &str) -> (Child, bool) {
    let stale = manifest_stamp(out);
    let mut child = spawn(out);
    let seen = wait_for_stage(&mut child, out, stale, &|s| s == stage).is_some();
    (child, seen)
}

fn stderr_of(child: Child) -> (std::process::ExitStatus, String) {
    let o = child.wait_with_output().unwrap();
    (o.status, String::from_utf8_lossy(&o.stderr).into_owned())
}

#[test]
fn two_fresh_runs_give_identical_outputs() {
    let d = tempfile::tempdir().unwrap();
    run_to_end(d.path());
    assert_same_as_reference(d.path());
    // A third invocation finds everything up to date, and changes nothing.
    let before = tree(d.path());
    let o = command(d.path()).output().unwrap();
    assert!(o.status.success());
    let stdout = String::from_utf8_lossy(&o.stdout);
    let ran: Vec<&str> = stdout.lines().filter(|l| l.contains(" ran (")).collect();
    assert!(ran.is_empty(), "stages ran again: {ran:?}");
    assert_eq!(before, tree(d.path()));
}

#[test]
fn sigkill_anywhere_then_rerun_equals_an_uninterrupted_run() {
    let reference = reference();
    let ref_manifest = manifest(reference);
    // Kills per stage: more where a stage is long and resumes part-way (training from its last
    // checkpoint, per-item stages from their ledgers).
    let plan: Vec<(String, f64, usize)> = stages(&ref_manifest)
        .iter()
        .map(|s| {
            let name = s["name"].as_str().unwrap().to_string();
            let wall = s["wall_s"].as_f64().unwrap();
            let kills = match s["kind"].as_str().unwrap() {
                "train" => 7,
                "augment" | "preprocess" | "refine" | "evaluate" => 3,
                "match" => 2,
                _ => 1,
            };
            (name, wall, kills)
        })
        .collect();
    let total: usize = plan.iter().map(|p| p.2).sum();
    assert!(total >= 20, "{total} kills planned");

    let d = tempfile::tempdir().unwrap();
    let out = d.path();
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let deadline = Instant::now() + Duration::from_secs(900);
    let mut budget: BTreeMap<String, usize> = plan.iter().map(|p| (p.0.clone(), p.2)).collect();
    let wall: BTreeMap<String, f64> = plan.iter().map(|p| (p.0.clone(), p.1)).collect();
    let mut kills = 0;
    let mut hits: BTreeMap<String, usize> = BTreeMap::new();
    let mut taken: BTreeMap<String, i32> = BTreeMap::new();
    loop {
        assert!(Instant::now() < deadline, "chaos test over its time budget after {kills} kills");
        let stale = manifest_stamp(out);
        let mut child = spawn(out);
        // The first stage this run shows running that still has kills to take.
        let Some(stage) = wait_for_stage(&mut child, out, stale, &|s| budget.get(s).is_some_and(|&b| b > 0)) else {
            let (status, err) = stderr_of(child);
            assert!(status.success(), "run failed between kills: {status:?}\n{err}");
            break;
        };
        *budget.get_mut(&stage).unwrap() -= 1;
        // A moment inside the stage: within the first 30 % of the time the reference run spent
        // in it (which ran beside the other tests' runs, so slower), shrunk by 0.7 with every kill the
        // stage took already (a resumed stage has less left to do, caches fill). Stages of a few
        // milliseconds are killed as soon as they show.
        let w = wall[&stage] * 0.7f64.powi(taken.get(&stage).copied().unwrap_or(0));
        *taken.entry(stage.clone()).or_default() += 1;
        if w > 0.2 {
            std::thread::sleep(Duration::from_secs_f64(rng.gen_range(0.0..0.3 * w)));
        }
        let at = running_stage(out);
        signal(&child, libc::SIGKILL);
        let (status, err) = stderr_of(child);
        assert!(!err.contains("panicked"), "{err}");
        if status.success() {
            break; // the run finished before the signal landed
        }
        kills += 1;
        *hits.entry(at.unwrap_or_else(|| "(between stages)".into())).or_default() += 1;
    }
    eprintln!("{kills} SIGKILLs; stage running at each kill: {hits:?}");
    let err = run_to_end(out);
    assert!(!err.contains("panicked"), "{err}");
    assert!(kills >= 20, "only {kills} kills landed");
    let hit_stages = hits.keys().filter(|k| plan.iter().any(|p| &p.0 == *k)).count();
    assert!(hit_stages + 2 >= plan.len(), "kills landed in only {hit_stages} of {} stages: {hits:?}", plan.len());
    let long: Vec<&String> = plan.iter().filter(|p| p.1 > 0.5).map(|p| &p.0).collect();
    for s in long {
        assert!(hits.contains_key(s), "no kill landed in stage {s}: {hits:?}");
    }
    assert_eq!(no_temp_files(out), Vec::<PathBuf>::new(), "temporary files remain");
    assert_consistent(out);
    assert_same_as_reference(out);
}

#[test]
fn ctrl_c_during_training_and_augment_saves_and_the_rerun_continues() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path();

    // Training: stop after a few steps.
    let (child, seen) = start_until(out, "train");
    assert!(seen);
    let ckpt = out.join("train/ckpt_last.safetensors");
    let t = Instant::now();
    while !ckpt.exists() && t.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(1500));
    signal(&child, libc::SIGINT);
    let (status, err) = stderr_of(child);
    assert_eq!(status.code(), Some(130), "{err}");
    assert!(err.contains("interrupted during stage `train`"), "{err}");
    let m = manifest(out);
    let train = stages(&m).iter().find(|s| s["name"] == "train").unwrap();
    assert_eq!(train["status"], "partial", "{train}");
    let step = train["summary"]["step"].as_u64().unwrap();
    assert!(step > 0, "{train}");
    assert!(ckpt.is_file());
    assert!(!stages(&m).iter().any(|s| s["name"] == "match"), "the run went on past training");

    // Augment: the rerun resumes training, then is stopped inside augment.
    let (child, seen) = start_until(out, "augment");
    assert!(seen);
    let ledger = out.join(".neuromorph/items/augment");
    let t = Instant::now();
    while std::fs::read_dir(&ledger).map_or(0, |r| r.count()) < 2 && t.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(5));
    }
    signal(&child, libc::SIGINT);
    let (status, err) = stderr_of(child);
    assert_eq!(status.code(), Some(130), "{err}");
    assert!(err.contains("resumed"), "the training did not resume: {err}");
    assert!(err.contains("interrupted during stage `augment`"), "{err}");
    let done = std::fs::read_dir(&ledger).unwrap().count();
    assert!(done >= 2, "{done} augment items recorded");

    // The rerun reuses the finished items and completes; the result is the uninterrupted one.
    let err = run_to_end(out);
    let m = manifest(out);
    let augment = stages(&m).iter().find(|s| s["name"] == "augment").unwrap();
    let reused = augment["items"]["reused"].as_u64().unwrap();
    assert!(reused >= 2, "augment reused {reused} items: {augment}\n{err}");
    assert_eq!(no_temp_files(out), Vec::<PathBuf>::new());
    assert_consistent(out);
    assert_same_as_reference(out);
}

//! The augment stage sharded on a real Slurm cluster (single node, `scripts/slurm-local.sh`) gives
//! the same bytes as one unsharded run. Run folder B gets generate → preprocess → train, A is a
//! copy of B; A runs `--only augment` in one process, B runs it as a 3-task job array plus the
//! dependent merge job (`deploy/slurm/submit.sh`). Every file under `augment/` must be equal.
//!
//! Needs root and Slurm installed (`slurmctld` on PATH): it skips otherwise, and fails under
//! CI=true, where `.ci/run` installs Slurm. The cluster is stopped at the end, also on panic,
//! unless it was already up before the test.

use crate::common;

use std::collections::BTreeMap;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Instant;

const SHARDS: usize = 3;
/// One thread everywhere: the stage's bytes depend on the rayon thread count.
const THREADS: &str = "1";

fn pipeline(out: &Path) -> String {
    format!(
        r#"
[pipeline]
name = "augment-slurm-test"
seed = 5
out = "{out}"

[[stage]]
kind = "generate"
figure = "humanoid"
count = 4
format = "off"
out = "shapes"

[[stage]]
kind = "preprocess"
input = "shapes"
out = "preprocessed"
target_vertices = 300
remeshings = {{ count = 2, r_min = 100 }}
geodesic = "fast_marching"

[[stage]]
kind = "train"
preset = "demo"
data = "preprocessed"
range = [0, 3]
val_data = "preprocessed"
val_range = [3, 4]
out = "train"

[[stage]]
kind = "augment"
checkpoint = "train/ckpt_last.safetensors"
shapes_dir = "shapes"
pairs = "unordered"
times = [0.25, 0.5, 0.75]
correspondence = "model"
interpolation = "model"
formats = ["ply"]
igr = {{ points = 2000 }}
out = "augment"
"#,
        out = out.display()
    )
}

fn sh(cmd: &str) -> bool {
    Command::new("sh").args(["-c", cmd]).status().is_ok_and(|s| s.success())
}

fn text(o: &Output) -> String {
    format!("stdout:\n{}\nstderr:\n{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

/// The local cluster: started by `new`, stopped on drop (panics included) if this test started it.
struct Cluster {
    script: PathBuf,
    stop: bool,
}

impl Cluster {
    fn start() -> Result<Cluster, String> {
        let script = common::repo_root().join("scripts/slurm-local.sh");
        let was_up = Command::new(&script).arg("status").output().is_ok_and(|o| o.status.success());
        // The guard exists before `start` so that a half-started cluster is stopped too.
        let cluster = Cluster { script, stop: !was_up };
        let o = Command::new(&cluster.script).arg("start").output().map_err(|e| e.to_string())?;
        if !o.status.success() {
            return Err(format!("scripts/slurm-local.sh start failed:\n{}", text(&o)));
        }
        Ok(cluster)
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        if self.stop {
            let _ = Command::new(&self.script).arg("stop").status();
        }
    }
}

fn neuromorph_run(pipeline: &Path, out: &Path, stage: &str) {
    let t = Instant::now();
    let o = Command::new(env!("CARGO_BIN_EXE_neuromorph"))
        .args(["-q", "run"])
        .arg(pipeline)
        .arg("--out")
        .arg(out)
        .args(["--only", stage])
        .env("RAYON_NUM_THREADS", THREADS)
        .output()
        .unwrap();
    assert!(o.status.success(), "--only {stage} in {}:\n{}", out.display(), text(&o));
    println!("--only {stage} in {}: {:.1} s", out.file_name().unwrap().to_string_lossy(), t.elapsed().as_secs_f64());
}

/// Relative path → bytes of every regular file under `dir`.
fn files(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    walkdir::WalkDir::new(dir)
        .into_iter()
        .map(|e| e.unwrap())
        .filter(|e| e.file_type().is_file())
        .map(|e| (e.path().strip_prefix(dir).unwrap().to_path_buf(), std::fs::read(e.path()).unwrap()))
        .collect()
}

/// `path: line N: <a> | <b>`, the first differing line of two files (or just their sizes).
fn first_difference(path: &Path, a: &[u8], b: &[u8]) -> String {
    let (ta, tb) = (String::from_utf8_lossy(a), String::from_utf8_lossy(b));
    match ta.lines().zip(tb.lines()).enumerate().find(|(_, (x, y))| x != y) {
        Some((i, (x, y))) => format!("{}: line {}: unsharded `{x}` | sharded `{y}`", path.display(), i + 1),
        None => format!("{}: {} vs {} bytes", path.display(), a.len(), b.len()),
    }
}

/// Everything the jobs wrote to their logs, for failure messages.
fn slurm_logs(run: &Path) -> String {
    files(&run.join("slurm-logs"))
        .into_iter()
        .map(|(p, b)| format!("--- {}\n{}", p.display(), String::from_utf8_lossy(&b)))
        .collect()
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn sharded_augment_on_slurm_equals_the_unsharded_run() {
    let root = Command::new("id").arg("-u").output().is_ok_and(|o| o.stdout.trim_ascii() == b"0");
    if !root {
        return common::skip("augment on Slurm: needs root (the local cluster's daemons and jobs run as root)");
    }
    if !sh("PATH=$PATH:/usr/sbin:/sbin; for c in slurmctld slurmd munged sbatch; do command -v $c >/dev/null || exit 1; done") {
        return common::skip("augment on Slurm: slurm-wlm and munge are not installed (apt-get install slurm-wlm munge)");
    }
    let _cluster = match Cluster::start() {
        Ok(c) => c,
        Err(e) => return common::skip(&e),
    };

    // Under /tmp and world-readable: the jobs run on this host, outside the test's process.
    let dir = tempfile::Builder::new().prefix("neuromorph-slurm-").tempdir_in("/tmp").unwrap();
    std::fs::set_permissions(dir.path(), std::fs::Permissions::from_mode(0o755)).unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let file = dir.path().join("augment.toml");
    std::fs::write(&file, pipeline(&b)).unwrap();

    for stage in ["generate", "preprocess", "train"] {
        neuromorph_run(&file, &b, stage);
    }
    assert!(sh(&format!("cp -a '{}' '{}'", b.display(), a.display())), "copy of the run folder");
    neuromorph_run(&file, &a, "augment");

    let t = Instant::now();
    let submit = common::repo_root().join("deploy/slurm/submit.sh");
    // `timeout`: a stuck cluster fails the test instead of hanging it.
    let o = Command::new("timeout")
        .arg("1200")
        .arg(&submit)
        .arg(&file)
        .arg(&b)
        .arg(SHARDS.to_string())
        .arg("--wait")
        .env("NEUROMORPH_BIN", env!("CARGO_BIN_EXE_neuromorph"))
        .env("RAYON_NUM_THREADS", THREADS)
        .env_remove("STAGE")
        .output()
        .unwrap();
    println!("submit.sh ({SHARDS} shards, --wait): {:.1} s\n{}", t.elapsed().as_secs_f64(), text(&o));
    assert!(o.status.success(), "submit.sh exit {:?}\n{}\n{}", o.status.code(), text(&o), slurm_logs(&b));

    for k in 0..SHARDS {
        let m = b.join(format!("manifest.shard-{k}-of-{SHARDS}.json"));
        assert!(m.is_file(), "missing {}\n{}", m.display(), slurm_logs(&b));
    }
    let (fa, fb) = (files(&a.join("augment")), files(&b.join("augment")));
    assert!(!fa.is_empty(), "the reference run wrote nothing under augment/");
    assert_eq!(fa.keys().collect::<Vec<_>>(), fb.keys().collect::<Vec<_>>(), "different file sets");
    let differ: Vec<String> =
        fa.iter().filter(|(p, bytes)| fb[*p] != **bytes).map(|(p, bytes)| first_difference(p, bytes, &fb[p])).collect();
    assert!(differ.is_empty(), "{} of {} files differ:\n{}", differ.len(), fa.len(), differ.join("\n"));
    let bytes: usize = fa.values().map(Vec::len).sum();
    println!(
        "augment/: {} files, {bytes} bytes, identical in the unsharded and the {SHARDS}-shard Slurm run",
        fa.len()
    );
}

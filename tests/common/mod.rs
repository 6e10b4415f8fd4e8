//! Helpers shared by integration tests: where `../shared` and the oracle python are, and how a
//! test that lacks them skips (or fails under `CI=true`).
#![allow(dead_code)]

use std::collections::HashMap;
use std::path::PathBuf;

use neuromorph::math::Vec3;
use neuromorph::mesh::Mesh;

/// Repository root.
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// True when running under CI, where every external reference must be present.
pub fn in_ci() -> bool {
    std::env::var("CI").map(|v| v == "true" || v == "1").unwrap_or(false)
}

/// Skips the calling test with a reason (prints `skipped: <reason>`), or fails it under CI.
pub fn skip(reason: &str) {
    if in_ci() {
        panic!("required under CI=true but missing: {reason}");
    }
    eprintln!("skipped: {reason}");
}

/// The shared folder (`$NEUROMORPH_SHARED`, else `../shared` beside the repository).
pub fn shared_dir() -> Option<PathBuf> {
    let p = std::env::var_os("NEUROMORPH_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_root().join("..").join("shared"));
    p.join("README.md").is_file().then_some(p)
}

/// The oracle python (`$NEUROMORPH_ORACLE_PYTHON`, else `.venv-oracle/bin/python` in the repo).
pub fn oracle_python() -> Option<PathBuf> {
    let p = std::env::var_os("NEUROMORPH_ORACLE_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_root().join(".venv-oracle").join("bin").join("python"));
    p.is_file().then_some(p)
}

/// The regular icosahedron with vertices (±1, ±φ, 0) and cyclic permutations (not normalised),
/// faces outward.
pub fn icosahedron() -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let v = vec![
        [-1., t, 0.],
        [1., t, 0.],
        [-1., -t, 0.],
        [1., -t, 0.],
        [0., -1., t],
        [0., 1., t],
        [0., -1., -t],
        [0., 1., -t],
        [t, 0., -1.],
        [t, 0., 1.],
        [-t, 0., -1.],
        [-t, 0., 1.],
    ];
    let f = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    (v, f)
}

/// Icosphere of radius 1 after `levels` midpoint subdivisions (10·4^levels + 2 vertices).
pub fn icosphere(levels: usize) -> Mesh {
    let (v0, mut f) = icosahedron();
    let mut v: Vec<Vec3> = v0.iter().map(|p| Vec3::new(p[0], p[1], p[2]).normalize()).collect();
    for _ in 0..levels {
        let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
        let mut nf = Vec::with_capacity(f.len() * 4);
        for t in &f {
            let mut m = [0u32; 3];
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                m[k] = *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                    v.push(((v[a as usize] + v[b as usize]) * 0.5).normalize());
                    (v.len() - 1) as u32
                });
            }
            nf.push([t[0], m[0], m[2]]);
            nf.push([t[1], m[1], m[0]]);
            nf.push([t[2], m[2], m[1]]);
            nf.push([m[0], m[1], m[2]]);
        }
        f = nf;
    }
    Mesh::new(v, f).unwrap()
}

/// One run of the demo pipeline as shipped (`pipelines/demo.toml`), made once per test binary and
/// shared by the tests that check it (it is the slowest thing they do): a first run in a fresh
/// folder, then a second run straight after, which must find every stage cached. Tests may read
/// the folder; one that changes it must leave what the others read intact.
pub struct DemoRun {
    /// The run folder.
    pub dir: PathBuf,
    /// The first run's exit code, stdout and stderr.
    pub code: i32,
    pub stdout: String,
    pub stderr: String,
    /// The second run's exit code and stdout.
    pub rerun_code: i32,
    pub rerun_stdout: String,
}

/// The shared [`DemoRun`] (run on first use).
pub fn demo_run() -> &'static DemoRun {
    static RUN: std::sync::OnceLock<(tempfile::TempDir, DemoRun)> = std::sync::OnceLock::new();
    &RUN.get_or_init(|| {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("demo");
        let run = || {
            let o = std::process::Command::new(env!("CARGO_BIN_EXE_neuromorph"))
                .arg("run")
                .arg(repo_root().join("pipelines/demo.toml"))
                .arg("--out")
                .arg(&dir)
                .stdin(std::process::Stdio::null())
                .output()
                .unwrap();
            (o.status.code().unwrap_or(-1), String::from_utf8(o.stdout).unwrap(), String::from_utf8(o.stderr).unwrap())
        };
        let (code, stdout, stderr) = run();
        let (rerun_code, rerun_stdout, _) = run();
        (tmp, DemoRun { dir: dir.clone(), code, stdout, stderr, rerun_code, rerun_stdout })
    })
    .1
}

/// `--set` overrides that cut the demo to a short run for the tests that run it many times (kills,
/// full disks): training cut to 6 epochs with the T = 1 switch at epoch 5 (the same code paths as
/// the full demo), ZoomOut to k 20 → 40 in steps of 10 (its two stages were 12 of the 22 s of a
/// short run at k 20 → 100 step 5) and smaller IGR clouds. Every stage still runs; the run folder
/// is a few MB.
pub const SHORT_DEMO_SETS: &[&str] = &[
    "train.epochs=6",
    "train.schedule=[{ from_epoch = 0, num_timesteps = 0, lambda_geo = 50.0 }, { from_epoch = 5, num_timesteps = 1, lambda_geo = 50.0 }]",
    "refine.zoomout={ k_final = 40, step = 10 }",
    "refine_nn.zoomout={ k_final = 40, step = 10 }",
    "augment.igr={ points = 4000 }",
];

/// `neuromorph run pipelines/demo.toml --out OUT` with [`SHORT_DEMO_SETS`], info logs on stderr
/// and no stdin.
pub fn short_demo_command(out: &std::path::Path) -> std::process::Command {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_neuromorph"));
    c.arg("run").arg(repo_root().join("pipelines/demo.toml")).arg("--out").arg(out);
    for s in SHORT_DEMO_SETS {
        c.arg("--set").arg(s);
    }
    c.env("RUST_LOG", "info").stdin(std::process::Stdio::null());
    c
}

/// An uninterrupted short demo run ([`short_demo_command`]), made once per test binary: the
/// reference the kill, Ctrl-C and full-disk tests compare their outputs with. Read only.
pub fn short_demo_reference() -> &'static std::path::Path {
    static REF: std::sync::OnceLock<tempfile::TempDir> = std::sync::OnceLock::new();
    REF.get_or_init(|| {
        let d = tempfile::tempdir().unwrap();
        let t = std::time::Instant::now();
        let o = short_demo_command(d.path()).output().unwrap();
        assert!(
            o.status.success(),
            "reference run failed ({:?}):\n{}\n{}",
            o.status,
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
        eprintln!("reference run: {:.1} s", t.elapsed().as_secs_f64());
        d
    })
    .path()
}

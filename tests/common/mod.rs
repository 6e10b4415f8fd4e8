//! Helpers shared by integration tests: where `../shared` and the oracle python are, and how a
//! test that lacks them skips (or fails under `CI=true`).
#![allow(dead_code)]

use std::path::PathBuf;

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

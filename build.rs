//! Embeds what identifies the code of this binary:
//! - `NEUROMORPH_SOURCE_HASH`: blake3 over every file that decides what the binary computes (the
//!   crate's sources under `src/`, `build.rs`, `Cargo.toml`, `Cargo.lock`, `.cargo/config.toml`;
//!   each as its `/`-separated path, a 0 byte, its length as u64 LE, its bytes, in path order).
//! - `NEUROMORPH_CODE_ID`: blake3 over that hash, the compiler's version, the target and its CPU
//!   features and the enabled cargo features. The pipeline's cache keys include it, so
//!   a rebuilt binary whose behaviour may differ never reuses an older binary's outputs; it does
//!   not need git (a source tarball gets the same identity as its checkout).
//! - `NEUROMORPH_GIT_COMMIT` / `NEUROMORPH_GIT_DIRTY`: the commit and whether tracked files had
//!   uncommitted changes, for people reading manifests and benchmark records (`unknown` outside a
//!   checkout). They are not part of the cache key: the content hash already is exact.

use std::path::{Path, PathBuf};
use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status.success().then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

/// Files under `dir`, recursively, as paths relative to the crate root.
fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for e in entries.flatten() {
        let p = e.path();
        match e.file_type() {
            Ok(t) if t.is_dir() => walk(&p, out),
            Ok(t) if t.is_file() => out.push(p),
            _ => {}
        }
    }
}

/// The files the code identity covers, sorted by their `/`-separated paths (the same list
/// `tests/pipeline/code_identity.rs` hashes).
fn identity_files() -> Vec<(String, PathBuf)> {
    let mut files = Vec::new();
    walk(Path::new("src"), &mut files);
    for f in ["build.rs", "Cargo.toml", "Cargo.lock", ".cargo/config.toml"] {
        if Path::new(f).is_file() {
            files.push(PathBuf::from(f));
        }
    }
    let mut named: Vec<(String, PathBuf)> =
        files.into_iter().map(|f| (f.to_string_lossy().replace('\\', "/"), f)).collect();
    named.sort();
    named
}

fn main() {
    let mut h = blake3::Hasher::new();
    for (name, f) in identity_files() {
        let bytes = std::fs::read(&f).unwrap_or_else(|e| panic!("reading {}: {e}", f.display()));
        h.update(name.as_bytes());
        h.update(&[0]);
        h.update(&(bytes.len() as u64).to_le_bytes());
        h.update(&bytes);
    }
    let source = h.finalize().to_hex().to_string();
    let mut h = blake3::Hasher::new();
    h.update(source.as_bytes());
    // The compiler and the CPU features it targets (`target-cpu=native` differs between hosts)
    // change the floating-point code, and with it the outputs.
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    let rustc_version = Command::new(&rustc)
        .arg("--version")
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default();
    let target = std::env::var("TARGET").unwrap_or_default();
    let features = std::env::var("CARGO_CFG_TARGET_FEATURE").unwrap_or_default();
    let cargo_features: Vec<String> = {
        let mut v: Vec<String> = std::env::vars().map(|(k, _)| k).filter(|k| k.starts_with("CARGO_FEATURE_")).collect();
        v.sort();
        v
    };
    for part in [rustc_version.as_str(), target.as_str(), features.as_str(), &cargo_features.join(",")] {
        h.update(b"\n");
        h.update(part.as_bytes());
    }
    println!("cargo:rustc-env=NEUROMORPH_SOURCE_HASH={source}");
    println!("cargo:rustc-env=NEUROMORPH_CODE_ID={}", h.finalize().to_hex());

    let commit = git(&["rev-parse", "HEAD"]).unwrap_or_else(|| "unknown".into());
    let dirty = match git(&["status", "--porcelain", "--untracked-files=no"]) {
        Some(s) => (!s.is_empty()).to_string(),
        None => "unknown".into(),
    };
    println!("cargo:rustc-env=NEUROMORPH_GIT_COMMIT={commit}");
    println!("cargo:rustc-env=NEUROMORPH_GIT_DIRTY={dirty}");
    // A new commit moves HEAD (or the branch ref it names); staging changes the index; an edit
    // changes the sources (cargo scans a listed folder recursively). Listing them replaces
    // cargo's default of re-running on any file of the package.
    if let Some(git_dir) = git(&["rev-parse", "--git-dir"]) {
        let git_dir = Path::new(&git_dir);
        for f in ["HEAD", "index"] {
            println!("cargo:rerun-if-changed={}", git_dir.join(f).display());
        }
        if let Some(r) = git(&["symbolic-ref", "-q", "HEAD"]) {
            if let Some(common) = git(&["rev-parse", "--git-common-dir"]) {
                println!("cargo:rerun-if-changed={}", Path::new(&common).join(r).display());
            }
        }
    }
    for p in ["build.rs", "Cargo.toml", "Cargo.lock", ".cargo/config.toml", "src"] {
        println!("cargo:rerun-if-changed={p}");
    }
    println!("cargo:rerun-if-env-changed=RUSTFLAGS");
    println!("cargo:rerun-if-env-changed=CARGO_ENCODED_RUSTFLAGS");
}

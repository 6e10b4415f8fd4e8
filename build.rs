//! Embeds the git commit the binary was built from (and whether the tree had uncommitted
//! changes) as `NEUROMORPH_GIT_COMMIT` / `NEUROMORPH_GIT_DIRTY`, for benchmark history records.
//! Outside a git checkout (a source tarball) both read `unknown`.

use std::path::Path;
use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status.success().then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    let commit = git(&["rev-parse", "HEAD"]).unwrap_or_else(|| "unknown".into());
    let dirty = match git(&["status", "--porcelain", "--untracked-files=no"]) {
        Some(s) => (!s.is_empty()).to_string(),
        None => "unknown".into(),
    };
    println!("cargo:rustc-env=NEUROMORPH_GIT_COMMIT={commit}");
    println!("cargo:rustc-env=NEUROMORPH_GIT_DIRTY={dirty}");
    // A new commit moves HEAD (or the branch ref it names); staging changes the index; an edit
    // changes the sources. Listing them replaces cargo's default of re-running on any file.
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
    for p in ["build.rs", "Cargo.toml", "Cargo.lock", "src"] {
        println!("cargo:rerun-if-changed={p}");
    }
}

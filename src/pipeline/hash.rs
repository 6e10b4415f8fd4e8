//! Content hashes (blake3) of files and folders, cache keys and per-stage seeds.

use std::io::Read;
use std::path::{Component, Path, PathBuf};

use crate::pipeline::paths::PathBase;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::pipeline::PipelineError;

/// One file with its size and content hash, as recorded in the manifest and the item ledger.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FileRecord {
    /// Path as declared in the pipeline file (outputs: relative to the run folder), `/`-separated.
    pub path: String,
    /// Size in bytes.
    pub size: u64,
    /// blake3 of the content, hex.
    pub blake3: String,
}

/// Size and blake3 hex digest of a file's content.
pub fn hash_file(path: &Path) -> Result<(u64, String), PipelineError> {
    let mut f = std::fs::File::open(path).map_err(|e| PipelineError::io(path, e))?;
    let mut h = blake3::Hasher::new();
    let mut buf = vec![0u8; 1 << 16];
    let mut size = 0u64;
    loop {
        let n = f.read(&mut buf).map_err(|e| PipelineError::io(path, e))?;
        if n == 0 {
            break;
        }
        size += n as u64;
        h.update(&buf[..n]);
    }
    Ok((size, h.finalize().to_hex().to_string()))
}

/// `/`-separated form of a relative path (stable across platforms, used in records).
pub fn slash_path(p: &Path) -> String {
    p.components().map(|c| c.as_os_str().to_string_lossy()).collect::<Vec<_>>().join("/")
}

/// Resolves a path relative to `run_dir` lexically (see [`crate::pipeline::paths::join_lexically`]).
pub fn resolve(run_dir: &Path, declared: &Path) -> PathBuf {
    crate::pipeline::paths::join_lexically(run_dir, declared)
}

/// True when `p` is relative, non-empty and stays inside its base (no `..`, no root).
pub fn is_inside_relative(p: &Path) -> bool {
    !p.as_os_str().is_empty() && p.components().all(|c| matches!(c, Component::Normal(_) | Component::CurDir))
}

/// What an entry of a folder walk (links not followed) is to the pipeline.
#[derive(Debug)]
pub enum WalkedKind {
    /// A regular file, or a symbolic link to one (read through the link).
    File,
    /// A symbolic link that leads nowhere (dangling, or a loop): reported, never silently dropped.
    BrokenLink(std::io::Error),
    /// A folder, a link to a folder (not walked: no loops), or a device, socket or pipe.
    Other,
}

/// Classifies a walk entry: links to files count as files, links to folders are not walked.
pub fn walked_kind(entry: &walkdir::DirEntry) -> WalkedKind {
    let t = entry.file_type();
    if t.is_file() {
        return WalkedKind::File;
    }
    if !t.is_symlink() {
        return WalkedKind::Other;
    }
    match std::fs::metadata(entry.path()) {
        Ok(m) if m.is_file() => WalkedKind::File,
        Ok(_) => WalkedKind::Other,
        Err(e) => WalkedKind::BrokenLink(e),
    }
}

/// Every file of a declared path (a file, or a folder walked recursively in sorted order, hidden
/// names — starting with `.` — skipped, links to files followed, links to folders and broken
/// links not), hashed; `declared` resolved by `base`, and recorded as declared. `None` when the
/// path does not exist.
pub fn collect_files(base: &PathBase, declared: &Path) -> Result<Option<Vec<FileRecord>>, PipelineError> {
    let full = base.resolve(declared);
    let meta = match std::fs::metadata(&full) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(PipelineError::io(&full, e)),
    };
    let shown = |rel: &Path| -> String {
        let p = declared.join(rel);
        if declared.is_absolute() {
            p.display().to_string()
        } else {
            slash_path(&p)
        }
    };
    let mut files: Vec<(String, PathBuf)> = Vec::new();
    if meta.is_file() {
        files.push((shown(Path::new("")).trim_end_matches('/').to_string(), full.clone()));
    } else {
        let walker = walkdir::WalkDir::new(&full)
            .sort_by_file_name()
            .into_iter()
            .filter_entry(|e| e.depth() == 0 || !e.file_name().to_string_lossy().starts_with('.'));
        for entry in walker {
            let entry = entry.map_err(|e| {
                let p = e.path().map(Path::to_path_buf).unwrap_or_else(|| full.clone());
                PipelineError::io(p, e.into())
            })?;
            if matches!(walked_kind(&entry), WalkedKind::File) {
                let rel = entry.path().strip_prefix(&full).unwrap_or(entry.path());
                files.push((shown(rel), entry.path().to_path_buf()));
            }
        }
    }
    let walked = !meta.is_file();
    let records = files
        .into_par_iter()
        .map(|(shown, p)| match hash_file(&p) {
            Ok((size, blake3)) => Ok(FileRecord { path: shown, size, blake3 }),
            // A file of a folder that cannot be read (permissions) is recorded as such: the stage
            // reading it fails it as an item, the run does not stop here.
            Err(PipelineError::Io { source, .. }) if walked => {
                Ok(FileRecord { path: shown, size: 0, blake3: format!("unreadable: {source}") })
            }
            Err(e) => Err(e),
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Some(records))
}

/// blake3 hex digest of a JSON value (serde_json writes object keys in a fixed order).
pub fn hash_json(value: &serde_json::Value) -> String {
    blake3::hash(value.to_string().as_bytes()).to_hex().to_string()
}

/// The seed of stage `stage` in a pipeline seeded with `pipeline_seed`: independent streams per
/// stage, all fixed by the one pipeline seed.
pub fn derive_seed(pipeline_seed: u64, stage: &str) -> u64 {
    crate::seed::hashed_seed(b"neuromorph stage seed\0", pipeline_seed, &[stage.as_bytes()])
}

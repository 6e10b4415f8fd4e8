//! Scanning a folder of meshes: every matching file is read and measured on its own (in
//! parallel, failures and panics isolated), rows come out in sorted path order.

pub mod stats;
pub mod write;

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::Serialize;

pub use stats::MeshStats;
pub use write::{write_report, write_table, ReportFormat};

/// Errors that stop a scan before any file is read.
#[derive(Debug, thiserror::Error)]
pub enum ScanError {
    /// The folder to scan does not exist.
    #[error("{}: no such file or folder", path.display())]
    MissingRoot {
        /// The folder.
        path: PathBuf,
    },
    /// A `--pattern` is not a valid glob.
    #[error("invalid pattern {pattern:?}")]
    Pattern {
        /// The glob.
        pattern: String,
        /// Why.
        #[source]
        source: globset::Error,
    },
    /// The report could not be written.
    #[error("cannot write {}", path.display())]
    Write {
        /// The report file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The report name has no known extension.
    #[error("{}: report format must be .csv or .json", path.display())]
    ReportFormat {
        /// The report file.
        path: PathBuf,
    },
}

/// Which files to scan.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, serde::Deserialize)]
pub struct ScanOptions {
    /// Globs matched against the path relative to the scanned folder (`/`-separated); a file is
    /// scanned when any matches. Empty: the mesh files ([`crate::mesh::io::MeshFormat`]).
    pub patterns: Vec<String>,
}

/// One scanned file.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanRow {
    /// Path relative to the scanned folder, `/`-separated.
    pub path: String,
    /// Lower-case extension (`off`, `ply`, …; empty when none).
    pub format: String,
    /// Statistics, or the one-line reason the file could not be read.
    pub result: Result<MeshStats, String>,
}

/// All rows of a scan, sorted by path.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanReport {
    /// The scanned folder as given.
    pub root: PathBuf,
    /// One row per matching file.
    pub rows: Vec<ScanRow>,
}

impl ScanReport {
    /// Files read successfully.
    pub fn n_ok(&self) -> usize {
        self.rows.iter().filter(|r| r.result.is_ok()).count()
    }
    /// Failed files with their causes.
    pub fn failures(&self) -> impl Iterator<Item = (&str, &str)> {
        self.rows.iter().filter_map(|r| r.result.as_ref().err().map(|e| (r.path.as_str(), e.as_str())))
    }
}

/// Scans `root` (a folder, walked recursively, or a single file). Links to files are read
/// through; links to folders are not walked; a broken link is a failed row.
pub fn scan(root: &Path, opts: &ScanOptions) -> Result<ScanReport, ScanError> {
    if !root.exists() {
        if let (Ok(_), Err(e)) = (root.symlink_metadata(), std::fs::metadata(root)) {
            // A broken link given by name: its row, like in a folder.
            let result = Err(format!("broken symbolic link: {e}"));
            let path = relative(root, root, true);
            return Ok(ScanReport {
                root: root.to_path_buf(),
                rows: vec![ScanRow { format: extension(root), path, result }],
            });
        }
        return Err(ScanError::MissingRoot { path: root.to_path_buf() });
    }
    let matcher = if opts.patterns.is_empty() {
        None
    } else {
        let mut b = globset::GlobSetBuilder::new();
        for p in &opts.patterns {
            b.add(globset::Glob::new(p).map_err(|source| ScanError::Pattern { pattern: p.clone(), source })?);
        }
        Some(b.build().map_err(|source| ScanError::Pattern { pattern: opts.patterns.join(" "), source })?)
    };
    let root_is_file = root.is_file();
    let mut files: Vec<(String, PathBuf)> = Vec::new();
    let mut walk_errors: Vec<ScanRow> = Vec::new();
    for entry in walkdir::WalkDir::new(root).sort_by_file_name() {
        let entry = match entry {
            Ok(e) => e,
            Err(e) => {
                let rel = e.path().map(|p| relative(root, p, root_is_file)).unwrap_or_default();
                walk_errors.push(ScanRow { format: extension(Path::new(&rel)), path: rel, result: Err(e.to_string()) });
                continue;
            }
        };
        let kind = crate::pipeline::hash::walked_kind(&entry);
        if matches!(kind, crate::pipeline::hash::WalkedKind::Other) {
            continue;
        }
        let rel = relative(root, entry.path(), root_is_file);
        let wanted = match &matcher {
            Some(m) => m.is_match(&rel),
            None => crate::mesh::io::MeshFormat::from_path(entry.path()).is_some(),
        };
        match kind {
            _ if !wanted => {}
            crate::pipeline::hash::WalkedKind::BrokenLink(e) => {
                let result = Err(format!("broken symbolic link: {e}"));
                walk_errors.push(ScanRow { format: extension(entry.path()), path: rel, result });
            }
            _ => files.push((rel, entry.path().to_path_buf())),
        }
    }
    let mut rows: Vec<ScanRow> = files
        .par_iter()
        .map(|(rel, full)| ScanRow { path: rel.clone(), format: extension(full), result: scan_file(full) })
        .collect();
    rows.extend(walk_errors);
    rows.sort_by(|a, b| a.path.cmp(&b.path));
    Ok(ScanReport { root: root.to_path_buf(), rows })
}

/// Reads and measures one file; never panics (a panic in a reader becomes the row's error).
pub fn scan_file(path: &Path) -> Result<MeshStats, String> {
    let run = || crate::mesh::io::read_mesh(path).map(|m| MeshStats::of(&m));
    match catch_unwind(AssertUnwindSafe(run)) {
        Ok(Ok(stats)) => Ok(stats),
        Ok(Err(e)) => Err(strip_path(&e.to_string(), path)),
        Err(panic) => {
            let msg = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            Err(format!("reader panicked: {msg}"))
        }
    }
}

/// A path for a line of text output: control characters (a newline in a file name) escaped, so
/// each file stays on one line.
pub fn shown_path(path: &str) -> std::borrow::Cow<'_, str> {
    if path.chars().any(char::is_control) {
        path.chars().map(|c| if c.is_control() { c.escape_default().to_string() } else { c.to_string() }).collect()
    } else {
        path.into()
    }
}

/// The row already names the file: drop a leading `<path>: ` from the message, keep it one line.
fn strip_path(msg: &str, path: &Path) -> String {
    let prefix = format!("{}: ", path.display());
    msg.strip_prefix(&prefix).unwrap_or(msg).replace(['\n', '\r'], " ")
}

fn relative(root: &Path, p: &Path, root_is_file: bool) -> String {
    if root_is_file {
        return p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    }
    crate::pipeline::hash::slash_path(p.strip_prefix(root).unwrap_or(p))
}

fn extension(p: &Path) -> String {
    p.extension().map(|e| e.to_string_lossy().to_ascii_lowercase()).unwrap_or_default()
}

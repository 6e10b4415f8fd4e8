//! Atomic file output: write to a temporary file in the destination folder, flush, then rename,
//! so an interrupted run never leaves a half-written output behind; and the test that tells a full
//! or read-only file system (the machine's failure: batch code stops) from an item's own failure.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

/// Writes `path` atomically with the bytes produced by `fill`.
pub fn write_atomic_with<F>(path: &Path, fill: F) -> std::io::Result<()>
where
    F: FnOnce(&mut BufWriter<&mut File>) -> std::io::Result<()>,
{
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    std::fs::create_dir_all(dir)?;
    let mut tmp = tempfile::Builder::new()
        .prefix(&format!(".{}.", path.file_name().and_then(|n| n.to_str()).unwrap_or("out")))
        .suffix(".tmp")
        .tempfile_in(dir)?;
    {
        let mut w = BufWriter::new(tmp.as_file_mut());
        fill(&mut w)?;
        w.flush()?;
    }
    // tempfile creates 0600 files; outputs are ordinary files others read (reports, meshes).
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        tmp.as_file().set_permissions(std::fs::Permissions::from_mode(0o644))?;
    }
    tmp.as_file().sync_all()?;
    tmp.persist(path).map_err(|e| e.error)?;
    Ok(())
}

/// Writes `bytes` to `path` atomically.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_atomic_with(path, |w| w.write_all(bytes))
}

/// True for the name of a temporary file [`write_atomic_with`] creates: `.<name>.<6 random
/// alphanumerics>.tmp`.
pub fn is_atomic_temp_name(name: &str) -> bool {
    let Some(rest) = name.strip_prefix('.').and_then(|r| r.strip_suffix(".tmp")) else { return false };
    let Some((stem, random)) = rest.rsplit_once('.') else { return false };
    !stem.is_empty() && random.len() == 6 && random.bytes().all(|b| b.is_ascii_alphanumeric())
}

/// Deletes the temporary files that writes killed before their rename left under `dir`
/// (recursively; symbolic links are not followed). Only for a caller that knows no other process
/// writes there now, e.g. one holding a run folder's exclusive lock. Returns how many it deleted.
pub fn remove_stale_temp_files(dir: &Path) -> std::io::Result<usize> {
    let mut removed = 0;
    for entry in walkdir::WalkDir::new(dir).follow_links(false) {
        let entry = match entry {
            Ok(e) => e,
            // A folder that vanished or cannot be read holds nothing this run wrote.
            Err(_) => continue,
        };
        if entry.file_type().is_file() && is_atomic_temp_name(&entry.file_name().to_string_lossy()) {
            match std::fs::remove_file(entry.path()) {
                Ok(()) => removed += 1,
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => return Err(e),
            }
        }
    }
    Ok(removed)
}

/// The kind of the first IO error among the causes that says the file system is full (or over
/// quota) or read-only.
pub fn storage_error_kind(err: &(dyn std::error::Error + 'static)) -> Option<std::io::ErrorKind> {
    let mut cur = Some(err);
    while let Some(e) = cur {
        if let Some(io) = e.downcast_ref::<std::io::Error>() {
            use std::io::ErrorKind as K;
            if matches!(io.kind(), K::StorageFull | K::QuotaExceeded | K::ReadOnlyFilesystem) {
                return Some(io.kind());
            }
        }
        cur = e.source();
    }
    None
}

/// True when an IO error among the causes says the file system is full or read-only: a failure of
/// the machine, not of the item being written, so batch code stops instead of going on.
pub fn is_storage_error(err: &(dyn std::error::Error + 'static)) -> bool {
    storage_error_kind(err).is_some()
}

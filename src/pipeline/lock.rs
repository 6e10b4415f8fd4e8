//! One writer per run folder: OS file locks (flock) under `<run>/.neuromorph/`, held for the whole
//! run and dropped by the kernel when the process ends, however it ends — a killed run leaves no
//! lock behind, unlike a PID file.
//!
//! - A run without `--shard` holds `run.lock` exclusively.
//! - A shard run holds `run.lock` shared (the shards of one stage run side by side by design, e.g.
//!   a Slurm array) and `shard-K-of-N.lock` exclusively (the same shard twice is refused).
//!
//! So a second unsharded run, an unsharded run beside live shards, a shard beside an unsharded
//! run, or the same shard twice fail at once. Each lock file holds its owner (pid, host, shard,
//! start time) for the message.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::pipeline::item::Shard;
use crate::pipeline::plan::STATE_DIR;
use crate::pipeline::PipelineError;

/// The locks of one run, released when dropped.
#[derive(Debug)]
pub struct RunLock {
    _files: Vec<File>,
}

fn owner_line(shard: Option<Shard>) -> String {
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").map(|h| h.trim().to_string()).unwrap_or_default();
    let when = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    let what = shard.map_or("the whole run".to_string(), |s| format!("shard {s}"));
    format!("pid {} on {host}, {what}, since unix time {when}\n", std::process::id())
}

fn open(path: &Path) -> Result<File, PipelineError> {
    OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(path)
        .map_err(|e| PipelineError::io(path, e))
}

/// The owners written in the lock files of `dir` whose locks are held now.
fn live_owners(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let Ok(rd) = std::fs::read_dir(dir) else { return out };
    let mut paths: Vec<PathBuf> = rd.filter_map(Result::ok).map(|e| e.path()).collect();
    paths.sort();
    for p in paths.into_iter().filter(|p| p.extension().is_some_and(|e| e == "lock")) {
        let Ok(f) = File::open(&p) else { continue };
        // Held exclusively (an unsharded run's run.lock, a shard's own lock) when a shared lock
        // can't be had; shards' shared hold on run.lock shows through their shard locks.
        let held = matches!(f.try_lock_shared(), Err(TryLockError::WouldBlock));
        if held {
            if let Ok(text) = std::fs::read_to_string(p.with_extension("owner")) {
                out.extend(text.lines().map(str::to_string));
            }
        }
    }
    out.sort();
    out.dedup();
    out
}

fn write_owner(lock: &Path, shard: Option<Shard>, append: bool) {
    // Best effort: the owner is for messages only.
    let owner = lock.with_extension("owner");
    let f = OpenOptions::new().create(true).write(true).append(append).truncate(!append).open(&owner);
    if let Ok(mut f) = f {
        let _ = f.write_all(owner_line(shard).as_bytes());
    }
}

impl RunLock {
    /// Takes the locks of a run in `run_dir` (created if needed), or fails at once naming the
    /// processes that hold them.
    pub fn acquire(run_dir: &Path, shard: Option<Shard>) -> Result<Self, PipelineError> {
        let dir = run_dir.join(STATE_DIR);
        std::fs::create_dir_all(&dir).map_err(|e| PipelineError::io(&dir, e))?;
        let busy = |what: &str| PipelineError::Busy {
            run_dir: run_dir.to_path_buf(),
            what: what.to_string(),
            holders: live_owners(&dir).join("; "),
        };
        let run_lock = dir.join("run.lock");
        let run = open(&run_lock)?;
        let mut files = Vec::new();
        match shard {
            None => {
                run.try_lock().map_err(|e| match e {
                    TryLockError::WouldBlock => busy("another run in it"),
                    TryLockError::Error(e) => PipelineError::io(&run_lock, e),
                })?;
                write_owner(&run_lock, None, false);
                files.push(run);
            }
            Some(s) => {
                run.try_lock_shared().map_err(|e| match e {
                    TryLockError::WouldBlock => busy("a run without --shard in it"),
                    TryLockError::Error(e) => PipelineError::io(&run_lock, e),
                })?;
                let shard_lock = dir.join(format!("shard-{}-of-{}.lock", s.index, s.count));
                let f = open(&shard_lock)?;
                f.try_lock().map_err(|e| match e {
                    TryLockError::WouldBlock => busy(&format!("shard {s} running in it already")),
                    TryLockError::Error(e) => PipelineError::io(&shard_lock, e),
                })?;
                write_owner(&shard_lock, Some(s), false);
                files.push(run);
                files.push(f);
            }
        }
        Ok(Self { _files: files })
    }
}

//! Per-item work inside a stage (one shape, one pair): deterministic sharding, an item ledger
//! that lets an interrupted stage resume without redoing finished items, and a runner that
//! processes items in parallel, isolates failures (an item's error or panic never stops the
//! others) and records each finished item as soon as it is done.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::str::FromStr;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::pipeline::error::{error_chain, BoxError};
use crate::pipeline::hash::{hash_file, resolve, slash_path, FileRecord};
use crate::pipeline::PipelineError;

/// Shard `index` of `count`: selects the items whose position `i` in the stage's item list
/// satisfies `i % count == index`. Item lists are built in a deterministic order, so `N`
/// processes given `0/N .. N-1/N` split the work exactly, without overlap.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// This shard, `0 ≤ index < count`.
    pub index: usize,
    /// Number of shards, `≥ 1`.
    pub count: usize,
}

impl Shard {
    /// Shard `index` of `count`; `None` unless `count ≥ 1` and `index < count`.
    pub fn new(index: usize, count: usize) -> Option<Self> {
        (count >= 1 && index < count).then_some(Self { index, count })
    }
    /// True when item number `i` belongs to this shard.
    pub fn contains(&self, i: usize) -> bool {
        i % self.count == self.index
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl FromStr for Shard {
    type Err = String;
    /// Parses `K/N`.
    fn from_str(s: &str) -> Result<Self, String> {
        let (k, n) = s.split_once('/').ok_or_else(|| format!("expected K/N, got {s:?}"))?;
        let k: usize = k.trim().parse().map_err(|_| format!("bad shard index {k:?}"))?;
        let n: usize = n.trim().parse().map_err(|_| format!("bad shard count {n:?}"))?;
        Self::new(k, n).ok_or_else(|| format!("shard {k}/{n}: need N ≥ 1 and 0 ≤ K < N"))
    }
}

/// One unit of per-item work.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Item {
    /// Stable, unique id within the stage (`humanoid_003`, `000__001`).
    pub id: String,
    /// Hash of everything the item's result depends on (see `StageContext::item_key`).
    pub key: String,
}

/// What finishing an item produced.
#[derive(Debug, Clone, Default)]
pub struct ItemOutput {
    /// Files written, relative to the run folder.
    pub files: Vec<PathBuf>,
    /// Small per-item result kept in the ledger (metrics, counts); `null` when none.
    pub data: serde_json::Value,
}

/// The ledger entry of one finished item.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ItemRecord {
    /// Item id.
    pub item: String,
    /// The item key it was computed under.
    pub key: String,
    /// Its output files with hashes.
    pub outputs: Vec<FileRecord>,
    /// Its small result.
    #[serde(default)]
    pub data: serde_json::Value,
}

/// Item-level completion records of one stage: one small JSON file per finished item under
/// `<run>/.neuromorph/items/<stage>/`, each written atomically, so concurrent shards never write
/// the same file and a kill leaves every finished item recorded.
#[derive(Debug, Clone)]
pub struct ItemLedger {
    run_dir: PathBuf,
    /// The folder that holds the records.
    pub dir: PathBuf,
}

impl ItemLedger {
    /// The ledger of `stage` in `run_dir` (created on first record).
    pub fn new(run_dir: &Path, stage: &str) -> Self {
        Self { run_dir: run_dir.to_path_buf(), dir: run_dir.join(".neuromorph").join("items").join(stage) }
    }

    fn file_of(&self, item: &str) -> PathBuf {
        let safe: String = item
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' { c } else { '_' })
            .take(80)
            .collect();
        let h = blake3::hash(item.as_bytes()).to_hex();
        self.dir.join(format!("{safe}-{}.json", &h[..12]))
    }

    /// The record of `item` if it was finished under `key` and all its outputs still exist with
    /// the recorded content; `None` otherwise (never recorded, other key, output gone or changed,
    /// unreadable record).
    pub fn lookup(&self, item: &str, key: &str) -> Option<ItemRecord> {
        let text = std::fs::read_to_string(self.file_of(item)).ok()?;
        let rec: ItemRecord = serde_json::from_str(&text).ok()?;
        if rec.item != item || rec.key != key {
            return None;
        }
        let intact = rec.outputs.iter().all(|f| {
            matches!(hash_file(&resolve(&self.run_dir, Path::new(&f.path))), Ok((s, h)) if s == f.size && h == f.blake3)
        });
        intact.then_some(rec)
    }

    /// True when `item` has a record under `key` (its outputs unchecked): a cheap test of what a
    /// run will probably reuse, for preparing only what the other items need.
    pub fn has_record(&self, item: &str, key: &str) -> bool {
        let Ok(text) = std::fs::read_to_string(self.file_of(item)) else { return false };
        serde_json::from_str::<ItemRecord>(&text).is_ok_and(|r| r.item == item && r.key == key)
    }

    /// Where a failed item's error is kept: beside its record's place, `.failed` before `.json`
    /// (a record file never has that name, so lookups never read it).
    pub fn failure_file_of(&self, item: &str) -> PathBuf {
        self.file_of(item).with_extension("failed.json")
    }

    /// Keeps the one-line error of a failed item in the ledger (atomically), replaced by its
    /// record when a later run finishes it.
    pub fn record_failure(&self, failure: &ItemFailure, key: &str) -> Result<(), PipelineError> {
        let path = self.failure_file_of(&failure.item);
        let v = serde_json::json!({ "item": failure.item, "key": key, "error": failure.error });
        let bytes = serde_json::to_vec_pretty(&v).map_err(|e| PipelineError::io(&path, e.into()))?;
        crate::atomic::write_atomic(&path, &bytes).map_err(|e| PipelineError::io(&path, e))
    }

    /// Records a finished item (atomically).
    pub fn record(&self, rec: &ItemRecord) -> Result<(), PipelineError> {
        let path = self.file_of(&rec.item);
        let bytes = serde_json::to_vec_pretty(rec).map_err(|e| PipelineError::io(&path, e.into()))?;
        crate::atomic::write_atomic(&path, &bytes).map_err(|e| PipelineError::io(&path, e))?;
        match std::fs::remove_file(self.failure_file_of(&rec.item)) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                Err(PipelineError::io(self.failure_file_of(&rec.item), e))
            }
            _ => Ok(()),
        }
    }
}

/// One failed item.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ItemFailure {
    /// Item id.
    pub item: String,
    /// The error and its causes, one line.
    pub error: String,
}

/// Counts of a per-item stage run.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ItemCounts {
    /// Items of the stage.
    pub total: usize,
    /// Items in this shard (all when not sharded).
    pub selected: usize,
    /// Items computed now.
    pub done: usize,
    /// Items found finished in the ledger and not redone.
    pub reused: usize,
    /// Items that failed.
    pub failed: usize,
}

/// Result of [`for_each_item`].
#[derive(Debug, Clone, Default)]
pub struct ItemSummary {
    /// Counts.
    pub counts: ItemCounts,
    /// Failed items, in item order.
    pub failures: Vec<ItemFailure>,
    /// Records of the selected items that finished (now or before), in item order.
    pub records: Vec<ItemRecord>,
}

/// Advances the progress bar when an item is over, however it ended.
struct Tick<'a>(&'a indicatif::ProgressBar);

impl Drop for Tick<'_> {
    fn drop(&mut self) {
        self.0.inc(1);
    }
}

enum Outcome {
    Reused(ItemRecord),
    Done(ItemRecord),
    Failed(ItemFailure),
}

/// What per-item work needs from the stage it runs in (a stage builds it with
/// `StageContext::item_run`).
#[derive(Debug, Clone)]
pub struct ItemRun {
    /// The run folder; item output paths are relative to it.
    pub run_dir: PathBuf,
    /// Stage name: the ledger's name and the progress bar's label.
    pub stage: String,
    /// The shard of the items to do (`None`: all).
    pub shard: Option<Shard>,
    /// Redo every item, ignoring the ledger.
    pub force: bool,
    /// Show a progress bar on stderr.
    pub progress: bool,
    /// Set on Ctrl-C: no new item starts.
    pub stop: &'static std::sync::atomic::AtomicBool,
}

pub use crate::atomic::{is_storage_error, storage_error_kind};

/// Runs `work(index, item)` for every item of the context's shard, in parallel, skipping items
/// the ledger holds as finished under the same key (unless `ctx.force`). Each success is hashed
/// and recorded at once; a failure (error or panic) is collected and the other items go on.
/// Only a ledger write failure or a full or read-only file system is fatal, and Ctrl-C ([`crate::interrupt`]): no new item starts,
/// and the call returns `PipelineError::Interrupted` once the items in flight are recorded.
pub fn for_each_item<F>(ctx: &ItemRun, items: &[Item], work: F) -> Result<ItemSummary, PipelineError>
where
    F: Fn(usize, &Item) -> Result<ItemOutput, BoxError> + Sync,
{
    let ledger = ItemLedger::new(&ctx.run_dir, &ctx.stage);
    let selected: Vec<(usize, &Item)> =
        items.iter().enumerate().filter(|(i, _)| ctx.shard.is_none_or(|s| s.contains(*i))).collect();
    let bar = if ctx.progress {
        let bar = indicatif::ProgressBar::new(selected.len() as u64);
        if let Ok(style) = indicatif::ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} {elapsed}") {
            bar.set_style(style.progress_chars("=> "));
        }
        bar.set_prefix(ctx.stage.clone());
        bar
    } else {
        indicatif::ProgressBar::hidden()
    };
    let outcomes = selected
        .par_iter()
        .map(|&(i, item)| -> Result<Outcome, PipelineError> {
            let _tick = Tick(&bar);
            // Ctrl-C: start nothing new (the items in flight finish and are recorded).
            if ctx.stop.load(std::sync::atomic::Ordering::SeqCst) {
                return Err(PipelineError::Interrupted { stage: ctx.stage.clone() });
            }
            if !ctx.force {
                if let Some(rec) = ledger.lookup(&item.id, &item.key) {
                    return Ok(Outcome::Reused(rec));
                }
            }
            let _span = tracing::debug_span!("item", stage = %ctx.stage, item = %item.id).entered();
            let result = catch_unwind(AssertUnwindSafe(|| work(i, item))).unwrap_or_else(|panic| {
                let msg = panic
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| panic.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "unknown panic".into());
                Err(format!("panicked: {msg}").into())
            });
            let out = match result {
                Ok(out) => out,
                // Out of space (or a file system gone read-only) is the run's problem, not the
                // item's: every later item would fail the same way.
                Err(e) if is_storage_error(e.as_ref()) => {
                    return Err(PipelineError::Item { stage: ctx.stage.clone(), item: item.id.clone(), source: e });
                }
                Err(e) => {
                    let error = error_chain(e.as_ref());
                    tracing::warn!(stage = %ctx.stage, item = %item.id, "item failed: {error}");
                    let failure = ItemFailure { item: item.id.clone(), error };
                    ledger.record_failure(&failure, &item.key)?;
                    return Ok(Outcome::Failed(failure));
                }
            };
            let mut outputs = Vec::with_capacity(out.files.len());
            for f in &out.files {
                match hash_file(&resolve(&ctx.run_dir, f)) {
                    Ok((size, blake3)) => outputs.push(FileRecord { path: slash_path(f), size, blake3 }),
                    Err(e) => {
                        let error = format!("declared item output missing: {}", error_chain(&e));
                        let failure = ItemFailure { item: item.id.clone(), error };
                        ledger.record_failure(&failure, &item.key)?;
                        return Ok(Outcome::Failed(failure));
                    }
                }
            }
            let rec = ItemRecord { item: item.id.clone(), key: item.key.clone(), outputs, data: out.data };
            ledger.record(&rec)?;
            Ok(Outcome::Done(rec))
        })
        .collect::<Result<Vec<_>, _>>()?;
    bar.finish_and_clear();

    let mut s = ItemSummary {
        counts: ItemCounts { total: items.len(), selected: selected.len(), ..Default::default() },
        ..Default::default()
    };
    for o in outcomes {
        match o {
            Outcome::Reused(r) => {
                s.counts.reused += 1;
                s.records.push(r);
            }
            Outcome::Done(r) => {
                s.counts.done += 1;
                s.records.push(r);
            }
            Outcome::Failed(f) => {
                s.counts.failed += 1;
                s.failures.push(f);
            }
        }
    }
    Ok(s)
}

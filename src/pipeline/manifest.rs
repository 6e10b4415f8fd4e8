//! `manifest.json`: the record of a run and the lock the next run consults. For every stage:
//! parameters, seed, input and output files with blake3 hashes and sizes, status, wall time,
//! whether it was taken from the cache, item counts and failures. Rewritten atomically after
//! every stage, so an interrupted run leaves a truthful record.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::pipeline::hash::FileRecord;
use crate::pipeline::item::{ItemCounts, ItemFailure, Shard};
use crate::pipeline::PipelineError;

/// The tool and version recorded with every stage.
pub const TOOL_VERSION: &str = concat!("neuromorph ", env!("CARGO_PKG_VERSION"));
pub use crate::build_info::{CODE_ID, GIT_COMMIT, GIT_DIRTY, SOURCE_HASH};

/// Where a stage stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StageStatus {
    /// Started and not finished (the run was interrupted).
    Running,
    /// Finished with every item; reusable by the next run.
    Complete,
    /// Finished with failed items, or only one shard of them: re-run next time (finished items
    /// are reused from the ledger).
    Partial,
    /// Failed as a whole.
    Failed,
}

/// The record of one stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageRecord {
    /// Stage name.
    pub name: String,
    /// Stage kind.
    pub kind: String,
    /// Status.
    pub status: StageStatus,
    /// True when the last run found the stage up to date and did not run it.
    pub cached: bool,
    /// blake3 cache key over the code identity, kind, parameters, seed and input hashes.
    pub key: String,
    /// The stage seed (derived from the pipeline seed and the stage name).
    pub seed: u64,
    /// Tool and version that produced the outputs.
    pub tool_version: String,
    /// Code identity ([`CODE_ID`]) of the binary that produced the outputs (empty in manifests
    /// written before it was recorded: such stages run again).
    #[serde(default)]
    pub code: String,
    /// Parameters.
    pub params: serde_json::Value,
    /// Input files.
    pub inputs: Vec<FileRecord>,
    /// Output files.
    pub outputs: Vec<FileRecord>,
    /// Wall time of the run that produced the outputs, seconds.
    pub wall_s: f64,
    /// Item counts of per-item stages.
    #[serde(default)]
    pub items: Option<ItemCounts>,
    /// Failed items.
    #[serde(default)]
    pub failures: Vec<ItemFailure>,
    /// Stage-specific summary.
    #[serde(default)]
    pub summary: serde_json::Value,
    /// The error of a failed stage.
    #[serde(default)]
    pub error: Option<String>,
}

/// The whole manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Tool and version of the last run.
    pub tool_version: String,
    /// Pipeline name.
    pub pipeline: String,
    /// Pipeline seed.
    pub seed: u64,
    /// The shard this manifest records (`None`: all items).
    #[serde(default)]
    pub shard: Option<Shard>,
    /// Stage records in pipeline order (stages not reached yet keep their previous record).
    pub stages: Vec<StageRecord>,
}

impl Manifest {
    /// File name of the manifest of a run (`manifest.json`, or `manifest.shard-K-of-N.json` for a
    /// sharded run, so concurrent shards never write the same file).
    pub fn file_name(shard: Option<Shard>) -> String {
        match shard {
            Some(s) => format!("manifest.shard-{}-of-{}.json", s.index, s.count),
            None => "manifest.json".into(),
        }
    }

    /// Reads a manifest; `None` when absent or unreadable (then every stage re-runs).
    pub fn load(path: &Path) -> Option<Self> {
        let text = std::fs::read_to_string(path).ok()?;
        match serde_json::from_str(&text) {
            Ok(m) => Some(m),
            Err(e) => {
                tracing::warn!("ignoring unreadable manifest {}: {e}", path.display());
                None
            }
        }
    }

    /// The record of stage `name`.
    pub fn stage(&self, name: &str) -> Option<&StageRecord> {
        self.stages.iter().find(|s| s.name == name)
    }

    /// Writes the manifest atomically.
    pub fn save(&self, path: &Path) -> Result<(), PipelineError> {
        let mut bytes = serde_json::to_vec_pretty(self).map_err(|e| PipelineError::io(path, e.into()))?;
        bytes.push(b'\n');
        crate::atomic::write_atomic(path, &bytes).map_err(|e| PipelineError::io(PathBuf::from(path), e))
    }
}

//! The `Stage` trait and the stages. Adding a stage: one file here (its `XxxSpec` — the typed,
//! `deny_unknown_fields` TOML parameters — and the type implementing [`Stage`]), plus one variant
//! of [`crate::pipeline::spec::StageSpec`] and its arm in `StageSpec::build`.

pub mod augment;
pub mod evaluate;
pub mod generate;
pub mod history;
pub mod keypoints;
pub mod match_pairs;
pub mod preprocess;
pub mod refine;
pub mod report;
pub mod scan;
pub mod shape_files;
pub mod train;

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use serde::Serialize;

use crate::infer::DeviceSpec;
use crate::pipeline::hash::hash_json;
use crate::pipeline::item::{ItemCounts, ItemFailure, ItemRun, Shard};
use crate::pipeline::paths::PathBase;
use crate::pipeline::PipelineError;

/// What a stage sees while it runs. Everything a stage may depend on is here or in its
/// parameters; stages read only their declared inputs and write only their declared outputs.
#[derive(Debug, Clone)]
pub struct StageContext {
    /// The run folder: stage outputs, ledgers and caches live in it.
    pub run_dir: PathBuf,
    /// How declared paths resolve (stage outputs in the run folder, data beside the pipeline file).
    pub paths: PathBase,
    /// Stage name (unique within the pipeline).
    pub stage: String,
    /// This stage's seed, derived from the pipeline seed and the stage name
    /// ([`crate::pipeline::hash::derive_seed`]): the only source of randomness.
    pub seed: u64,
    /// The shard of per-item work to do (`None`: all items).
    pub shard: Option<Shard>,
    /// Redo every item, ignoring the item ledger.
    pub force: bool,
    /// Hash of the stage's kind, parameters, seed and tool version (basis of item keys).
    pub params_key: String,
    /// Show a progress bar on stderr for per-item work (the CLI sets it on a terminal only).
    pub progress: bool,
    /// The device of the stages that build tensors or networks (`train`, `match`, `augment`).
    pub device: DeviceSpec,
    /// Set on Ctrl-C: per-item work starts no new item, training checkpoints and returns.
    pub stop: &'static AtomicBool,
}

impl StageContext {
    /// The file or folder a declared path names ([`crate::pipeline::paths`]).
    pub fn path(&self, declared: &Path) -> PathBuf {
        self.paths.resolve(declared)
    }
    /// What [`crate::pipeline::item::for_each_item`] needs of this context.
    pub fn item_run(&self) -> ItemRun {
        ItemRun {
            run_dir: self.run_dir.clone(),
            stage: self.stage.clone(),
            shard: self.shard,
            force: self.force,
            progress: self.progress,
            stop: self.stop,
        }
    }
    /// The candle device of [`Self::device`].
    pub fn open_device(&self) -> Result<candle_core::Device, PipelineError> {
        self.device.open().map_err(|e| PipelineError::stage(&self.stage, format!("device {}: {e}", self.device)))
    }
    /// Key of item `id` whose result also depends on `inputs` (e.g. the hashes of its input
    /// files): changes whenever the stage parameters, seed, tool version or those inputs change.
    pub fn item_key(&self, id: &str, inputs: &serde_json::Value) -> String {
        hash_json(&serde_json::json!({ "stage": self.params_key, "item": id, "inputs": inputs }))
    }
}

/// What a stage run reports back to the runner (recorded in the manifest).
#[derive(Debug, Clone, Default)]
pub struct StageReport {
    /// Per-item counts, for stages that work item by item.
    pub items: Option<ItemCounts>,
    /// Items that failed (the stage still completes its other items; the run exits 1).
    pub failures: Vec<ItemFailure>,
    /// True when only a shard of the items was processed: the stage is then incomplete and the
    /// stages after it wait for the other shards.
    pub partial_shard: bool,
    /// Small stage-specific summary (counts, metrics), recorded in the manifest.
    pub summary: StageSummary,
}

/// A stage's summary: typed for the stages whose summary the commands read back (`preprocess`,
/// `train`, `history`), JSON for the others, whose summary only the manifest records. Recorded
/// in the manifest as the JSON object of its fields.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
#[serde(untagged)]
pub enum StageSummary {
    /// Of a `preprocess` stage.
    Preprocess(preprocess::PreprocessSummary),
    /// Of a `train` stage.
    Train(train::TrainSummary),
    /// Of a `history` stage.
    History(history::HistorySummary),
    /// Of the other stages.
    Recorded(serde_json::Value),
    /// None (recorded as `null`).
    #[default]
    None,
}

impl StageSummary {
    /// The summary as the manifest records it.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::to_value(self).unwrap_or(serde_json::Value::Null)
    }
}

impl From<serde_json::Value> for StageSummary {
    fn from(v: serde_json::Value) -> Self {
        Self::Recorded(v)
    }
}

/// One step of a pipeline.
pub trait Stage: Send + Sync + std::fmt::Debug {
    /// Unique name within the pipeline (defaults to the kind).
    fn name(&self) -> &str;
    /// The `kind` of the stage in the pipeline file.
    fn kind(&self) -> &'static str;
    /// The stage's parameters as recorded in the manifest and hashed into its cache key.
    fn params(&self) -> serde_json::Value;
    /// Files or folders read: an earlier stage's output (relative to the run folder), data
    /// relative to the pipeline file's folder, or absolute ([`crate::pipeline::paths`]).
    fn inputs(&self) -> Vec<PathBuf>;
    /// Files or folders written, relative to the run folder; each is rewritten in full.
    fn outputs(&self) -> Vec<PathBuf>;
    /// For `--dry-run`: what the stage would write (e.g. "570 files, 1.2 GB"), when it can
    /// tell from its inputs without running; `None` by default.
    fn dry_run_note(&self, _ctx: &StageContext) -> Option<String> {
        None
    }
    /// True for a stage that runs on every run, even when its inputs and parameters are
    /// unchanged (the benchmark history records every night).
    fn always_run(&self) -> bool {
        false
    }
    /// Runs the stage.
    fn run(&self, ctx: &StageContext) -> Result<StageReport, PipelineError>;
}

//! `train` stage: trains NeuroMorph on a folder of artifacts or meshes (an earlier stage's output
//! or outside data), writing checkpoints, `train_log.csv` and optional interpolation frames into
//! its `out` folder. Re-running an interrupted or time-limited stage resumes its checkpoint; a
//! session stopped early (Ctrl-C, `max_minutes`) ends `partial`, so the next run continues it.

use std::path::PathBuf;

use crate::pipeline::hash::{is_inside_relative, slash_path};
use crate::pipeline::item::ItemFailure;
use serde::Serialize;

use crate::pipeline::stage::{Stage, StageContext, StageReport, StageSummary};
use crate::pipeline::PipelineError;
use crate::train::job::{run_job, JobRun, TrainJobSpec};

/// Parameters of a `train` stage: a [`TrainJobSpec`].
pub type TrainSpec = TrainJobSpec;

/// Validates the parameters into a stage.
pub fn build(spec: TrainSpec) -> Result<TrainStage, PipelineError> {
    let name = spec.name.clone().unwrap_or_else(|| "train".into());
    let invalid = |message: String| PipelineError::InvalidStage { stage: name.clone(), message };
    if !is_inside_relative(&spec.out) {
        return Err(invalid(format!("out {:?} must be a relative path inside the run folder", spec.out)));
    }
    spec.resolve(0).map_err(|e| invalid(e.to_string()))?;
    Ok(TrainStage { name, spec })
}

/// A validated `train` stage.
#[derive(Debug, Clone)]
pub struct TrainStage {
    name: String,
    spec: TrainSpec,
}

impl TrainStage {
    /// The stage's `kind` in pipeline files and manifests.
    pub const KIND: &'static str = "train";
}

impl Stage for TrainStage {
    fn name(&self) -> &str {
        &self.name
    }
    fn kind(&self) -> &'static str {
        Self::KIND
    }
    fn params(&self) -> serde_json::Value {
        let mut v = serde_json::to_value(&self.spec).unwrap_or(serde_json::Value::Null);
        if let Some(o) = v.as_object_mut() {
            o.remove("name");
            // A session limit changes when a run stops, and the pairs trained side by side how
            // fast it runs: neither changes what it computes.
            o.remove("max_minutes");
            o.remove("concurrent_pairs");
            o.insert("out".into(), slash_path(&self.spec.out).into());
        }
        v
    }
    fn inputs(&self) -> Vec<PathBuf> {
        let mut v = vec![self.spec.data.clone()];
        if let Some(d) = &self.spec.val_data {
            if d != &self.spec.data {
                v.push(d.clone());
            }
        }
        if let Some(d) = self.spec.val_truth_dir() {
            v.push(d.to_path_buf());
        }
        if let Some(c) = &self.spec.init {
            v.push(c.clone());
        }
        v
    }
    fn outputs(&self) -> Vec<PathBuf> {
        vec![self.spec.out.clone()]
    }

    fn run(&self, ctx: &StageContext) -> Result<StageReport, PipelineError> {
        let data = ctx.path(&self.spec.data);
        let val = self.spec.val_data.as_ref().map(|d| ctx.path(d));
        let out = ctx.path(&self.spec.out);
        let spec = self.spec.with_resolved_paths(|p| ctx.path(p));
        // Resume only what this build wrote: a checkpoint of other code would carry its
        // behaviour into outputs keyed as this build's (the stage's cache key holds the code).
        let last = out.join(crate::train::LAST_CHECKPOINT);
        let foreign = match crate::train::read_checkpoint_meta(&last) {
            Ok(meta) if meta.code != crate::build_info::CODE_ID => {
                tracing::info!(
                    "{} was written by build {} (this is {}): training from scratch",
                    last.display(),
                    crate::build_info::short(&meta.code),
                    crate::build_info::short(crate::build_info::CODE_ID)
                );
                true
            }
            _ => false,
        };
        let device = ctx.open_device()?;
        let run = JobRun {
            seed: ctx.seed,
            data: &data,
            val_data: val.as_deref(),
            out_dir: &out,
            device: &device,
            progress: ctx.progress,
            fresh: ctx.force || foreign,
            stop: ctx.stop,
        };
        let report = run_job(&spec, &run).map_err(|e| PipelineError::stage(&self.name, e))?;
        let o = &report.outcome;
        let failures = match o.stopped {
            Some(reason) => vec![ItemFailure {
                item: "training".into(),
                error: format!(
                    "stopped ({reason:?}) at epoch {}, {} pairs; run again to resume from {}",
                    o.epoch,
                    o.pairs_seen,
                    o.checkpoint.display()
                ),
            }],
            None => Vec::new(),
        };
        Ok(StageReport {
            items: None,
            failures,
            partial_shard: false,
            summary: StageSummary::Train(TrainSummary {
                epoch: o.epoch,
                step: o.step,
                pairs_seen: o.pairs_seen,
                session_pairs: o.session_pairs,
                pairs_per_s: report.pairs_per_s,
                last_val_loss: o.last_val_loss,
                last_val_error: o.last_val_error,
                last_train_loss: o.last_train_loss,
                resumed: o.resumed,
                train_shapes: report.shapes.0,
                val_shapes: report.shapes.1,
                frames: report.frames.len(),
            }),
        })
    }
}

/// What a `train` stage reports (recorded in the manifest).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrainSummary {
    /// Epoch in progress (= epochs when finished).
    pub epoch: u64,
    /// Adam steps so far.
    pub step: u64,
    /// Training pairs so far (all sessions).
    pub pairs_seen: u64,
    /// Training pairs of this session.
    pub session_pairs: u64,
    /// Training pairs per second of this session.
    pub pairs_per_s: f64,
    /// Latest validation loss.
    pub last_val_loss: Option<f64>,
    /// Latest test error, if measured in this session.
    pub last_val_error: Option<f64>,
    /// Mean total loss of the latest step.
    pub last_train_loss: Option<f64>,
    /// Whether this session resumed a checkpoint.
    pub resumed: bool,
    /// Training shapes.
    pub train_shapes: usize,
    /// Validation shapes.
    pub val_shapes: usize,
    /// Frame files written.
    pub frames: usize,
}

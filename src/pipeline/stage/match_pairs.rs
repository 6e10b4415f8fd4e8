//! `match` stage: point-to-point maps of shape pairs predicted by a trained checkpoint (the
//! library code of `neuromorph match`, [`crate::infer`]), written as map files in the layout the
//! evaluation's `map_files` method reads: `<out>/<pattern>` with `{source}` and `{target}`
//! replaced, line i = the 0-based target vertex of source vertex i, full resolution.
//!
//! Direction: the evaluation of a pair (S, T) reads S's vertices mapped onto T (docs/evaluate.md,
//! "Convention (direction)"), which is the spec's T_{Y→X} with Y = S and X = T (§7.1). So each
//! pair is predicted with X = target, Y = source, and the official `assignmentinv` (or Π_inv) is
//! lifted to the full meshes, exactly as `neuromorph match --checkpoint C T S` writes it.
//!
//! Pairs are items of the ledger: a pair whose checkpoint, meshes and parameters are unchanged is
//! not redone. Inference is deterministic (no rotation, greedy decimation).

use std::collections::BTreeSet;
use std::path::{Component, Path, PathBuf};
use std::sync::OnceLock;

use serde::{Deserialize, Serialize};

use crate::eval::config::PairSelection;
use crate::eval::correspondence::expand_pair_pattern;
use crate::infer::{lift_y_to_x, predict, prepare_mesh, write_point_map, Assignment, PreparedShape};
use crate::pipeline::error::BoxError;
use crate::pipeline::hash::{hash_file, is_inside_relative, slash_path};
use crate::pipeline::item::{for_each_item, Item, ItemOutput};
use crate::pipeline::stage::shape_files::{
    check_out_folder, check_shape_names, default_checkpoint, default_extension, default_pair_pattern,
    default_shapes_dir, pair_indices, remove_stale, ShapeSet,
};
use crate::pipeline::stage::{Stage, StageContext, StageReport};
use crate::pipeline::PipelineError;
use crate::train::{adapt_sample, adapt_to_pair, load_model, AdaptConfig, ShapeSample};

fn default_out() -> PathBuf {
    PathBuf::from("maps")
}

/// Parameters of a `match` stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MatchSpec {
    /// Stage name (default `match`).
    #[serde(default)]
    pub name: Option<String>,
    /// Checkpoint written by a `train` stage (default `train/ckpt_last.safetensors`).
    #[serde(default = "default_checkpoint")]
    pub checkpoint: PathBuf,
    /// Folder of the full-resolution meshes (default `shapes`), `<shapes_dir>/<name>.<shape_extension>`.
    #[serde(default = "default_shapes_dir")]
    pub shapes_dir: PathBuf,
    /// Shape names (file stems), in pair order; absent: every mesh file of `shapes_dir`, sorted.
    #[serde(default)]
    pub shapes: Option<Vec<String>>,
    /// Extension of the mesh files when `shapes` is given (default `off`).
    #[serde(default = "default_extension")]
    pub shape_extension: String,
    /// `unordered` (i < j, default), `ordered` (i ≠ j) or `{ list = [[source, target], …] }`.
    #[serde(default)]
    pub pairs: PairSelection,
    /// Sub-mesh resolution (default: the checkpoint's training resolution, else 2000).
    #[serde(default)]
    pub resolution: Option<usize>,
    /// Source → target assignment: `official` (column argmax of Π) or `pi_inv`.
    #[serde(default)]
    pub assignment: Assignment,
    /// Folder of the map files, inside the run folder (default `maps`); owned by the stage.
    #[serde(default = "default_out")]
    pub out: PathBuf,
    /// Map file name with `{source}` and `{target}` (default `{source}_to_{target}`).
    #[serde(default = "default_pair_pattern")]
    pub pattern: String,
    /// Test-time adaptation: Adam steps of the unsupervised loss on each pair before matching
    /// (`{ steps = K, lr = 1e-4, lambda_geo = 50 }`; absent: none).
    #[serde(default)]
    pub adapt: Option<AdaptConfig>,
}

impl MatchSpec {
    /// Validates the parameters into a stage.
    pub fn build(self) -> Result<MatchStage, PipelineError> {
        let name = self.name.clone().unwrap_or_else(|| "match".into());
        let invalid = |message: String| PipelineError::InvalidStage { stage: name.clone(), message };
        check_out_folder(&self.out).map_err(invalid)?;
        if !self.pattern.contains("{source") || !self.pattern.contains("{target") {
            return Err(invalid(format!("pattern {:?} must hold {{source}} and {{target}}", self.pattern)));
        }
        if !is_inside_relative(Path::new(&expand_pair_pattern(&self.pattern, "a", "b"))) {
            return Err(invalid(format!("pattern {:?} must name a file inside `out`", self.pattern)));
        }
        if let Some(a) = &self.adapt {
            a.validate().map_err(invalid)?;
            if a.trainable != crate::train::Trainable::All {
                return Err(invalid(
                    "adapt: the interpolator alone does not change a map (trainable = \"all\" here; \
                     an augment stage's adapt tunes the interpolator)"
                        .into(),
                ));
            }
        }
        if self.resolution == Some(0) {
            return Err(invalid("resolution must be positive".into()));
        }
        check_shape_names(self.shapes.as_deref(), Some(&self.pairs)).map_err(invalid)?;
        Ok(MatchStage { name, spec: self })
    }
}

/// A validated `match` stage.
#[derive(Debug, Clone)]
pub struct MatchStage {
    name: String,
    spec: MatchSpec,
}

impl MatchStage {
    /// The shapes, in pair order.
    fn shape_set(&self) -> ShapeSet<'_> {
        let s = &self.spec;
        ShapeSet { dir: &s.shapes_dir, names: s.shapes.as_deref(), extension: &s.shape_extension }
    }

    /// Map file of a pair, relative to the run folder.
    pub fn map_rel(&self, source: &str, target: &str) -> PathBuf {
        let mut p: PathBuf = self.spec.out.components().filter(|c| !matches!(c, Component::CurDir)).collect();
        p.push(expand_pair_pattern(&self.spec.pattern, source, target));
        p
    }
}

/// Per-pair facts kept in the ledger.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct PairInfo {
    source: String,
    target: String,
    map: String,
    source_vertices: usize,
    target_vertices: usize,
    source_sub_vertices: usize,
    target_sub_vertices: usize,
}

impl Stage for MatchStage {
    fn name(&self) -> &str {
        &self.name
    }
    fn kind(&self) -> &'static str {
        "match"
    }
    fn params(&self) -> serde_json::Value {
        let mut v = serde_json::json!({
            "checkpoint": slash_path(&self.spec.checkpoint),
            "shapes_dir": slash_path(&self.spec.shapes_dir),
            "shapes": self.spec.shapes,
            "shape_extension": self.spec.shape_extension,
            "pairs": self.spec.pairs,
            "resolution": self.spec.resolution,
            "assignment": self.spec.assignment,
            "out": slash_path(&self.spec.out),
            "pattern": self.spec.pattern,
        });
        // Only present when set, so the key of a stage without adaptation is what it was before.
        if let Some(a) = &self.spec.adapt {
            v["adapt"] = serde_json::json!(a);
        }
        v
    }
    fn inputs(&self) -> Vec<PathBuf> {
        let mut v = vec![self.spec.checkpoint.clone()];
        v.extend(self.shape_set().inputs());
        v
    }
    fn outputs(&self) -> Vec<PathBuf> {
        vec![self.spec.out.clone()]
    }

    fn run(&self, ctx: &StageContext) -> Result<StageReport, PipelineError> {
        let ckpt = ctx.path(&self.spec.checkpoint);
        if !ckpt.is_file() {
            return Err(PipelineError::MissingInput { stage: self.name.clone(), path: self.spec.checkpoint.clone() });
        }
        let shapes = self.shape_set().list(&self.name, ctx)?;
        let pairs = pair_indices(&shapes, &self.spec.pairs);
        if pairs.is_empty() {
            return Err(PipelineError::stage(&self.name, format!("no pairs among {} shapes", shapes.len())));
        }
        let (_, ckpt_digest) = hash_file(&ckpt)?;
        // A missing or unreadable mesh fails the pairs it is part of, not the stage.
        let digests: Vec<Option<String>> = {
            use rayon::prelude::*;
            shapes.par_iter().map(|s| hash_file(&s.path).ok().map(|(_, d)| d)).collect()
        };
        let items: Vec<Item> = pairs
            .iter()
            .map(|&(s, t)| {
                let id = slash_path(&self.map_rel(&shapes[s].name, &shapes[t].name));
                let inputs = serde_json::json!({
                    "checkpoint": ckpt_digest, "source": digests[s], "target": digests[t],
                });
                Item { key: ctx.item_key(&id, &inputs), id }
            })
            .collect();

        // Loaded and prepared only when some pair needs them: a cached re-run reads nothing.
        let device = ctx.open_device()?;
        let model: OnceLock<Result<(crate::train::LoadedModel, usize), String>> = OnceLock::new();
        let load = || {
            model.get_or_init(|| {
                let m = load_model(&ckpt, &device).map_err(|e| format!("{}: {e}", ckpt.display()))?;
                let res = crate::infer::resolution(self.spec.resolution, m.meta.resolution);
                Ok((m, res))
            })
        };
        let prepared: Vec<OnceLock<Result<PreparedShape, String>>> = shapes.iter().map(|_| OnceLock::new()).collect();
        let prepare = |k: usize, res: usize| -> Result<&PreparedShape, BoxError> {
            let r = prepared[k].get_or_init(|| {
                let s = &shapes[k];
                let mesh = crate::mesh::io::read_mesh(&s.path).map_err(|e| format!("{}: {e}", s.path.display()))?;
                prepare_mesh(&s.name, &mesh, res).map_err(|e| format!("{}: {e}", s.path.display()))
            });
            r.as_ref().map_err(|e| e.clone().into())
        };
        let samples: Vec<OnceLock<Result<ShapeSample, String>>> = shapes.iter().map(|_| OnceLock::new()).collect();
        let sample = |k: usize, p: &PreparedShape| -> Result<&ShapeSample, BoxError> {
            let r =
                samples[k].get_or_init(|| adapt_sample(p).map_err(|e| format!("{}: {e}", shapes[k].path.display())));
            r.as_ref().map_err(|e| e.clone().into())
        };

        let summary = for_each_item(&ctx.item_run(), &items, |k, _| -> Result<ItemOutput, BoxError> {
            let (s, t) = pairs[k];
            let (loaded, res) = load().as_ref().map_err(|e| BoxError::from(e.clone()))?;
            let src = prepare(s, *res)?;
            let tgt = prepare(t, *res)?;
            // X = target, Y = source: T_{Y→X} sends every source vertex onto the target.
            let pred = match self.spec.adapt.filter(|a| a.steps > 0) {
                Some(a) => {
                    let adapted = adapt_to_pair(loaded, sample(t, tgt)?, sample(s, src)?, &a, &device)?;
                    predict(&adapted, tgt, src, &device)?
                }
                None => predict(&loaded.model, tgt, src, &device)?,
            };
            let map = lift_y_to_x(tgt, src, pred.y_to_x(self.spec.assignment))?;
            let rel = self.map_rel(&src.name, &tgt.name);
            let path = ctx.path(&rel);
            if let Some(parent) = path.parent() {
                std::fs::create_dir_all(parent)?;
            }
            write_point_map(&path, &map)?;
            let info = PairInfo {
                source: src.name.clone(),
                target: tgt.name.clone(),
                map: slash_path(&rel),
                source_vertices: src.full.n_vertices(),
                target_vertices: tgt.full.n_vertices(),
                source_sub_vertices: src.sub.n_vertices(),
                target_sub_vertices: tgt.sub.n_vertices(),
            };
            Ok(ItemOutput { files: vec![rel], data: serde_json::to_value(&info)? })
        })?;

        if ctx.shard.is_none() {
            let keep: BTreeSet<PathBuf> =
                summary.records.iter().flat_map(|r| r.outputs.iter().map(|f| ctx.path(Path::new(&f.path)))).collect();
            remove_stale(&ctx.path(&self.spec.out), &keep)?;
        }
        if summary.counts.selected > 0 && summary.failures.len() == summary.counts.selected {
            return Err(PipelineError::stage(
                &self.name,
                format!("every pair failed; first: {}", summary.failures[0].error),
            ));
        }
        let c = &summary.counts;
        Ok(StageReport {
            items: Some(c.clone()),
            failures: summary.failures.clone(),
            partial_shard: ctx.shard.is_some_and(|s| s.count > 1),
            summary: serde_json::json!({
                "shapes": shapes.len(), "pairs": c.selected, "done": c.done, "reused": c.reused, "failed": c.failed,
                "resolution": model.get().and_then(|r| r.as_ref().ok()).map(|(_, res)| *res),
            })
            .into(),
        })
    }
}

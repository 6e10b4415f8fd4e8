//! `augment` stage: intermediate poses of shape pairs at full resolution, with their metrics and
//! IGR point clouds (the library code of `neuromorph augment`, [`crate::augment`];
//! docs/augment.md).
//!
//! Items of the ledger: one per pair (`<source>_to_<target>`: its poses at every time, in every
//! format, their IGR clouds, their metrics and the linear baseline's) and, with IGR export, one
//! per original shape (`original/<name>`: its cloud). A killed run redoes only unfinished items;
//! `--shard K/N` does every N-th item; a run without `--shard` then reuses the shards' items and
//! writes the tables. Each shape is prepared once per run (decimation, Φ, binding) and shared by
//! its pairs; poses are written as they are made, never held.
//!
//! Outputs, inside `out`: `poses/<source>/<source>_to_<target>_t<t>.<ext>`, `poses.csv` (one row
//! per pose and interpolation), `failures.csv`, `summary.json`, and with IGR
//! `igr/<class>/<instance>/<shape>.npy`, `igr/split_{originals,augmented,all}.json`,
//! `igr/centers.json`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::augment::{
    d2_descriptor, encode_npy, full_targets, igr_cloud, pose_metrics, poses, target_on_source, AugmentShape,
    Correspondence, IgrSplit, Interpolation, PairChoice, PoseMetrics, PoseRecord,
};
use crate::augment::{poses_csv, table::defined};
use crate::eval::correspondence::expand_pair_pattern;
use crate::geometry::arap::ArapOptions;
use crate::mesh::io::{IndexBase, MeshFormat, WriteOptions};
use crate::pipeline::error::BoxError;
use crate::pipeline::hash::{derive_seed, hash_file, is_inside_relative, slash_path};
use crate::pipeline::item::{for_each_item, Item, ItemLedger, ItemOutput, ItemRecord};
use crate::pipeline::stage::shape_files::{
    check_shape_names, default_checkpoint, default_extension, default_pair_pattern, default_shapes_dir, remove_stale,
    ShapeFile, ShapeSet,
};
use crate::pipeline::stage::{Stage, StageContext, StageReport};
use crate::pipeline::PipelineError;
use crate::train::{adapt_sample_without_distances, adapt_to_pair, load_model, AdaptConfig, LoadedModel, Trainable};

pub use crate::augment::table::{FAILURES_CSV, POSES_CSV};
/// Counts and metric summaries, inside `out`.
pub const SUMMARY_JSON: &str = "summary.json";

fn default_times() -> Vec<f64> {
    vec![0.25, 0.5, 0.75]
}
fn default_formats() -> Vec<MeshFormat> {
    vec![MeshFormat::Ply]
}
fn default_true() -> bool {
    true
}
fn default_out() -> PathBuf {
    PathBuf::from("augment")
}
fn default_points() -> usize {
    250_000
}
fn default_dataset() -> String {
    "neuromorph".into()
}
fn default_class() -> String {
    "augment".into()
}

/// Where ΠY comes from (TOML: `"model"`, `"shared_topology"`, `{ maps = { dir = "maps" } }`).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CorrespondenceSpec {
    /// The network's soft correspondence Π (the paper).
    #[default]
    Model,
    /// Meshes sharing one vertex order: the target's vertex at each source vertex.
    SharedTopology,
    /// Dense full-resolution maps, one file per pair (the `match` stage's format).
    Maps(MapFilesSpec),
}

impl CorrespondenceSpec {
    /// `model`, `shared_topology` or `maps`.
    pub fn label(&self) -> &'static str {
        match self {
            Self::Model => "model",
            Self::SharedTopology => "shared_topology",
            Self::Maps(_) => "maps",
        }
    }
}

/// Map files of `maps` correspondences.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapFilesSpec {
    /// Folder of the map files (an earlier stage's output, data beside the pipeline file, or absolute).
    pub dir: PathBuf,
    /// File name with `{source}` and `{target}` (default `{source}_to_{target}`); line i holds the
    /// target vertex of source vertex i.
    #[serde(default = "default_pair_pattern")]
    pub pattern: String,
    /// Whether indices count from 0 (default) or 1.
    #[serde(default)]
    pub one_based: bool,
}

/// IGR export (`igr = { points = 250000 }`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IgrSpec {
    /// Points per cloud (default 250 000).
    #[serde(default = "default_points")]
    pub points: usize,
    /// Top key of the split files (default `neuromorph`).
    #[serde(default = "default_dataset")]
    pub dataset: String,
    /// The class folder (default `augment`); instances are the source shapes.
    #[serde(default = "default_class")]
    pub class: String,
    /// Also export every original shape (default true).
    #[serde(default = "default_true")]
    pub originals: bool,
}

/// Parameters of an `augment` stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AugmentSpec {
    /// Stage name (default `augment`).
    #[serde(default)]
    pub name: Option<String>,
    /// Checkpoint (default `train/ckpt_last.safetensors`); read only when correspondence or
    /// interpolation is `model`.
    #[serde(default = "default_checkpoint")]
    pub checkpoint: PathBuf,
    /// Folder of the meshes (default `shapes`).
    #[serde(default = "default_shapes_dir")]
    pub shapes_dir: PathBuf,
    /// Shape names (file stems), in pair order; absent: every mesh file of `shapes_dir`, sorted.
    #[serde(default)]
    pub shapes: Option<Vec<String>>,
    /// Extension of the mesh files when `shapes` is given (default `off`).
    #[serde(default = "default_extension")]
    pub shape_extension: String,
    /// `unordered` (default), `ordered`, `{ list = [[source, target], …] }` or `{ nearest = k }`.
    #[serde(default)]
    pub pairs: PairChoice,
    /// Times of the poses, each in [0, 1] (default [0.25, 0.5, 0.75]).
    #[serde(default = "default_times")]
    pub times: Vec<f64>,
    /// Correspondences (default `model`).
    #[serde(default)]
    pub correspondence: CorrespondenceSpec,
    /// Interpolation of the written poses (default `model`).
    #[serde(default)]
    pub interpolation: Interpolation,
    /// Parameters of `arap` interpolation (`{ weight, max_iterations, tolerance }`, each
    /// optional; only with `interpolation = "arap"`).
    #[serde(default)]
    pub arap: Option<ArapOptions>,
    /// With `model` or `arap` interpolation, also measure linear interpolation of the same ΠY
    /// (metrics only; default true).
    #[serde(default = "default_true")]
    pub baseline: bool,
    /// Mesh formats of the poses (default `["ply"]`: binary, f32).
    #[serde(default = "default_formats")]
    pub formats: Vec<MeshFormat>,
    /// Sub-mesh resolution (default: the checkpoint's training resolution, else 2000).
    #[serde(default)]
    pub resolution: Option<usize>,
    /// IGR point clouds (off when absent).
    #[serde(default)]
    pub igr: Option<IgrSpec>,
    /// Test-time adaptation of the interpolator: before a pair's frames, `steps` Adam steps of
    /// the unsupervised loss (with `num_timesteps`, `lambda_arap`) on the pair itself tune a copy
    /// of Ψ on the network's own Π (`trainable = "interpolator"` is required: Φ, and so the
    /// correspondences, stay the checkpoint's). Off when absent.
    #[serde(default)]
    pub adapt: Option<AdaptConfig>,
    /// Output folder inside the run folder (default `augment`; `.` is the run folder itself).
    #[serde(default = "default_out")]
    pub out: PathBuf,
}

/// The label of a time in file names: four decimals (`t0.2500`).
pub fn time_label(t: f64) -> String {
    format!("t{t:.4}")
}

impl AugmentSpec {
    /// Validates the parameters into a stage.
    pub fn build(self) -> Result<AugmentStage, PipelineError> {
        let name = self.name.clone().unwrap_or_else(|| "augment".into());
        let invalid = |message: String| PipelineError::InvalidStage { stage: name.clone(), message };
        if !is_inside_relative(&self.out) {
            return Err(invalid(format!("out {:?} must be a folder inside the run folder", self.out)));
        }
        if self.times.is_empty() {
            return Err(invalid("times: give at least one time".into()));
        }
        if let Some(t) = self.times.iter().find(|t| !(0.0..=1.0).contains(*t)) {
            return Err(invalid(format!("time {t} is not in [0, 1]")));
        }
        let labels: BTreeSet<String> = self.times.iter().map(|&t| time_label(t)).collect();
        if labels.len() != self.times.len() {
            return Err(invalid("times must differ in their first four decimals".into()));
        }
        if self.formats.is_empty() {
            return Err(invalid("formats: give at least one mesh format".into()));
        }
        if matches!(self.pairs, PairChoice::Nearest(0)) {
            return Err(invalid("nearest: k must be at least 1".into()));
        }
        if self.resolution == Some(0) {
            return Err(invalid("resolution must be positive".into()));
        }
        if let Some(igr) = &self.igr {
            if igr.points == 0 {
                return Err(invalid("igr.points must be positive".into()));
            }
            let plain = |s: &str| !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c));
            if !plain(&igr.class) || igr.class.starts_with('.') {
                return Err(invalid(format!("igr.class {:?}: letters, digits, `_`, `-`, `.`", igr.class)));
            }
        }
        if let CorrespondenceSpec::Maps(m) = &self.correspondence {
            if !m.pattern.contains("{source") || !m.pattern.contains("{target") {
                return Err(invalid(format!("maps.pattern {:?} must hold {{source}} and {{target}}", m.pattern)));
            }
        }
        if let Some(a) = &self.adapt {
            a.validate().map_err(invalid)?;
            if a.trainable != Trainable::Interpolator || self.interpolation != Interpolation::Model {
                return Err(invalid(
                    "adapt tunes the interpolator: it needs trainable = \"interpolator\" and interpolation = \"model\" \
                     (a match stage's adapt tunes the correspondences)"
                        .into(),
                ));
            }
        }
        if let Some(a) = &self.arap {
            if self.interpolation != Interpolation::Arap {
                return Err(invalid("arap parameters are given but interpolation is not \"arap\"".into()));
            }
            a.validate().map_err(invalid)?;
        }
        check_shape_names(self.shapes.as_deref(), None).map_err(invalid)?;
        Ok(AugmentStage { name, spec: self })
    }

    /// True when the network is needed (and so the checkpoint read).
    pub fn uses_model(&self) -> bool {
        self.correspondence == CorrespondenceSpec::Model || self.interpolation == Interpolation::Model
    }

    /// The ARAP parameters a run uses (the defaults when `arap` is absent).
    pub fn arap_options(&self) -> ArapOptions {
        self.arap.unwrap_or_default()
    }
}

/// A validated `augment` stage.
#[derive(Debug, Clone)]
pub struct AugmentStage {
    name: String,
    spec: AugmentSpec,
}

/// One pose of a pair, as kept in the ledger and written to `poses.csv`.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct PoseRow {
    t: f64,
    interpolation: Interpolation,
    /// Pose files relative to `out` (empty for the baseline, which is not written).
    files: Vec<String>,
    vertices: usize,
    faces: usize,
    metrics: PoseMetrics,
}

/// What a finished item keeps in the ledger.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
enum ItemData {
    Pair { source: String, target: String, poses: Vec<PoseRow>, clouds: Vec<Cloud> },
    Original { shape: String, clouds: Vec<Cloud> },
}

/// An IGR cloud written by an item.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Cloud {
    instance: String,
    shape: String,
    center: [f64; 3],
}

/// What an item is.
#[derive(Debug, Clone, Copy)]
enum Work {
    Original(usize),
    Pair(usize, usize),
}

impl AugmentStage {
    fn out_rel(&self, rel: impl AsRef<Path>) -> PathBuf {
        let mut p: PathBuf =
            self.spec.out.components().filter(|c| !matches!(c, std::path::Component::CurDir)).collect();
        p.push(rel);
        p
    }

    fn shapes(&self, ctx: &StageContext) -> Result<Vec<ShapeFile>, PipelineError> {
        let s = &self.spec;
        ShapeSet { dir: &s.shapes_dir, names: s.shapes.as_deref(), extension: &s.shape_extension }.list(&self.name, ctx)
    }

    /// Pose file of a pair at time `t` in `format`, relative to `out`.
    fn pose_file(source: &str, target: &str, t: f64, format: MeshFormat) -> String {
        format!("poses/{source}/{source}_to_{target}_{}.{}", time_label(t), format.extension())
    }

    fn pose_name(source: &str, target: &str, t: f64) -> String {
        format!("{source}_to_{target}_{}", time_label(t))
    }

    fn cloud_file(igr: &IgrSpec, instance: &str, shape: &str) -> String {
        format!("igr/{}/{instance}/{shape}.npy", igr.class)
    }

    /// The work items and their pairs, from the shapes (reading them when `nearest` needs their
    /// descriptors; a shape that fails to load then has no pairs of its own).
    fn work(&self, ctx: &StageContext, shapes: &[ShapeFile]) -> Result<Vec<(String, Work)>, PipelineError> {
        use rayon::prelude::*;
        let names: Vec<String> = shapes.iter().map(|s| s.name.clone()).collect();
        let descriptors: Vec<Option<Vec<f64>>> = if self.spec.pairs.needs_descriptors() {
            let seed = derive_seed(ctx.seed, "d2");
            shapes
                .par_iter()
                .map(|s| crate::mesh::io::read_mesh(&s.path).ok().and_then(|m| d2_descriptor(&m, seed)))
                .collect()
        } else {
            Vec::new()
        };
        let pairs = self.spec.pairs.pairs(&names, &descriptors).map_err(|e| PipelineError::stage(&self.name, e))?;
        let mut work = Vec::new();
        if self.spec.igr.as_ref().is_some_and(|g| g.originals) {
            work.extend((0..shapes.len()).map(|k| (format!("original/{}", names[k]), Work::Original(k))));
        }
        work.extend(pairs.into_iter().map(|(s, t)| (format!("{}_to_{}", names[s], names[t]), Work::Pair(s, t))));
        Ok(work)
    }

    fn map_path(&self, ctx: &StageContext, source: &str, target: &str) -> Option<PathBuf> {
        match &self.spec.correspondence {
            CorrespondenceSpec::Maps(m) => Some(ctx.path(&m.dir).join(expand_pair_pattern(&m.pattern, source, target))),
            _ => None,
        }
    }
}

/// The resolution a run uses: the stage's, else the checkpoint's, else the default.
fn resolution_of(spec: &AugmentSpec, model: Option<&LoadedModel>) -> usize {
    crate::infer::resolution(spec.resolution, model.and_then(|m| m.meta.resolution))
}

impl Stage for AugmentStage {
    fn name(&self) -> &str {
        &self.name
    }
    fn kind(&self) -> &'static str {
        "augment"
    }
    fn params(&self) -> serde_json::Value {
        let s = &self.spec;
        let mut v = serde_json::json!({
            "checkpoint": s.uses_model().then(|| slash_path(&s.checkpoint)),
            "shapes_dir": slash_path(&s.shapes_dir),
            "shapes": s.shapes,
            "shape_extension": s.shape_extension,
            "pairs": s.pairs,
            "times": s.times,
            "correspondence": s.correspondence,
            "interpolation": s.interpolation,
            "baseline": s.baseline,
            "formats": s.formats,
            "resolution": s.resolution,
            "igr": s.igr,
            "out": slash_path(&s.out),
        });
        // Only present when set, so the key of a stage without adaptation is what it was before.
        if let Some(a) = &s.adapt {
            v["adapt"] = serde_json::json!(a);
        }
        if s.interpolation == Interpolation::Arap {
            v["arap"] = serde_json::json!(s.arap_options());
        }
        v
    }
    fn inputs(&self) -> Vec<PathBuf> {
        let s = &self.spec;
        let mut v = Vec::new();
        if s.uses_model() {
            v.push(s.checkpoint.clone());
        }
        v.extend(ShapeSet { dir: &s.shapes_dir, names: s.shapes.as_deref(), extension: &s.shape_extension }.inputs());
        if let CorrespondenceSpec::Maps(m) = &s.correspondence {
            v.push(m.dir.clone());
        }
        v
    }
    fn outputs(&self) -> Vec<PathBuf> {
        let mut v: Vec<PathBuf> =
            ["poses", POSES_CSV, FAILURES_CSV, SUMMARY_JSON].iter().map(|f| self.out_rel(f)).collect();
        if self.spec.igr.is_some() {
            v.push(self.out_rel("igr"));
        }
        v
    }

    fn dry_run_note(&self, ctx: &StageContext) -> Option<String> {
        let shapes = self.shapes(ctx).ok()?;
        let meshes: Vec<Option<crate::mesh::Mesh>> = {
            use rayon::prelude::*;
            shapes.par_iter().map(|s| crate::mesh::io::read_mesh(&s.path).ok()).collect()
        };
        let work = self.work(ctx, &shapes).ok()?;
        let (mut files, mut bytes) = (0u64, 0u64);
        let opts = WriteOptions::default();
        let npy = |points: usize| 128 + 24 * points as u64;
        let size_of: Vec<Vec<u64>> = meshes
            .iter()
            .map(|m| {
                m.as_ref().map_or_else(
                    || vec![0; self.spec.formats.len()],
                    |m| {
                        self.spec
                            .formats
                            .iter()
                            .map(|&f| crate::mesh::io::encode_mesh(m, f, &opts).len() as u64)
                            .collect()
                    },
                )
            })
            .collect();
        for (_, w) in &work {
            match *w {
                Work::Original(_) => {
                    files += 1;
                    bytes += npy(self.spec.igr.as_ref().map_or(0, |g| g.points));
                }
                Work::Pair(s, _) => {
                    let nt = self.spec.times.len() as u64;
                    files += nt * self.spec.formats.len() as u64;
                    bytes += nt * size_of[s].iter().sum::<u64>();
                    if let Some(g) = &self.spec.igr {
                        files += nt;
                        bytes += nt * npy(g.points);
                    }
                }
            }
        }
        let unread = meshes.iter().filter(|m| m.is_none()).count();
        let pairs = work.iter().filter(|(_, w)| matches!(w, Work::Pair(..))).count();
        let mut note = format!(
            "{pairs} pairs of {} shapes: {files} files, {:.1} MB (mesh sizes from the sources{})",
            shapes.len(),
            bytes as f64 / 1e6,
            if unread > 0 { format!("; {unread} shapes unreadable, counted as empty") } else { String::new() }
        );
        if self.spec.igr.is_some() {
            note.push_str(", plus the split and table files");
        }
        Some(note)
    }

    fn run(&self, ctx: &StageContext) -> Result<StageReport, PipelineError> {
        let spec = &self.spec;
        let ckpt = ctx.path(&spec.checkpoint);
        if spec.uses_model() && !ckpt.is_file() {
            return Err(PipelineError::MissingInput { stage: self.name.clone(), path: spec.checkpoint.clone() });
        }
        let shapes = self.shapes(ctx)?;
        let work = self.work(ctx, &shapes)?;
        if work.is_empty() {
            return Err(PipelineError::stage(&self.name, format!("no pairs among {} shapes", shapes.len())));
        }
        let ckpt_digest = if spec.uses_model() { Some(hash_file(&ckpt)?.1) } else { None };
        let digests: Vec<Option<String>> = {
            use rayon::prelude::*;
            shapes.par_iter().map(|s| hash_file(&s.path).ok().map(|(_, d)| d)).collect()
        };
        let items: Vec<Item> = work
            .iter()
            .map(|(id, w)| {
                let inputs = match *w {
                    Work::Original(k) => serde_json::json!({ "shape": digests[k] }),
                    Work::Pair(s, t) => {
                        let map = self
                            .map_path(ctx, &shapes[s].name, &shapes[t].name)
                            .map(|p| hash_file(&p).ok().map(|(_, d)| d));
                        serde_json::json!({
                            "checkpoint": ckpt_digest, "source": digests[s], "target": digests[t], "map": map,
                        })
                    }
                };
                Item { key: ctx.item_key(id, &inputs), id: id.clone() }
            })
            .collect();
        for dir in ["poses"].iter().chain(spec.igr.as_ref().map(|_| &"igr")) {
            let d = ctx.path(&self.out_rel(dir));
            std::fs::create_dir_all(&d).map_err(|e| PipelineError::io(&d, e))?;
        }

        // Loaded and prepared up front, in parallel over shapes, for the items this run will
        // probably do (selected, not recorded): a resumed run prepares only what is left. Not
        // lazily inside the items: Φ and the binding run parallel loops, and a rayon thread that
        // waits in one may steal another item that waits on the same lazy cell, its own.
        use rayon::prelude::*;
        let device = ctx.open_device()?;
        let ledger = ItemLedger::new(&ctx.run_dir, &ctx.stage);
        let pending: Vec<bool> = items
            .iter()
            .enumerate()
            .map(|(i, it)| {
                ctx.shard.is_none_or(|s| s.contains(i)) && (ctx.force || !ledger.has_record(&it.id, &it.key))
            })
            .collect();
        let (mut need_mesh, mut need_shape) = (vec![false; shapes.len()], vec![false; shapes.len()]);
        for ((_, w), _) in work.iter().zip(&pending).filter(|(_, &p)| p) {
            match *w {
                Work::Original(k) => need_mesh[k] = true,
                Work::Pair(s, t) => {
                    for k in [s, t] {
                        need_mesh[k] = true;
                        need_shape[k] = true;
                    }
                }
            }
        }
        // The model: loaded now when a pending pair needs it, else on first use (an item redone
        // because its outputs were damaged). Loading runs no parallel loop, so a lazy cell is safe.
        let model: std::sync::OnceLock<Result<LoadedModel, String>> = std::sync::OnceLock::new();
        let load = || -> Result<Option<&LoadedModel>, BoxError> {
            if !spec.uses_model() {
                return Ok(None);
            }
            let m = model.get_or_init(|| load_model(&ckpt, &device).map_err(|e| format!("{}: {e}", ckpt.display())));
            m.as_ref().map(Some).map_err(|e| e.clone().into())
        };
        if need_shape.iter().any(|&b| b) {
            let _ = load();
        }
        let read = |k: usize| -> Result<crate::mesh::Mesh, String> {
            crate::mesh::io::read_mesh(&shapes[k].path).map_err(|e| e.to_string())
        };
        let meshes: Vec<Option<Result<crate::mesh::Mesh, String>>> =
            (0..shapes.len()).into_par_iter().map(|k| need_mesh[k].then(|| read(k))).collect();
        let prep = |k: usize, m: &crate::mesh::Mesh| -> Result<AugmentShape, String> {
            let s = &shapes[k];
            let loaded = load().map_err(|e| e.to_string())?;
            let res = resolution_of(spec, loaded);
            let phi = if spec.correspondence == CorrespondenceSpec::Model { loaded.map(|l| &l.model) } else { None };
            AugmentShape::new(&s.name, m, res, phi, &device).map_err(|e| format!("{}: {e}", s.path.display()))
        };
        let prepared: Vec<Option<Result<AugmentShape, String>>> = (0..shapes.len())
            .into_par_iter()
            .map(|k| match &meshes[k] {
                Some(Ok(m)) if need_shape[k] => Some(prep(k, m)),
                Some(Err(e)) if need_shape[k] => Some(Err(e.clone())),
                _ => None,
            })
            .collect();
        // An item found recorded above whose outputs then turn out damaged is redone with its
        // own copy of what it needs (rare: no sharing needed).
        enum Held<'a, T> {
            Shared(&'a T),
            Own(T),
        }
        impl<T> std::ops::Deref for Held<'_, T> {
            type Target = T;
            fn deref(&self) -> &T {
                match self {
                    Held::Shared(t) => t,
                    Held::Own(t) => t,
                }
            }
        }
        let mesh = |k: usize| -> Result<Held<'_, crate::mesh::Mesh>, BoxError> {
            match &meshes[k] {
                Some(Ok(m)) => Ok(Held::Shared(m)),
                Some(Err(e)) => Err(e.clone().into()),
                None => Ok(Held::Own(read(k)?)),
            }
        };
        let prepare = |k: usize| -> Result<Held<'_, AugmentShape>, BoxError> {
            match &prepared[k] {
                Some(Ok(p)) => Ok(Held::Shared(p)),
                Some(Err(e)) => Err(e.clone().into()),
                None => Ok(Held::Own(prep(k, &*mesh(k)?)?)),
            }
        };
        let write_opts = WriteOptions::default();

        let write_cloud = |mesh: &crate::mesh::Mesh,
                           igr: &IgrSpec,
                           instance: &str,
                           shape: &str|
         -> Result<(PathBuf, Cloud), BoxError> {
            let rel = self.out_rel(Self::cloud_file(igr, instance, shape));
            let seed = derive_seed(ctx.seed, &format!("igr/{instance}/{shape}"));
            let cloud =
                igr_cloud(mesh, igr.points, seed).ok_or_else(|| format!("{shape}: the mesh has no area to sample"))?;
            crate::atomic::write_atomic(&ctx.path(&rel), &encode_npy(&cloud)?)?;
            Ok((rel, Cloud { instance: instance.into(), shape: shape.into(), center: cloud.center }))
        };

        let summary = for_each_item(&ctx.item_run(), &items, |i, _| -> Result<ItemOutput, BoxError> {
            match work[i].1 {
                Work::Original(k) => {
                    let igr = spec.igr.as_ref().ok_or("no igr export")?;
                    let m = mesh(k).map_err(|e| format!("{}: {e}", shapes[k].path.display()))?;
                    let (rel, cloud) = write_cloud(&m, igr, &shapes[k].name, &shapes[k].name)?;
                    let data = ItemData::Original { shape: shapes[k].name.clone(), clouds: vec![cloud] };
                    Ok(ItemOutput { files: vec![rel], data: serde_json::to_value(&data)? })
                }
                Work::Pair(si, ti) => {
                    let loaded = load()?;
                    let (s, t) = (prepare(si)?, prepare(ti)?);
                    let (s, t): (&AugmentShape, &AugmentShape) = (&s, &t);
                    let map_storage;
                    let c = match &spec.correspondence {
                        CorrespondenceSpec::Model => Correspondence::Model(&loaded.ok_or("no model")?.model),
                        CorrespondenceSpec::SharedTopology => Correspondence::SharedTopology,
                        CorrespondenceSpec::Maps(m) => {
                            let path = self.map_path(ctx, s.name(), t.name()).ok_or("no map path")?;
                            let base = if m.one_based { IndexBase::One } else { IndexBase::Zero };
                            map_storage = crate::mesh::io::read_point_map(&path, base)?;
                            Correspondence::Map(&map_storage)
                        }
                    };
                    let in_map = |e: crate::augment::AugmentError| match self.map_path(ctx, s.name(), t.name()) {
                        Some(map) => format!("{}: {e}", map.display()),
                        None => e.to_string(),
                    };
                    let pi_y = target_on_source(c, s, t).map_err(in_map)?;
                    // Only ARAP fits the full mesh; the others move the sub-mesh.
                    let full = match spec.interpolation {
                        Interpolation::Arap => full_targets(c, s, t).map_err(in_map)?,
                        _ => None,
                    };
                    let adapted = match (&spec.adapt, loaded) {
                        (Some(a), Some(l)) if a.steps > 0 => {
                            let (xs, ys) = (
                                adapt_sample_without_distances(&s.prepared),
                                adapt_sample_without_distances(&t.prepared),
                            );
                            Some(adapt_to_pair(l, &xs, &ys, a, &device)?)
                        }
                        _ => None,
                    };
                    let net = adapted.as_ref().or(loaded.map(|l| &l.model));
                    let mut files = Vec::new();
                    let mut poses_of_pair = Vec::new();
                    let mut clouds = Vec::new();
                    let arap = spec.arap_options();
                    let made = poses(spec.interpolation, net, &arap, s, &pi_y, full.as_deref(), &spec.times)?;
                    for (&time, made) in spec.times.iter().zip(made) {
                        let (pose, d) = (made.mesh, made.sub_displacement);
                        let mut pose_files = Vec::new();
                        for &f in &spec.formats {
                            let name = Self::pose_file(s.name(), t.name(), time, f);
                            let rel = self.out_rel(&name);
                            crate::mesh::io::write_mesh_with(&ctx.path(&rel), &pose, &write_opts)?;
                            files.push(rel);
                            pose_files.push(name);
                        }
                        if let Some(igr) = &spec.igr {
                            let (rel, cloud) =
                                write_cloud(&pose, igr, s.name(), &Self::pose_name(s.name(), t.name(), time))?;
                            files.push(rel);
                            clouds.push(cloud);
                        }
                        poses_of_pair.push(PoseRow {
                            t: time,
                            interpolation: spec.interpolation,
                            files: pose_files,
                            vertices: pose.n_vertices(),
                            faces: pose.n_faces(),
                            metrics: pose_metrics(s, t, &pose, &d, time),
                        });
                    }
                    if spec.baseline && spec.interpolation != Interpolation::Linear {
                        let lin = poses(Interpolation::Linear, None, &arap, s, &pi_y, None, &spec.times)?;
                        for (&time, made) in spec.times.iter().zip(lin) {
                            let pose = made.mesh;
                            poses_of_pair.push(PoseRow {
                                t: time,
                                interpolation: Interpolation::Linear,
                                files: Vec::new(),
                                vertices: pose.n_vertices(),
                                faces: pose.n_faces(),
                                metrics: pose_metrics(s, t, &pose, &made.sub_displacement, time),
                            });
                        }
                    }
                    let data = ItemData::Pair {
                        source: s.name().into(),
                        target: t.name().into(),
                        poses: poses_of_pair,
                        clouds,
                    };
                    Ok(ItemOutput { files, data: serde_json::to_value(&data)? })
                }
            }
        })?;

        let combined = self.write_tables(ctx, &summary.records, &summary.failures)?;
        if ctx.shard.is_none() {
            let mut keep: BTreeSet<PathBuf> =
                summary.records.iter().flat_map(|r| r.outputs.iter().map(|f| ctx.path(Path::new(&f.path)))).collect();
            keep.extend(combined.iter().map(|p| ctx.path(p)));
            remove_stale(&ctx.path(&self.out_rel("poses")), &keep)?;
            if spec.igr.is_some() {
                remove_stale(&ctx.path(&self.out_rel("igr")), &keep)?;
            }
        }
        let pairs = work.iter().filter(|(_, w)| matches!(w, Work::Pair(..))).count();
        if summary.counts.selected > 0 && summary.failures.len() == summary.counts.selected {
            return Err(PipelineError::stage(
                &self.name,
                format!("every item failed; first: {}: {}", summary.failures[0].item, summary.failures[0].error),
            ));
        }
        let c = &summary.counts;
        Ok(StageReport {
            items: Some(c.clone()),
            failures: summary.failures.clone(),
            partial_shard: ctx.shard.is_some_and(|s| s.count > 1),
            summary: serde_json::json!({
                "shapes": shapes.len(), "pairs": pairs, "items": c.selected, "done": c.done, "reused": c.reused,
                "failed": c.failed,
                "resolution": model.get().and_then(|r| r.as_ref().ok()).map(|m| resolution_of(spec, Some(m))),
            })
            .into(),
        })
    }
}

impl AugmentStage {
    /// Writes `poses.csv`, `failures.csv`, `summary.json` and the IGR splits from the records
    /// (of this shard only in a sharded run: the unsharded run rewrites them whole). Returns their
    /// paths relative to the run folder.
    fn write_tables(
        &self,
        ctx: &StageContext,
        records: &[ItemRecord],
        failures: &[crate::pipeline::item::ItemFailure],
    ) -> Result<Vec<PathBuf>, PipelineError> {
        let data: Vec<ItemData> = records
            .iter()
            .map(|r| serde_json::from_value(r.data.clone()))
            .collect::<Result<_, _>>()
            .map_err(|e| PipelineError::stage(&self.name, format!("ledger record: {e}")))?;
        let mut written = Vec::new();
        let mut write = |name: &str, bytes: Vec<u8>| -> Result<(), PipelineError> {
            let rel = self.out_rel(name);
            let p = ctx.path(&rel);
            crate::atomic::write_atomic(&p, &bytes).map_err(|e| PipelineError::io(&p, e))?;
            written.push(rel);
            Ok(())
        };
        let corr = self.spec.correspondence.label();
        let csv_err = |e: csv::Error| PipelineError::stage(&self.name, format!("table: {e}"));
        let mut rows = Vec::new();
        // Per interpolation and time: the values for summary.json.
        let mut stats: BTreeMap<(String, String), Vec<PoseMetrics>> = BTreeMap::new();
        for d in &data {
            if let ItemData::Pair { source, target, poses, .. } = d {
                for p in poses {
                    let m = &p.metrics;
                    rows.push(PoseRecord {
                        source: source.clone(),
                        target: target.clone(),
                        t: p.t,
                        interpolation: p.interpolation.label().into(),
                        correspondence: corr.into(),
                        vertices: p.vertices,
                        faces: p.faces,
                        conformal_distortion: defined(m.conformal_distortion),
                        conformal_distortion_sub: m.conformal_distortion_sub,
                        mips: defined(m.mips),
                        volume_ratio: defined(m.volume_ratio),
                        chamfer_to_target: m.chamfer_to_target.and_then(defined),
                        chamfer_x1_to_y: m.chamfer_x1_to_y.and_then(defined),
                        file: p.files.first().cloned().unwrap_or_default(),
                    });
                    stats.entry((p.interpolation.label().into(), format!("{:.4}", p.t))).or_default().push(*m);
                }
            }
        }
        write(POSES_CSV, poses_csv(&rows).map_err(csv_err)?)?;

        let mut f = csv::Writer::from_writer(Vec::new());
        f.write_record(["item", "error"]).map_err(csv_err)?;
        for x in failures {
            f.write_record([x.item.as_str(), x.error.as_str()]).map_err(csv_err)?;
        }
        write(FAILURES_CSV, f.into_inner().map_err(|e| PipelineError::stage(&self.name, e.to_string()))?)?;

        let mean = |v: &[f64]| {
            let f: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
            (!f.is_empty()).then(|| f.iter().sum::<f64>() / f.len() as f64)
        };
        let groups: Vec<serde_json::Value> = stats
            .iter()
            .map(|((interp, t), ms)| {
                let pick = |g: fn(&PoseMetrics) -> f64| ms.iter().map(g).collect::<Vec<f64>>();
                let chamfer: Vec<f64> = ms.iter().filter_map(|m| m.chamfer_to_target).collect();
                serde_json::json!({
                    "interpolation": interp, "t": t.parse::<f64>().unwrap_or(f64::NAN), "poses": ms.len(),
                    "conformal_distortion_mean": mean(&pick(|m| m.conformal_distortion)),
                    "conformal_distortion_sub_mean":
                        mean(&ms.iter().filter_map(|m| m.conformal_distortion_sub).collect::<Vec<f64>>()),
                    "mips_mean": mean(&pick(|m| m.mips)),
                    "volume_ratio_mean": mean(&pick(|m| m.volume_ratio)),
                    "chamfer_to_target_mean": mean(&chamfer),
                    "chamfer_x1_to_y_mean":
                        mean(&ms.iter().filter_map(|m| m.chamfer_x1_to_y).collect::<Vec<f64>>()),
                })
            })
            .collect();
        let pairs = data.iter().filter(|d| matches!(d, ItemData::Pair { .. })).count();
        let summary = serde_json::json!({
            "correspondence": corr,
            "interpolation": self.spec.interpolation.label(),
            "times": self.spec.times,
            "pairs_done": pairs,
            "items_failed": failures.len(),
            "complete": ctx.shard.is_none_or(|s| s.count == 1),
            "by_interpolation_and_time": groups,
            "failures": failures.iter().map(|x| serde_json::json!({"item": x.item, "error": x.error})).collect::<Vec<_>>(),
        });
        write(SUMMARY_JSON, pretty(&summary)?)?;

        if let Some(igr) = &self.spec.igr {
            let (mut originals, mut augmented, mut all) =
                (IgrSplit::default(), IgrSplit::default(), IgrSplit::default());
            let mut centers = serde_json::Map::new();
            for d in &data {
                let (clouds, split) = match d {
                    ItemData::Original { clouds, .. } => (clouds, &mut originals),
                    ItemData::Pair { clouds, .. } => (clouds, &mut augmented),
                };
                for c in clouds {
                    split.add(&igr.dataset, &igr.class, &c.instance, &c.shape);
                    all.add(&igr.dataset, &igr.class, &c.instance, &c.shape);
                    centers.insert(format!("{}/{}/{}", igr.class, c.instance, c.shape), serde_json::json!(c.center));
                }
            }
            write("igr/split_originals.json", pretty(&originals.to_json())?)?;
            write("igr/split_augmented.json", pretty(&augmented.to_json())?)?;
            write("igr/split_all.json", pretty(&all.to_json())?)?;
            write("igr/centers.json", pretty(&serde_json::Value::Object(centers))?)?;
        }
        Ok(written)
    }
}

fn pretty(v: &serde_json::Value) -> Result<Vec<u8>, PipelineError> {
    let mut b = serde_json::to_vec_pretty(v).map_err(|e| PipelineError::io(Path::new("summary"), e.into()))?;
    b.push(b'\n');
    Ok(b)
}

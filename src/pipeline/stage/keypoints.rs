//! `keypoints` stage: SHREC'20-style keypoint files (`<out>/<shape>.txt`, `keypoint_id
//! vertex_index` lines, [`crate::eval::keypoints`]) derived from template correspondences, for
//! the evaluation's `ground_truth = { kind = "keypoints" }`. docs/keypoints.md.
//!
//! The derivation is [`crate::eval::template_keypoints`]: `count` template points farthest-point
//! sampled on the first readable shape become the keypoint ids of every shape, then a fraction
//! `missing` of the (shape, id) annotations is dropped with the stage seed, never leaving a pair
//! with fewer than three shared keypoints. Shapes are ledger items keyed by their mesh, their
//! template file and the keypoints they get. A shape whose mesh or template file is missing or
//! broken (an index out of range, a length unlike the other shapes') fails alone, with a one-line
//! error naming the file; the others are derived without it.

use std::collections::BTreeSet;
use std::path::{Component, Path, PathBuf};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::eval::keypoints::Keypoints;
use crate::eval::template_keypoints::{common_length, derive_keypoints, TemplateShape, MIN_SHARED};
use crate::eval::EvalError;
use crate::mesh::io::IndexBase;
use crate::pipeline::error::BoxError;
use crate::pipeline::hash::{hash_file, slash_path};
use crate::pipeline::item::{for_each_item, Item, ItemOutput};
use crate::pipeline::stage::shape_files::{
    check_out_folder, check_shape_names, default_extension, default_shapes_dir, remove_stale, ShapeSet,
};
use crate::pipeline::stage::{Stage, StageContext, StageReport};
use crate::pipeline::PipelineError;

fn default_out() -> PathBuf {
    PathBuf::from("keypoints")
}
fn default_vts() -> String {
    "vts".into()
}

/// Extension of the keypoint files written.
pub const KEYPOINT_EXTENSION: &str = "txt";

/// The template correspondences: `<dir>/<shape>.<extension>`, one vertex per template point.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TemplateSpec {
    /// Folder of the template files.
    pub dir: PathBuf,
    /// Their extension (default `vts`).
    #[serde(default = "default_vts")]
    pub extension: String,
    /// Indices count from 1 (SMAL_r; default: from 0, FAUST_r).
    #[serde(default)]
    pub one_based: bool,
}

/// Parameters of a `keypoints` stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KeypointsSpec {
    /// Stage name (default `keypoints`).
    #[serde(default)]
    pub name: Option<String>,
    /// Folder of the meshes (default `shapes`).
    #[serde(default = "default_shapes_dir")]
    pub shapes_dir: PathBuf,
    /// Shape names (file stems); absent: every mesh file of `shapes_dir`, sorted.
    #[serde(default)]
    pub shapes: Option<Vec<String>>,
    /// Extension of the mesh files when `shapes` is given (default `off`).
    #[serde(default = "default_extension")]
    pub shape_extension: String,
    /// Where the template correspondences are.
    pub template: TemplateSpec,
    /// Number of keypoint ids (≥ 3).
    pub count: usize,
    /// Fraction of the (shape, id) annotations to drop, in [0, 1) (default 0).
    #[serde(default)]
    pub missing: f64,
    /// Output folder inside the run folder (default `keypoints`); owned by the stage.
    #[serde(default = "default_out")]
    pub out: PathBuf,
}

impl KeypointsSpec {
    /// Validates the parameters into a stage.
    pub fn build(self) -> Result<KeypointsStage, PipelineError> {
        let name = self.name.clone().unwrap_or_else(|| "keypoints".into());
        let invalid = |message: String| PipelineError::InvalidStage { stage: name.clone(), message };
        check_out_folder(&self.out).map_err(invalid)?;
        if self.count < MIN_SHARED {
            return Err(invalid(format!("count {} must be at least {MIN_SHARED}", self.count)));
        }
        if !(0.0..1.0).contains(&self.missing) {
            return Err(invalid(format!("missing {} must be in [0, 1)", self.missing)));
        }
        check_shape_names(self.shapes.as_deref(), None).map_err(invalid)?;
        Ok(KeypointsStage { name, spec: self })
    }
}

/// A validated `keypoints` stage.
#[derive(Debug, Clone)]
pub struct KeypointsStage {
    name: String,
    spec: KeypointsSpec,
}

impl KeypointsStage {
    fn out_rel(&self, rel: impl AsRef<Path>) -> PathBuf {
        let mut p: PathBuf = self.spec.out.components().filter(|c| !matches!(c, Component::CurDir)).collect();
        p.push(rel);
        p
    }
}

/// One shape as loaded: its template points, or the one-line reason it fails.
type Loaded = Result<TemplateShape, String>;

impl Stage for KeypointsStage {
    fn name(&self) -> &str {
        &self.name
    }
    fn kind(&self) -> &'static str {
        "keypoints"
    }
    fn params(&self) -> serde_json::Value {
        let s = &self.spec;
        serde_json::json!({
            "shapes_dir": slash_path(&s.shapes_dir),
            "shapes": s.shapes,
            "shape_extension": s.shape_extension,
            "template": {
                "dir": slash_path(&s.template.dir),
                "extension": s.template.extension,
                "one_based": s.template.one_based,
            },
            "count": s.count,
            "missing": s.missing,
            "out": slash_path(&s.out),
        })
    }
    /// The meshes, and the template folder: a missing template file fails its shape only, so
    /// the folder (which must exist) is the dependency.
    fn inputs(&self) -> Vec<PathBuf> {
        let s = &self.spec;
        let mut v = ShapeSet { dir: &s.shapes_dir, names: s.shapes.as_deref(), extension: &s.shape_extension }.inputs();
        v.push(s.template.dir.clone());
        v
    }
    fn outputs(&self) -> Vec<PathBuf> {
        vec![self.spec.out.clone()]
    }

    fn run(&self, ctx: &StageContext) -> Result<StageReport, PipelineError> {
        let spec = &self.spec;
        let shapes =
            ShapeSet { dir: &spec.shapes_dir, names: spec.shapes.as_deref(), extension: &spec.shape_extension }
                .list(&self.name, ctx)?;
        if shapes.is_empty() {
            return Err(PipelineError::stage(&self.name, format!("no mesh in {}", spec.shapes_dir.display())));
        }
        let template_dir = ctx.path(&spec.template.dir);
        if !template_dir.is_dir() {
            return Err(PipelineError::MissingInput { stage: self.name.clone(), path: spec.template.dir.clone() });
        }
        let base = if spec.template.one_based { IndexBase::One } else { IndexBase::Zero };
        let vts_of = |name: &str| template_dir.join(format!("{name}.{}", spec.template.extension));

        // Every shape, read and checked in parallel; then the template length most shapes have.
        let mut loaded: Vec<Loaded> = shapes
            .par_iter()
            .map(|s| TemplateShape::read(&s.path, &vts_of(&s.name), base).map_err(|e| e.to_string()))
            .collect();
        let expected = common_length(loaded.iter().flatten().map(TemplateShape::len));
        for (s, l) in shapes.iter().zip(&mut loaded) {
            if let (Ok(t), Some(expected)) = (&*l, expected) {
                if t.len() != expected {
                    let e = EvalError::TemplatePointCount { path: vts_of(&s.name), expected, got: t.len() };
                    *l = Err(e.to_string());
                }
            }
        }
        let ok: Vec<usize> = (0..shapes.len()).filter(|&i| loaded[i].is_ok()).collect();
        let Some(&reference) = ok.first() else {
            let first = loaded.iter().find_map(|l| l.as_ref().err()).cloned().unwrap_or_default();
            return Err(PipelineError::stage(&self.name, format!("every shape failed; first: {first}")));
        };
        let usable: Vec<(&str, &TemplateShape)> =
            ok.iter().filter_map(|&i| Some((shapes[i].name.as_str(), loaded[i].as_ref().ok()?))).collect();
        let derived = derive_keypoints(&usable, 0, spec.count, spec.missing, ctx.seed)
            .map_err(|e| PipelineError::stage(&self.name, e))?;
        // `derived.keypoints` holds the usable shapes in order.
        let mut next = derived.keypoints.iter();
        let per_shape: Vec<Result<&Keypoints, String>> = loaded
            .iter()
            .map(|l| match l {
                Ok(_) => next.next().ok_or_else(|| "no keypoints derived".to_string()),
                Err(e) => Err(e.clone()),
            })
            .collect();

        let digest = |p: &Path| hash_file(p).ok().map(|(_, d)| d);
        let items: Vec<Item> = shapes
            .iter()
            .zip(&per_shape)
            .map(|(s, kp)| {
                let id = slash_path(&self.out_rel(format!("{}.{KEYPOINT_EXTENSION}", s.name)));
                let result = match kp {
                    Ok(k) => serde_json::json!(k.iter().collect::<Vec<_>>()),
                    Err(e) => serde_json::json!({ "error": e }),
                };
                let inputs = serde_json::json!({
                    "mesh": digest(&s.path), "template": digest(&vts_of(&s.name)), "keypoints": result,
                });
                Item { key: ctx.item_key(&id, &inputs), id }
            })
            .collect();
        let summary = for_each_item(&ctx.item_run(), &items, |i, item| -> Result<ItemOutput, BoxError> {
            let kp = per_shape[i].as_ref().map_err(|e| BoxError::from(e.clone()))?;
            let rel = PathBuf::from(&item.id);
            kp.write(&ctx.path(&rel))?;
            let data = serde_json::json!({ "shape": shapes[i].name, "keypoints": kp.len() });
            Ok(ItemOutput { files: vec![rel], data })
        })?;
        if ctx.shard.is_none() {
            let keep: BTreeSet<PathBuf> =
                summary.records.iter().flat_map(|r| r.outputs.iter().map(|f| ctx.path(Path::new(&f.path)))).collect();
            remove_stale(&ctx.path(&spec.out), &keep)?;
        }

        let d = &derived.drops;
        let annotations = usable.len() * derived.ids.len();
        let min_shared = (0..usable.len())
            .flat_map(|a| (a + 1..usable.len()).map(move |b| (a, b)))
            .map(|(a, b)| derived.keypoints[a].shared_with(&derived.keypoints[b]).0.len())
            .min();
        if d.n_dropped() < d.requested {
            tracing::warn!(
                "{}: dropped {} of the {} annotations asked for: {} more would leave a pair with fewer than {MIN_SHARED} shared keypoints",
                self.name,
                d.n_dropped(),
                d.requested,
                d.requested - d.n_dropped()
            );
        }
        let c = &summary.counts;
        tracing::info!(
            "{}: {} keypoint files ({} reused, {} failed), {} ids, {} of {annotations} annotations dropped",
            self.name,
            c.done + c.reused,
            c.reused,
            c.failed,
            derived.ids.len(),
            d.n_dropped()
        );
        Ok(StageReport {
            items: Some(c.clone()),
            failures: summary.failures.clone(),
            partial_shard: ctx.shard.is_some_and(|s| s.count > 1),
            summary: serde_json::json!({
                "shapes": shapes.len(),
                "usable_shapes": usable.len(),
                "reference": shapes[reference].name,
                "template_points": expected,
                "template_ids": derived.ids,
                "annotations": annotations,
                "missing": spec.missing,
                "dropped_requested": d.requested,
                "dropped": d.n_dropped(),
                "refused": d.refused,
                "min_shared_per_pair": min_shared,
            })
            .into(),
        })
    }
}

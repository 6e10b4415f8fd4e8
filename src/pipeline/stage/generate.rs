//! `generate` stage: a collection of posed figures from `crate::shapes`, one mesh file per shape,
//! seeded by the stage seed. Each shape is an item of the ledger, so an interrupted run only
//! writes the shapes still missing.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::geometry::{rotate_about_axis, Axis};
use crate::mesh::io::MeshFormat;
use crate::mesh::Mesh;
use crate::pipeline::error::BoxError;
use crate::pipeline::hash::{is_inside_relative, slash_path};
use crate::pipeline::item::{for_each_item, Item, ItemOutput};
use crate::pipeline::stage::{Stage, StageContext, StageReport};
use crate::pipeline::PipelineError;
use crate::shapes::{FigureKind, GenerateConfig, GeneratedShape};

fn default_format() -> MeshFormat {
    MeshFormat::Off
}

fn default_out() -> PathBuf {
    PathBuf::from("shapes")
}

/// Parameters of a `generate` stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GenerateSpec {
    /// Stage name (default `generate`).
    #[serde(default)]
    pub name: Option<String>,
    /// Which figure to generate.
    pub figure: FigureKind,
    /// Number of posed shapes (≥ 1).
    pub count: usize,
    /// File format (default `off`).
    #[serde(default = "default_format")]
    pub format: MeshFormat,
    /// Output folder, relative to the run folder (default `shapes`); owned by the stage: files
    /// in it that the stage did not write are removed.
    #[serde(default = "default_out")]
    pub out: PathBuf,
    /// Turn every shape by its own random angle, uniform in [0, 2π), about this axis (the
    /// figures stand on y): a collection in which 3-D nearest neighbours cannot find the
    /// correspondence and a method has to use the shapes themselves. Angles from the stage seed.
    #[serde(default)]
    pub random_rotation: Option<Axis>,
}

impl GenerateSpec {
    /// Validates the parameters into a stage.
    pub fn build(self) -> Result<GenerateStage, PipelineError> {
        let name = self.name.clone().unwrap_or_else(|| "generate".into());
        let invalid = |message: String| PipelineError::InvalidStage { stage: name.clone(), message };
        if self.count == 0 {
            return Err(invalid("count must be at least 1".into()));
        }
        if !is_inside_relative(&self.out) {
            return Err(invalid(format!("out {:?} must be a relative path inside the run folder", self.out)));
        }
        Ok(GenerateStage { name, spec: self })
    }
}

/// A validated `generate` stage.
#[derive(Debug, Clone)]
pub struct GenerateStage {
    name: String,
    spec: GenerateSpec,
}

impl Stage for GenerateStage {
    fn name(&self) -> &str {
        &self.name
    }
    fn kind(&self) -> &'static str {
        "generate"
    }
    fn params(&self) -> serde_json::Value {
        let mut p = serde_json::json!({
            "figure": self.spec.figure,
            "count": self.spec.count,
            "format": self.spec.format,
            "out": slash_path(&self.spec.out),
        });
        // Only when set: collections generated before the option keep their cache keys.
        if let Some(a) = self.spec.random_rotation {
            p["random_rotation"] = serde_json::json!(a);
        }
        p
    }
    fn inputs(&self) -> Vec<PathBuf> {
        Vec::new()
    }
    fn outputs(&self) -> Vec<PathBuf> {
        vec![self.spec.out.clone()]
    }

    fn run(&self, ctx: &StageContext) -> Result<StageReport, PipelineError> {
        let cfg = GenerateConfig { kind: self.spec.figure, count: self.spec.count, seed: ctx.seed };
        let mut shapes = crate::shapes::generate(&cfg).map_err(|e| PipelineError::stage(&self.name, e))?;
        if let Some(axis) = self.spec.random_rotation {
            for (i, s) in shapes.iter_mut().enumerate() {
                let mut rng = crate::train::rng::derived_rng("generate.rotation", ctx.seed, &[i as u64]);
                let angle = rand::Rng::gen_range(&mut rng, 0.0..std::f64::consts::TAU);
                s.mesh = rotate_about_axis(&s.mesh, axis, angle).map_err(|e| PipelineError::stage(&self.name, e))?;
            }
        }
        let out_dir = ctx.path(&self.spec.out);
        std::fs::create_dir_all(&out_dir).map_err(|e| PipelineError::io(&out_dir, e))?;
        // The key holds the mesh content, so a changed generator never reuses a stale file.
        let items: Vec<Item> = shapes
            .iter()
            .map(|s| Item {
                id: s.name.clone(),
                key: ctx.item_key(&s.name, &serde_json::json!({ "mesh": mesh_digest(&s.mesh) })),
            })
            .collect();
        let summary = for_each_item(&ctx.item_run(), &items, |i, _| {
            let file = write_shape(&out_dir, &shapes[i], self.spec.format)?;
            let rel = self.spec.out.join(file.file_name().unwrap_or_default());
            Ok(ItemOutput { files: vec![rel], data: serde_json::Value::Null })
        })?;
        if ctx.shard.is_none() {
            let keep: BTreeSet<PathBuf> =
                shapes.iter().map(|s| out_dir.join(format!("{}.{}", s.name, self.spec.format.extension()))).collect();
            remove_other_files(&out_dir, &keep)?;
        }
        Ok(StageReport {
            items: Some(summary.counts.clone()),
            failures: summary.failures,
            partial_shard: ctx.shard.is_some_and(|s| s.count > 1),
            summary: serde_json::json!({ "shapes": shapes.len() }).into(),
        })
    }
}

/// Writes `shape` as `<dir>/<name>.<ext>` and returns the path.
pub fn write_shape(dir: &Path, shape: &GeneratedShape, format: MeshFormat) -> Result<PathBuf, BoxError> {
    let path = dir.join(format!("{}.{}", shape.name, format.extension()));
    crate::mesh::io::write_mesh(&path, &shape.mesh)?;
    Ok(path)
}

/// blake3 of the vertex coordinates and faces (little-endian), hex.
fn mesh_digest(mesh: &Mesh) -> String {
    let mut h = blake3::Hasher::new();
    for v in mesh.vertices() {
        for c in [v.x, v.y, v.z] {
            h.update(&c.to_le_bytes());
        }
    }
    for f in mesh.faces() {
        for k in f {
            h.update(&k.to_le_bytes());
        }
    }
    h.finalize().to_hex().to_string()
}

/// Removes the non-hidden files under `dir` that are not in `keep` (left over from a previous
/// run with other parameters), so the output folder holds exactly this run's shapes.
fn remove_other_files(dir: &Path, keep: &BTreeSet<PathBuf>) -> Result<(), PipelineError> {
    let walker = walkdir::WalkDir::new(dir)
        .into_iter()
        .filter_entry(|e| e.depth() == 0 || !e.file_name().to_string_lossy().starts_with('.'));
    for entry in walker {
        let entry = entry.map_err(|e| PipelineError::io(dir, e.into()))?;
        if entry.file_type().is_file() && !keep.contains(entry.path()) {
            tracing::debug!(path = %entry.path().display(), "removing stale output");
            std::fs::remove_file(entry.path()).map_err(|e| PipelineError::io(entry.path(), e))?;
        }
    }
    Ok(())
}

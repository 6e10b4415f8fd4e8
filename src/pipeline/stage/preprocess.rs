//! `preprocess` stage: one [`ShapeArtifact`] per input mesh (spec §1: normalise, decimate,
//! remeshings, geodesic matrix), written as `<out>/<stem>.safetensors`. Shapes are items of the
//! ledger, processed in parallel; a shape whose input bytes, parameters and seed are unchanged
//! is not redone, and a bad shape fails alone (named, one line) while the others go on.
//!
//! The `neuromorph preprocess` command runs the same code with the output folder as run folder.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Component, Path, PathBuf};
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::geometry::geodesic::GeodesicMethod;
use crate::mesh::io::MeshFormat;
use crate::mesh::Topology;
use crate::pipeline::error::BoxError;
use crate::pipeline::hash::{hash_file, is_inside_relative, slash_path};
use crate::pipeline::item::{for_each_item, Item, ItemOutput};
use crate::pipeline::stage::{Stage, StageContext, StageReport, StageSummary};
use crate::pipeline::PipelineError;
use crate::preprocess::{preprocess_file, PreprocessConfig, RemeshConfig};

/// File extension of the artifacts.
pub const ARTIFACT_EXTENSION: &str = "safetensors";

fn default_input() -> PathBuf {
    PathBuf::from("shapes")
}
fn default_out() -> PathBuf {
    PathBuf::from("preprocessed")
}
fn default_true() -> bool {
    true
}
fn default_target() -> usize {
    PreprocessConfig::default().target_vertices
}

/// Parameters of a `preprocess` stage: where the meshes are, where the artifacts go, and the
/// [`PreprocessConfig`] fields except the seed (which comes from the stage seed).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PreprocessSpec {
    /// Stage name (default `preprocess`).
    #[serde(default)]
    pub name: Option<String>,
    /// Folder of input meshes, relative to the run folder (an earlier stage's output) or
    /// absolute (outside data), walked recursively in sorted order (default `shapes`).
    #[serde(default = "default_input")]
    pub input: PathBuf,
    /// Globs on paths relative to `input`; empty: `.off`, `.obj`, `.ply` files.
    #[serde(default)]
    pub patterns: Vec<String>,
    /// Artifact folder, relative to the run folder (default `preprocessed`); owned by the
    /// stage: files in it that are not artifacts of this run are removed.
    #[serde(default = "default_out")]
    pub out: PathBuf,
    /// Official normalisation first (spec §1.1; default true).
    #[serde(default = "default_true")]
    pub normalize: bool,
    /// Sub-mesh vertices (default 2000).
    #[serde(default = "default_target")]
    pub target_vertices: usize,
    /// Random remeshings: `{ count = 64, r_min = 200, r_max = … }` (defaults 64, 200, sub-mesh size).
    #[serde(default)]
    pub remeshings: RemeshConfig,
    /// `fast_marching` (default) or `dijkstra`.
    #[serde(default)]
    pub geodesic: GeodesicMethod,
}

impl Default for PreprocessSpec {
    fn default() -> Self {
        let c = PreprocessConfig::default();
        Self {
            name: None,
            input: default_input(),
            patterns: Vec::new(),
            out: default_out(),
            normalize: c.normalize,
            target_vertices: c.target_vertices,
            remeshings: c.remeshings,
            geodesic: c.geodesic,
        }
    }
}

impl PreprocessSpec {
    /// The per-shape configuration before the shape's seed is set.
    pub fn config(&self) -> PreprocessConfig {
        PreprocessConfig {
            normalize: self.normalize,
            target_vertices: self.target_vertices,
            remeshings: self.remeshings,
            geodesic: self.geodesic,
            seed: 0,
        }
    }

    /// Validates the parameters into a stage that owns its `out` folder.
    pub fn build(self) -> Result<PreprocessStage, PipelineError> {
        let below = is_inside_relative(&self.out) && self.out.components().any(|c| matches!(c, Component::Normal(_)));
        if !below {
            let name = self.name.clone().unwrap_or_else(|| "preprocess".into());
            let message = format!("out {:?} must be a folder inside the run folder", self.out);
            return Err(PipelineError::InvalidStage { stage: name, message });
        }
        self.build_with(true)
    }

    /// Validates the parameters into a stage that writes its artifacts into `out` (which may be
    /// `.`, the run folder itself) and leaves every other file there alone: the command line,
    /// whose output folder belongs to the user.
    pub fn build_unowned(self) -> Result<PreprocessStage, PipelineError> {
        self.build_with(false)
    }

    fn build_with(self, own_out: bool) -> Result<PreprocessStage, PipelineError> {
        let name = self.name.clone().unwrap_or_else(|| "preprocess".into());
        let invalid = |message: String| PipelineError::InvalidStage { stage: name.clone(), message };
        if !is_inside_relative(&self.out) {
            return Err(invalid(format!("out {:?} must be a relative path inside the run folder", self.out)));
        }
        if self.input.as_os_str().is_empty() {
            return Err(invalid("input must not be empty".into()));
        }
        self.config().validate().map_err(invalid)?;
        let matcher = build_matcher(&self.patterns).map_err(invalid)?;
        Ok(PreprocessStage { name, spec: self, matcher, own_out, log_summary: own_out })
    }
}

fn build_matcher(patterns: &[String]) -> Result<Option<globset::GlobSet>, String> {
    if patterns.is_empty() {
        return Ok(None);
    }
    let mut b = globset::GlobSetBuilder::new();
    for p in patterns {
        b.add(globset::Glob::new(p).map_err(|e| format!("pattern {p:?}: {e}"))?);
    }
    b.build().map(Some).map_err(|e| format!("patterns: {e}"))
}

/// A validated `preprocess` stage.
#[derive(Debug, Clone)]
pub struct PreprocessStage {
    name: String,
    spec: PreprocessSpec,
    matcher: Option<globset::GlobSet>,
    /// Remove files in `out` that are not this run's artifacts (the pipeline stage owns its
    /// folder; the command line writes into a user folder and leaves other files alone).
    own_out: bool,
    /// Log the counts and the skipped shapes at the end (the command line prints its own).
    log_summary: bool,
}

/// One input mesh.
#[derive(Debug, Clone)]
struct Input {
    /// Path relative to the input folder, `/`-separated: the item id.
    rel: String,
    /// Full path.
    path: PathBuf,
    /// File stem: the artifact name.
    stem: String,
}

impl PreprocessStage {
    /// The stage's parameters.
    pub fn spec(&self) -> &PreprocessSpec {
        &self.spec
    }

    /// Matching mesh files under `dir`, sorted by relative path; hidden names are skipped (as
    /// in the input hashes of the runner), links to files are read through, links to folders are
    /// not walked, and a broken link is an input (it fails as a shape, named).
    fn list_inputs(&self, dir: &Path) -> Result<Vec<Input>, PipelineError> {
        let mut out = Vec::new();
        let walker = walkdir::WalkDir::new(dir)
            .sort_by_file_name()
            .into_iter()
            .filter_entry(|e| e.depth() == 0 || !e.file_name().to_string_lossy().starts_with('.'));
        for entry in walker {
            let entry = entry.map_err(|e| {
                let p = e.path().map(Path::to_path_buf).unwrap_or_else(|| dir.to_path_buf());
                PipelineError::io(p, e.into())
            })?;
            if matches!(crate::pipeline::hash::walked_kind(&entry), crate::pipeline::hash::WalkedKind::Other) {
                continue;
            }
            let rel = slash_path(entry.path().strip_prefix(dir).unwrap_or(entry.path()));
            let wanted = match &self.matcher {
                Some(m) => m.is_match(&rel),
                None => MeshFormat::from_path(entry.path()).is_some(),
            };
            if wanted {
                let stem = entry.path().file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
                out.push(Input { rel, path: entry.path().to_path_buf(), stem });
            }
        }
        out.sort_by(|a, b| a.rel.cmp(&b.rel));
        Ok(out)
    }

    /// Artifact path relative to the run folder.
    pub fn artifact_rel(&self, stem: &str) -> PathBuf {
        let mut p: PathBuf = self.spec.out.components().filter(|c| !matches!(c, Component::CurDir)).collect();
        p.push(format!("{stem}.{ARTIFACT_EXTENSION}"));
        p
    }
}

/// The seed of one shape: fixed by the stage seed and the shape name alone, so an artifact does
/// not depend on which other shapes are present, their order or the number of threads.
pub fn shape_seed(stage_seed: u64, shape: &str) -> u64 {
    crate::seed::hashed_seed(b"neuromorph shape seed\0", stage_seed, &[shape.as_bytes()])
}

/// Per-shape facts kept in the ledger and the summary.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
struct ShapeInfo {
    artifact: String,
    full_vertices: usize,
    vertices: usize,
    faces: usize,
    components: usize,
    remeshings: usize,
    seconds: f64,
    /// What was handled rather than refused (several components, fewer vertices than asked).
    #[serde(default)]
    notes: Vec<String>,
}

impl Stage for PreprocessStage {
    fn name(&self) -> &str {
        &self.name
    }
    fn kind(&self) -> &'static str {
        "preprocess"
    }
    fn params(&self) -> serde_json::Value {
        serde_json::json!({
            "input": slash_path(&self.spec.input),
            "patterns": self.spec.patterns,
            "out": slash_path(&self.spec.out),
            "normalize": self.spec.normalize,
            "target_vertices": self.spec.target_vertices,
            "remeshings": self.spec.remeshings,
            "geodesic": self.spec.geodesic,
        })
    }
    fn inputs(&self) -> Vec<PathBuf> {
        vec![self.spec.input.clone()]
    }
    fn outputs(&self) -> Vec<PathBuf> {
        vec![self.spec.out.clone()]
    }

    fn run(&self, ctx: &StageContext) -> Result<StageReport, PipelineError> {
        let in_dir = ctx.path(&self.spec.input);
        if !in_dir.is_dir() {
            return Err(PipelineError::MissingInput { stage: self.name.clone(), path: self.spec.input.clone() });
        }
        let inputs = self.list_inputs(&in_dir)?;
        if inputs.is_empty() {
            return Err(PipelineError::stage(
                &self.name,
                format!("no mesh files in {} (patterns: {:?})", in_dir.display(), self.spec.patterns),
            ));
        }
        let mut by_stem: BTreeMap<&str, &str> = BTreeMap::new();
        for i in &inputs {
            if let Some(other) = by_stem.insert(&i.stem, &i.rel) {
                return Err(PipelineError::stage(
                    &self.name,
                    format!("{other} and {} would both write {}.{ARTIFACT_EXTENSION}", i.rel, i.stem),
                ));
            }
        }
        let out_dir = ctx.path(&self.spec.out);
        std::fs::create_dir_all(&out_dir).map_err(|e| PipelineError::io(&out_dir, e))?;

        // Hash the inputs in parallel: the item key holds the file content, so an edited mesh
        // is redone and an unchanged one is not. A file that cannot be read (permissions, a
        // broken link) fails as its shape, below, not the stage.
        let sources: Vec<Result<String, String>> = {
            use rayon::prelude::*;
            inputs
                .par_iter()
                .map(|i| match hash_file(&i.path) {
                    Ok((_, digest)) => Ok(digest),
                    Err(PipelineError::Io { source, .. }) => {
                        let link = i.path.symlink_metadata().is_ok_and(|m| m.is_symlink());
                        Err(if link && !i.path.exists() {
                            format!("broken symbolic link: {source}")
                        } else {
                            source.to_string()
                        })
                    }
                    Err(e) => Err(crate::pipeline::error_chain(&e)),
                })
                .collect()
        };
        let items: Vec<Item> = inputs
            .iter()
            .zip(&sources)
            .map(|(i, source)| {
                let source = match source {
                    Ok(digest) => serde_json::json!(digest),
                    Err(e) => serde_json::json!({ "unreadable": e }),
                };
                Item { id: i.rel.clone(), key: ctx.item_key(&i.rel, &serde_json::json!({ "source": source })) }
            })
            .collect();
        let base = self.spec.config();
        let summary = for_each_item(&ctx.item_run(), &items, |k, _| -> Result<ItemOutput, BoxError> {
            let input = &inputs[k];
            let rel = self.artifact_rel(&input.stem);
            let path = ctx.path(&rel);
            if let Err(e) = &sources[k] {
                let _ = std::fs::remove_file(&path);
                return Err(format!("{}: {e}", input.path.display()).into());
            }
            let t0 = Instant::now();
            let cfg = PreprocessConfig { seed: shape_seed(ctx.seed, &input.stem), ..base.clone() };
            let result = preprocess_file(&input.path, &cfg).map_err(BoxError::from).and_then(|a| {
                check_area(&a)?;
                a.save(&path)?;
                Ok(a)
            });
            let artifact = match result {
                Ok(a) => a,
                Err(e) => {
                    // A failed shape has no artifact: an older one would not match these parameters.
                    let _ = std::fs::remove_file(&path);
                    let msg = crate::pipeline::error_chain(e.as_ref());
                    let shown = input.path.display().to_string();
                    // The chain is one line (a newline in the file name became a space).
                    let named = format!("{}: ", shown.replace(['\n', '\r'], " "));
                    let msg = msg.strip_prefix(&named).unwrap_or(&msg).to_string();
                    return Err(format!("{shown}: {msg}").into());
                }
            };
            let topo = Topology::of(&artifact.sub);
            let mut notes = Vec::new();
            if topo.n_components > 1 {
                notes.push(format!("{} components: geodesics are +inf between them", topo.n_components));
            }
            if artifact.sub.n_vertices() < cfg.target_vertices {
                notes.push(format!(
                    "{} vertices used, fewer than target_vertices = {}: kept whole",
                    artifact.sub.n_vertices(),
                    cfg.target_vertices
                ));
            }
            let info = ShapeInfo {
                artifact: slash_path(&rel),
                full_vertices: artifact.full_vertex_count,
                vertices: artifact.sub.n_vertices(),
                faces: artifact.sub.n_faces(),
                components: topo.n_components,
                remeshings: artifact.remeshings.len(),
                seconds: t0.elapsed().as_secs_f64(),
                notes,
            };
            for n in &info.notes {
                tracing::debug!(stage = %ctx.stage, "{}: {n}", input.path.display());
            }
            Ok(ItemOutput { files: vec![rel], data: serde_json::to_value(&info)? })
        })?;

        if ctx.shard.is_none() {
            let keep: BTreeSet<PathBuf> =
                summary.records.iter().flat_map(|r| r.outputs.iter().map(|f| ctx.path(Path::new(&f.path)))).collect();
            remove_stale(&out_dir, &keep, self.own_out)?;
        }
        if summary.counts.selected > 0 && summary.failures.len() == summary.counts.selected {
            return Err(PipelineError::stage(
                &self.name,
                format!("every shape failed; first: {}", summary.failures[0].error),
            ));
        }
        if self.log_summary {
            let c = &summary.counts;
            tracing::info!("{} shapes: {} done, {} up to date, {} skipped", c.selected, c.done, c.reused, c.failed);
            for f in &summary.failures {
                tracing::warn!("skipped {}", f.error);
            }
        }
        let handled: Vec<HandledShape> = summary
            .records
            .iter()
            .filter_map(|r| {
                let info: ShapeInfo = serde_json::from_value(r.data.clone()).ok()?;
                (!info.notes.is_empty()).then(|| HandledShape { shape: r.item.clone(), notes: info.notes })
            })
            .collect();
        let artifacts: Vec<String> =
            summary.records.iter().flat_map(|r| r.outputs.iter().map(|f| f.path.clone())).collect();
        let typed = PreprocessSummary {
            shapes: summary.counts.selected,
            ok: summary.records.len(),
            done: summary.counts.done,
            reused: summary.counts.reused,
            failed: summary
                .failures
                .iter()
                .map(|f| FailedShape { shape: f.item.clone(), error: f.error.clone() })
                .collect(),
            handled,
            artifacts,
        };
        Ok(StageReport {
            items: Some(summary.counts.clone()),
            failures: summary.failures.clone(),
            partial_shard: ctx.shard.is_some_and(|s| s.count > 1),
            summary: StageSummary::Preprocess(typed),
        })
    }
}

/// Refuses a sub-mesh without area (every face degenerate, e.g. collinear vertices): it has no
/// surface to take geodesics on, and normalisation could not scale it.
fn check_area(a: &crate::preprocess::ShapeArtifact) -> Result<(), BoxError> {
    let area = crate::geometry::total_area(&a.sub);
    let diag = crate::geometry::bounding_box(&a.sub).map_or(0.0, |b| b.diagonal());
    // Written so that a NaN area also counts as degenerate.
    let has_area = area > 1e-12 * diag * diag;
    if !has_area {
        return Err(format!("degenerate mesh: total area {area:e} (bounding-box diagonal {diag:e})").into());
    }
    Ok(())
}

/// What a `preprocess` stage reports (the `preprocess` command prints it).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PreprocessSummary {
    /// Shapes selected (this shard's).
    pub shapes: usize,
    /// Shapes with an artifact.
    pub ok: usize,
    /// Artifacts made now.
    pub done: usize,
    /// Artifacts found up to date.
    pub reused: usize,
    /// The shapes that failed.
    pub failed: Vec<FailedShape>,
    /// The shapes preprocessed with a note (several components, fewer vertices than asked).
    pub handled: Vec<HandledShape>,
    /// The artifacts, relative to the run folder.
    pub artifacts: Vec<String>,
}

/// A shape that failed, and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FailedShape {
    /// Item id of the shape.
    pub shape: String,
    /// The error.
    pub error: String,
}

/// A shape preprocessed with notes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HandledShape {
    /// Item id of the shape.
    pub shape: String,
    /// What was handled.
    pub notes: Vec<String>,
}

/// Removes artifacts (`*.safetensors`) not in `keep` (inputs gone or failed), and, when the
/// stage owns the folder, every other non-hidden file too.
fn remove_stale(dir: &Path, keep: &BTreeSet<PathBuf>, own: bool) -> Result<(), PipelineError> {
    let walker = walkdir::WalkDir::new(dir)
        .max_depth(if own { usize::MAX } else { 1 })
        .into_iter()
        .filter_entry(|e| e.depth() == 0 || !e.file_name().to_string_lossy().starts_with('.'));
    for entry in walker {
        let entry = entry.map_err(|e| PipelineError::io(dir, e.into()))?;
        let is_artifact = entry.path().extension().is_some_and(|e| e == ARTIFACT_EXTENSION);
        if entry.file_type().is_file() && (own || is_artifact) && !keep.contains(entry.path()) {
            tracing::debug!(path = %entry.path().display(), "removing stale output");
            std::fs::remove_file(entry.path()).map_err(|e| PipelineError::io(entry.path(), e))?;
        }
    }
    Ok(())
}

//! `evaluate` stage: geodesic errors of baselines and predicted maps ([`crate::eval`]), written
//! as `evaluation.json` for the `report` stage.
//!
//! The stage table holds the keys of an `[evaluate]` table ([`EvaluationConfig`]) next to `name`
//! and `out`. Its paths name earlier stages' outputs (run folder), data beside the pipeline file, or absolute files.
//! The declared inputs are the shape files, the ground-truth files and the folders of map files,
//! so a changed prediction re-runs the stage. The geodesic rows are cached outside the stage
//! outputs (default `.neuromorph/geodesic-cache` in the run folder): they depend on the meshes
//! only, so re-runs after a change of the maps skip the fast marches.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::eval::config::{GroundTruthConfig, MethodConfig};
use crate::eval::correspondence::expand_pair_pattern;
use crate::eval::EvaluationConfig;
use crate::pipeline::hash::{is_inside_relative, slash_path};
use crate::pipeline::item::{ItemCounts, ItemFailure};
use crate::pipeline::stage::{Stage, StageContext, StageReport};
use crate::pipeline::PipelineError;

/// Default geodesic cache folder, inside the run folder's state folder (never hashed as an output).
pub const DEFAULT_GEODESIC_CACHE: &str = ".neuromorph/geodesic-cache";
/// Default output file.
pub const DEFAULT_OUT: &str = "evaluation.json";

/// Parameters of an `evaluate` stage: `name`, `out` and the `[evaluate]` keys, in one table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "serde_json::Map<String, serde_json::Value>", into = "serde_json::Map<String, serde_json::Value>")]
pub struct EvaluateSpec {
    /// Stage name (default `evaluate`).
    pub name: Option<String>,
    /// Result file, relative to the run folder (default `evaluation.json`).
    pub out: PathBuf,
    /// The evaluation; paths as in [`crate::pipeline::paths`] (stage outputs in the run folder, data beside the pipeline file, or absolute).
    pub config: EvaluationConfig,
}

impl TryFrom<serde_json::Map<String, serde_json::Value>> for EvaluateSpec {
    type Error = String;
    fn try_from(mut table: serde_json::Map<String, serde_json::Value>) -> Result<Self, String> {
        let mut take_string = |key: &str| -> Result<Option<String>, String> {
            match table.remove(key) {
                None => Ok(None),
                Some(serde_json::Value::String(s)) => Ok(Some(s)),
                Some(other) => Err(format!("invalid type for `{key}`: {other}, expected a string")),
            }
        };
        let name = take_string("name")?;
        let out = take_string("out")?.map_or_else(|| PathBuf::from(DEFAULT_OUT), PathBuf::from);
        // serde_json keeps `deny_unknown_fields` of the config (a flattened struct would not).
        let config: EvaluationConfig =
            serde_json::from_value(serde_json::Value::Object(table)).map_err(|e| e.to_string())?;
        Ok(Self { name, out, config })
    }
}

impl From<EvaluateSpec> for serde_json::Map<String, serde_json::Value> {
    fn from(s: EvaluateSpec) -> Self {
        let mut m = match serde_json::to_value(&s.config) {
            Ok(serde_json::Value::Object(m)) => m,
            _ => serde_json::Map::new(),
        };
        if let Some(n) = s.name {
            m.insert("name".into(), n.into());
        }
        m.insert("out".into(), slash_path(&s.out).into());
        m
    }
}

impl EvaluateSpec {
    /// Validates the parameters into a stage (fills in the default geodesic cache folder).
    pub fn build(mut self) -> Result<EvaluateStage, PipelineError> {
        let name = self.name.clone().unwrap_or_else(|| "evaluate".into());
        let invalid = |message: String| PipelineError::InvalidStage { stage: name.clone(), message };
        if !is_inside_relative(&self.out) {
            return Err(invalid(format!("out {:?} must be a relative path inside the run folder", self.out)));
        }
        self.config.validate().map_err(|e| invalid(e.to_string()))?;
        if self.config.geodesics.cache_dir.is_none() {
            self.config.geodesics.cache_dir = Some(PathBuf::from(DEFAULT_GEODESIC_CACHE));
        }
        Ok(EvaluateStage { name, spec: self })
    }
}

/// A validated `evaluate` stage.
#[derive(Debug, Clone)]
pub struct EvaluateStage {
    name: String,
    /// The stage's validated settings.
    pub spec: EvaluateSpec,
}

/// Files and folders an evaluation reads, with its paths as written in `config`: shape files,
/// ground-truth files, map folders (a missing map file fails its pair only, so the folder is the
/// dependency) and sequence meshes.
pub fn evaluation_inputs(config: &EvaluationConfig) -> Vec<PathBuf> {
    let names = config.shapes.names();
    let mut v: Vec<PathBuf> =
        names.iter().map(|n| config.shapes_dir.join(format!("{n}.{}", config.shape_extension))).collect();
    match &config.ground_truth {
        GroundTruthConfig::Template { dir, extension, .. } | GroundTruthConfig::Keypoints { dir, extension } => {
            v.extend(names.iter().map(|n| dir.join(format!("{n}.{extension}"))));
        }
        GroundTruthConfig::DenseMaps { dir, pattern, .. } => {
            v.extend(
                config
                    .pair_indices()
                    .into_iter()
                    .map(|(s, t)| dir.join(expand_pair_pattern(pattern, &names[s], &names[t]))),
            );
        }
        GroundTruthConfig::SharedTopology => {}
    }
    for m in &config.methods {
        if let MethodConfig::MapFiles { dir, .. } = m {
            v.push(dir.clone());
        }
    }
    for s in &config.sequences {
        v.push(s.reference.clone());
        v.extend(s.frames.iter().cloned());
        v.extend(s.target.iter().cloned());
    }
    let mut seen = std::collections::HashSet::new();
    v.retain(|p| seen.insert(p.clone()));
    v
}

/// `config` with every path passed through `f` (resolution against a base folder).
pub fn map_config_paths(config: &EvaluationConfig, mut f: impl FnMut(&Path) -> PathBuf) -> EvaluationConfig {
    let mut c = config.clone();
    c.shapes_dir = f(&c.shapes_dir);
    match &mut c.ground_truth {
        GroundTruthConfig::Template { dir, .. }
        | GroundTruthConfig::Keypoints { dir, .. }
        | GroundTruthConfig::DenseMaps { dir, .. } => *dir = f(dir),
        GroundTruthConfig::SharedTopology => {}
    }
    for m in &mut c.methods {
        if let MethodConfig::MapFiles { dir, .. } = m {
            *dir = f(dir);
        }
    }
    if let Some(d) = &mut c.geodesics.cache_dir {
        *d = f(d);
    }
    for s in &mut c.sequences {
        s.reference = f(&s.reference);
        for fr in &mut s.frames {
            *fr = f(fr);
        }
        if let Some(t) = &mut s.target {
            *t = f(t);
        }
    }
    c
}

impl Stage for EvaluateStage {
    fn name(&self) -> &str {
        &self.name
    }
    fn kind(&self) -> &'static str {
        "evaluate"
    }
    fn params(&self) -> serde_json::Value {
        serde_json::Value::Object(self.spec.clone().into())
    }
    fn inputs(&self) -> Vec<PathBuf> {
        evaluation_inputs(&self.spec.config)
    }
    fn outputs(&self) -> Vec<PathBuf> {
        vec![self.spec.out.clone()]
    }

    fn run(&self, ctx: &StageContext) -> Result<StageReport, PipelineError> {
        let resolved = map_config_paths(&self.spec.config, |p| ctx.path(p));
        let mut result = crate::eval::run_evaluation(&resolved).map_err(|e| PipelineError::stage(&self.name, e))?;
        // Record paths as declared, so the result depends neither on where the run folder lives
        // nor on the working directory.
        result.config = self.spec.config.clone();
        result.config_hash = blake3::hash(&serde_json::to_vec(&result.config).unwrap_or_default()).to_hex().to_string();
        let mut declared: Vec<(PathBuf, PathBuf)> = Vec::new();
        map_config_paths(&self.spec.config, |p| {
            declared.push((ctx.path(p), p.to_path_buf()));
            p.to_path_buf()
        });
        // Longest resolved prefix first: a map folder inside the run folder before the run folder.
        declared.sort_by_key(|(r, _)| std::cmp::Reverse(r.components().count()));
        for i in &mut result.inputs {
            let found =
                declared.iter().find_map(|(r, d)| Path::new(&i.path).strip_prefix(r).ok().map(|rest| d.join(rest)));
            if let Some(p) = found {
                i.path = slash_path(&p);
            } else if let Ok(rel) = Path::new(&i.path).strip_prefix(&ctx.run_dir) {
                i.path = slash_path(rel);
            }
        }
        result.inputs.sort_by(|a, b| a.path.cmp(&b.path));
        let out = ctx.path(&self.spec.out);
        result.write_json(&out).map_err(|e| PipelineError::stage(&self.name, e))?;

        let failures: Vec<ItemFailure> = result
            .failures
            .iter()
            .map(|f| ItemFailure {
                item: format!("{}: {} → {}", f.method, f.source, f.target), error: f.error.clone()
            })
            .collect();
        for f in &failures {
            tracing::warn!(stage = %self.name, "{}: {}", f.item, f.error);
        }
        let total = result.config.pair_indices().len() * result.methods.len();
        let methods: Vec<serde_json::Value> = result
            .methods
            .iter()
            .map(|m| {
                serde_json::json!({
                    "label": m.label,
                    "pairs": m.summary.n_pairs,
                    "failed": m.summary.n_failed,
                    "mean_error_x100": 100.0 * m.summary.mean_error,
                })
            })
            .collect();
        tracing::info!(
            "geodesic rows: {} computed, {} from the cache",
            result.timing.rows_computed,
            result.timing.rows_from_disk
        );
        Ok(StageReport {
            items: Some(ItemCounts {
                total,
                selected: total,
                done: total - failures.len(),
                reused: 0,
                failed: failures.len(),
            }),
            failures,
            partial_shard: false,
            summary: serde_json::json!({ "pairs": result.config.pair_indices().len(), "methods": methods }).into(),
        })
    }
}

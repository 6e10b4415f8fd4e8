//! `refine` stage: ZoomOut refinement (Melzi et al. 2019, [`crate::geometry::spectral`]) of the
//! point-to-point maps of shape pairs, written as map files in the `map_files` layout
//! (`<out>/<pattern>`, line i = 0-based target vertex of source vertex i), the same direction as
//! the `match` stage's. docs/refine.md.
//!
//! The initial maps are an earlier stage's map folder (`init = { maps = "maps" }`, default) or
//! the 3-D nearest-neighbour baseline (`init = "nearest_neighbour"`). Each shape's first
//! `k_final` Laplace–Beltrami eigenpairs are computed once, in parallel over shapes, and cached in
//! the run folder's `.neuromorph/eigen-cache/<key>.safetensors`, the key a hash of the mesh and
//! the solver settings: every refine stage of the run (the model's maps, the baseline's) and every
//! later night share them, as the evaluate stage shares its geodesic rows.
//! Pairs are ledger items keyed by both meshes, the initial map and the parameters: a re-run
//! redoes only what changed. A broken mesh or a wrong-length map fails its pairs with a one-line
//! error naming the file; the other pairs go on.

use std::collections::BTreeSet;
use std::path::{Component, Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::eval::baselines::nearest_neighbour_map;
use crate::eval::config::PairSelection;
use crate::eval::correspondence::{expand_pair_pattern, PointMap};
use crate::geometry::farthest::farthest_vertices;
use crate::geometry::spectral::{eigen_cache_key, laplace_eigen, load_eigen, save_eigen, zoomout, zoomout_sampled};
use crate::geometry::spectral::{EigenOptions, LaplaceEigen, ZoomOutSchedule};
use crate::mesh::io::IndexBase;
use crate::mesh::Mesh;
use crate::pipeline::error::BoxError;
use crate::pipeline::hash::{hash_file, is_inside_relative, slash_path};
use crate::pipeline::item::{for_each_item, Item, ItemLedger, ItemOutput};
use crate::pipeline::stage::shape_files::{
    check_out_folder, check_shape_names, default_extension, default_pair_pattern, default_shapes_dir, pair_indices,
    remove_stale, ShapeSet,
};
use crate::pipeline::stage::{Stage, StageContext, StageReport};
use crate::pipeline::PipelineError;

fn default_out() -> PathBuf {
    PathBuf::from("refined")
}
fn default_maps_dir() -> PathBuf {
    PathBuf::from("maps")
}

/// Folder of the eigenpair cache, inside the run folder's state folder (never hashed as an
/// output, shared by the refine stages of a run).
pub const EIGEN_CACHE_DIR: &str = ".neuromorph/eigen-cache";

/// Where the initial maps come from.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum InitSpec {
    /// A computed baseline: `init = "nearest_neighbour"`.
    Baseline(InitBaseline),
    /// Map files: `init = { maps = "maps", pattern = "{source}_to_{target}" }`.
    Maps(InitMaps),
}

impl Default for InitSpec {
    fn default() -> Self {
        Self::Maps(InitMaps { maps: default_maps_dir(), pattern: default_pair_pattern(), one_based: false })
    }
}

/// Computed initial maps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InitBaseline {
    /// Nearest target vertex in 3-D after the official normalisation
    /// ([`crate::eval::baselines::nearest_neighbour_map`]).
    NearestNeighbour,
}

/// Initial maps from files.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitMaps {
    /// Folder of the map files (an earlier stage's output, or absolute).
    #[serde(default = "default_maps_dir")]
    pub maps: PathBuf,
    /// File name with `{source}` and `{target}` (default `{source}_to_{target}`).
    #[serde(default = "default_pair_pattern")]
    pub pattern: String,
    /// Indices count from 1 (default: from 0).
    #[serde(default)]
    pub one_based: bool,
}

/// Parameters of a `refine` stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RefineSpec {
    /// Stage name (default `refine`).
    #[serde(default)]
    pub name: Option<String>,
    /// Folder of the full-resolution meshes (default `shapes`).
    #[serde(default = "default_shapes_dir")]
    pub shapes_dir: PathBuf,
    /// Shape names (file stems), in pair order; absent: every mesh file of `shapes_dir`, sorted.
    #[serde(default)]
    pub shapes: Option<Vec<String>>,
    /// Extension of the mesh files when `shapes` is given (default `off`).
    #[serde(default = "default_extension")]
    pub shape_extension: String,
    /// `unordered` (default), `ordered` or `{ list = [[source, target], …] }`.
    #[serde(default)]
    pub pairs: PairSelection,
    /// The maps to refine (default `{ maps = "maps" }`, the match stage's).
    #[serde(default)]
    pub init: InitSpec,
    /// ZoomOut sizes (default k 20 → 100 step 5).
    #[serde(default)]
    pub zoomout: ZoomOutSchedule,
    /// Output folder inside the run folder (default `refined`); owned by the stage.
    #[serde(default = "default_out")]
    pub out: PathBuf,
    /// Output file name with `{source}` and `{target}` (default `{source}_to_{target}`).
    #[serde(default = "default_pair_pattern")]
    pub pattern: String,
}

impl RefineSpec {
    /// Validates the parameters into a stage.
    pub fn build(self) -> Result<RefineStage, PipelineError> {
        let name = self.name.clone().unwrap_or_else(|| "refine".into());
        let invalid = |message: String| PipelineError::InvalidStage { stage: name.clone(), message };
        check_out_folder(&self.out).map_err(invalid)?;
        let patterns = std::iter::once(("pattern", &self.pattern))
            .chain(match &self.init {
                InitSpec::Maps(m) => Some(("init.pattern", &m.pattern)),
                InitSpec::Baseline(_) => None,
            })
            .collect::<Vec<_>>();
        for (key, p) in patterns {
            if !p.contains("{source") || !p.contains("{target") {
                return Err(invalid(format!("{key} {p:?} must hold {{source}} and {{target}}")));
            }
        }
        if !is_inside_relative(Path::new(&expand_pair_pattern(&self.pattern, "a", "b"))) {
            return Err(invalid(format!("pattern {:?} must name a file inside `out`", self.pattern)));
        }
        self.zoomout.validate().map_err(|e| invalid(format!("zoomout: {e}")))?;
        check_shape_names(self.shapes.as_deref(), Some(&self.pairs)).map_err(invalid)?;
        Ok(RefineStage { name, spec: self })
    }
}

/// A validated `refine` stage.
#[derive(Debug, Clone)]
pub struct RefineStage {
    name: String,
    spec: RefineSpec,
}

/// A shape ready for its pairs: mesh, eigenpairs, whether they were computed (not cached), and
/// the seconds that took.
/// Mesh, eigenpairs, whether they were computed, seconds, farthest-point samples (fast ZoomOut).
type Prepared = (Mesh, LaplaceEigen, bool, f64, Vec<u32>);

/// Why a shape could not be prepared: shared by every pair of the shape, so kept as text, with
/// whether the file system was the cause (full, read-only), which fails the stage rather than
/// the pairs.
#[derive(Debug, Clone)]
struct PrepareError {
    message: String,
    storage: Option<std::io::ErrorKind>,
}

impl From<String> for PrepareError {
    fn from(message: String) -> Self {
        Self { message, storage: None }
    }
}

impl From<PrepareError> for BoxError {
    fn from(e: PrepareError) -> Self {
        match e.storage {
            Some(kind) => Box::new(std::io::Error::new(kind, e.message)),
            None => e.message.into(),
        }
    }
}

/// Per-pair facts kept in the ledger.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct PairInfo {
    source: String,
    target: String,
    map: String,
    init: String,
    /// Source vertices whose target changed.
    changed: usize,
    zoomout_s: f64,
    gflop: f64,
}

impl RefineStage {
    /// The shapes, in pair order.
    fn shape_set(&self) -> ShapeSet<'_> {
        let s = &self.spec;
        ShapeSet { dir: &s.shapes_dir, names: s.shapes.as_deref(), extension: &s.shape_extension }
    }

    fn out_rel(&self, rel: impl AsRef<Path>) -> PathBuf {
        let mut p: PathBuf = self.spec.out.components().filter(|c| !matches!(c, Component::CurDir)).collect();
        p.push(rel);
        p
    }

    /// Initial map file of a pair (`None` for a computed baseline).
    fn init_path(&self, ctx: &StageContext, source: &str, target: &str) -> Option<PathBuf> {
        match &self.spec.init {
            InitSpec::Maps(m) => Some(ctx.path(&m.maps).join(expand_pair_pattern(&m.pattern, source, target))),
            InitSpec::Baseline(_) => None,
        }
    }

    fn eigen_options(&self) -> EigenOptions {
        EigenOptions::with_k(self.spec.zoomout.k_final)
    }
}

/// The eigenpairs of one shape, from the cache when its key matches, else computed and cached.
/// Returns them and whether they were computed.
fn shape_eigen(mesh: &Mesh, cache_dir: &Path, opts: &EigenOptions) -> Result<(LaplaceEigen, bool), BoxError> {
    let key = eigen_cache_key(mesh, opts);
    let cache = cache_dir.join(format!("{key}.safetensors"));
    let cache = cache.as_path();
    // An unreadable or damaged cache file is recomputed over, not an error: it is only a cache.
    match load_eigen(cache, &key, mesh.n_vertices()) {
        Ok(Some(e)) => return Ok((e, false)),
        Ok(None) => {}
        Err(e) => tracing::warn!("recomputing eigenpairs: {e}"),
    }
    let e = laplace_eigen(mesh, opts)?;
    save_eigen(cache, &e, &key)?;
    Ok((e, true))
}

impl Stage for RefineStage {
    fn name(&self) -> &str {
        &self.name
    }
    fn kind(&self) -> &'static str {
        "refine"
    }
    fn params(&self) -> serde_json::Value {
        let s = &self.spec;
        let init = match &s.init {
            InitSpec::Baseline(b) => serde_json::to_value(b).unwrap_or_default(),
            InitSpec::Maps(m) => serde_json::json!({
                "maps": slash_path(&m.maps), "pattern": m.pattern, "one_based": m.one_based,
            }),
        };
        serde_json::json!({
            "shapes_dir": slash_path(&s.shapes_dir),
            "shapes": s.shapes,
            "shape_extension": s.shape_extension,
            "pairs": s.pairs,
            "init": init,
            "zoomout": s.zoomout,
            "out": slash_path(&s.out),
            "pattern": s.pattern,
        })
    }
    fn inputs(&self) -> Vec<PathBuf> {
        let s = &self.spec;
        let mut v = self.shape_set().inputs();
        if let InitSpec::Maps(m) = &s.init {
            v.push(m.maps.clone());
        }
        v
    }
    fn outputs(&self) -> Vec<PathBuf> {
        vec![self.spec.out.clone()]
    }

    fn run(&self, ctx: &StageContext) -> Result<StageReport, PipelineError> {
        let spec = &self.spec;
        if let InitSpec::Maps(m) = &spec.init {
            if !ctx.path(&m.maps).is_dir() {
                return Err(PipelineError::MissingInput { stage: self.name.clone(), path: m.maps.clone() });
            }
        }
        let shapes = self.shape_set().list(&self.name, ctx)?;
        let pairs = pair_indices(&shapes, &self.spec.pairs);
        if pairs.is_empty() {
            return Err(PipelineError::stage(&self.name, format!("no pairs among {} shapes", shapes.len())));
        }
        let digests: Vec<Option<String>> = shapes.par_iter().map(|s| hash_file(&s.path).ok().map(|(_, d)| d)).collect();
        let init_label = match &spec.init {
            InitSpec::Baseline(InitBaseline::NearestNeighbour) => "nearest_neighbour",
            InitSpec::Maps(_) => "maps",
        };
        let items: Vec<Item> = pairs
            .iter()
            .map(|&(s, t)| {
                let id =
                    slash_path(&self.out_rel(expand_pair_pattern(&spec.pattern, &shapes[s].name, &shapes[t].name)));
                let init =
                    self.init_path(ctx, &shapes[s].name, &shapes[t].name).map(|p| hash_file(&p).ok().map(|(_, d)| d));
                let inputs = serde_json::json!({
                    "source": digests[s], "target": digests[t], "init": init_label, "init_map": init,
                });
                Item { key: ctx.item_key(&id, &inputs), id }
            })
            .collect();

        // Meshes and eigenpairs up front, in parallel over the shapes that pending pairs need
        // (as in `augment`: not lazily inside the items, whose parallel loops could otherwise
        // wait on each other's lazy cells).
        let ledger = ItemLedger::new(&ctx.run_dir, &ctx.stage);
        let mut need = vec![false; shapes.len()];
        for (i, (it, &(s, t))) in items.iter().zip(&pairs).enumerate() {
            let pending =
                ctx.shard.is_none_or(|sh| sh.contains(i)) && (ctx.force || !ledger.has_record(&it.id, &it.key));
            if pending {
                need[s] = true;
                need[t] = true;
            }
        }
        let eigen_dir = ctx.run_dir.join(EIGEN_CACHE_DIR);
        let opts = self.eigen_options();
        let opts_subsample = self.spec.zoomout.subsample;
        let read = |k: usize| -> Result<Mesh, String> {
            crate::mesh::io::read_mesh(&shapes[k].path).map_err(|e| e.to_string())
        };
        let prepare = |k: usize| -> Result<Prepared, PrepareError> {
            let mesh = read(k)?;
            let t0 = Instant::now();
            let (e, computed) = shape_eigen(&mesh, &eigen_dir, &opts).map_err(|e| PrepareError {
                message: format!(
                    "{}: eigenpairs: {}",
                    shapes[k].path.display(),
                    crate::pipeline::error::error_chain(e.as_ref())
                ),
                storage: crate::pipeline::item::storage_error_kind(e.as_ref()),
            })?;
            let samples = opts_subsample.map(|m| farthest_vertices(&mesh, m)).unwrap_or_default();
            Ok((mesh, e, computed, t0.elapsed().as_secs_f64(), samples))
        };
        let t_eigen = Instant::now();
        let prepared: Vec<Option<Result<Prepared, PrepareError>>> =
            (0..shapes.len()).into_par_iter().map(|k| need[k].then(|| prepare(k))).collect();
        let eigen_wall_s = t_eigen.elapsed().as_secs_f64();
        let computed = prepared.iter().flatten().flatten().filter(|p| p.2).count();
        let eigen_cpu_s: f64 = prepared.iter().flatten().flatten().filter(|p| p.2).map(|p| p.3).sum::<f64>() + 0.0;

        let zoom_s = Mutex::new(0.0f64);
        let summary = for_each_item(&ctx.item_run(), &items, |i, item| -> Result<ItemOutput, BoxError> {
            let (si, ti) = pairs[i];
            // A pair found recorded above whose output then turned out damaged: prepare its own.
            let own_s;
            let own_t;
            let s = match &prepared[si] {
                Some(r) => r.as_ref().map_err(|e| BoxError::from(e.clone()))?,
                None => {
                    own_s = prepare(si)?;
                    &own_s
                }
            };
            let t = match &prepared[ti] {
                Some(r) => r.as_ref().map_err(|e| BoxError::from(e.clone()))?,
                None => {
                    own_t = prepare(ti)?;
                    &own_t
                }
            };
            let (src, tgt) = (&shapes[si], &shapes[ti]);
            let init = match self.init_path(ctx, &src.name, &tgt.name) {
                Some(path) => {
                    let base = match &spec.init {
                        InitSpec::Maps(m) if m.one_based => IndexBase::One,
                        _ => IndexBase::Zero,
                    };
                    PointMap::read(&path, base, s.0.n_vertices(), t.0.n_vertices())?
                }
                None => nearest_neighbour_map(&s.0, &t.0)?,
            };
            // Shape 1 = target X, shape 2 = source Y: the map sends source vertices to the target.
            let (refined, stats) = match spec.zoomout.subsample {
                Some(_) => zoomout_sampled(&t.1, &s.1, init.as_slice(), &spec.zoomout, &t.4, &s.4),
                None => zoomout(&t.1, &s.1, init.as_slice(), &spec.zoomout),
            }
            .map_err(|e| format!("{} → {}: {e}", src.name, tgt.name))?;
            if let Ok(mut z) = zoom_s.lock() {
                *z += stats.seconds;
            }
            let rel = PathBuf::from(&item.id);
            PointMap::new(refined, t.0.n_vertices())?.write(&ctx.path(&rel))?;
            let info = PairInfo {
                source: src.name.clone(),
                target: tgt.name.clone(),
                map: item.id.clone(),
                init: init_label.into(),
                changed: stats.changed,
                zoomout_s: stats.seconds,
                gflop: stats.flops / 1e9,
            };
            Ok(ItemOutput { files: vec![rel], data: serde_json::to_value(&info)? })
        })?;

        if ctx.shard.is_none() {
            let keep: BTreeSet<PathBuf> =
                summary.records.iter().flat_map(|r| r.outputs.iter().map(|f| ctx.path(Path::new(&f.path)))).collect();
            remove_stale(&ctx.path(&spec.out), &keep)?;
        }
        if summary.counts.selected > 0 && summary.failures.len() == summary.counts.selected {
            return Err(PipelineError::stage(
                &self.name,
                format!("every pair failed; first: {}", summary.failures[0].error),
            ));
        }
        let c = &summary.counts;
        let zoomout_s = zoom_s.lock().map(|z| *z).unwrap_or(0.0);
        tracing::info!(
            "{}: {} pairs refined ({} reused); eigenpairs of {computed} shapes in {eigen_wall_s:.1} s, ZoomOut {zoomout_s:.1} s",
            self.name,
            c.done,
            c.reused
        );
        Ok(StageReport {
            items: Some(c.clone()),
            failures: summary.failures.clone(),
            partial_shard: ctx.shard.is_some_and(|s| s.count > 1),
            summary: serde_json::json!({
                "shapes": shapes.len(), "pairs": c.selected, "done": c.done, "reused": c.reused, "failed": c.failed,
                "k_final": spec.zoomout.k_final,
                "eigen_shapes_computed": computed,
                "eigen_wall_s": eigen_wall_s,
                "eigen_cpu_s": eigen_cpu_s,
                "zoomout_s": zoomout_s,
            })
            .into(),
        })
    }
}

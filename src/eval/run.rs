//! The evaluation stage: loads shapes and ground truth, forms pairs, computes each target's
//! geodesic rows once, scores every method on every pair, aggregates, measures sequences.
//!
//! Cost model (FAUST_r test: 20 shapes × ≈5000 vertices, 5000 template points of which ≈3500
//! are distinct per shape). The rows a target needs are those of its distinct true points, the
//! same for every pair it is the target of, so pairs are grouped by target: one target's rows
//! are computed (or loaded from the disk cache) and then serve all its pairs and methods, and are
//! dropped before the next target (≈70 MB f32 per FAUST_r shape in memory at a time). With a
//! warm disk cache the run is IO plus table lookups.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::mesh::io::{parse_mesh, read_point_map, read_vts_checked, IndexBase, MeshFormat};
use crate::mesh::{Mesh, VertexId};

use super::baselines::{MapProvider, PairContext};
use super::config::{EvaluationConfig, GroundTruthConfig};
use super::correspondence::check_range;
use super::error::EvalError;
use super::geodesic_error::{
    curve_thresholds, geodesic_errors, per_vertex_mean, sorted_unique, GeodesicStore, RowsOrigin, ShapeGeodesics,
};
use super::keypoints::Keypoints;
use super::sequence::{evaluate_sequence, InterpolationSequence, MeshData, SequenceResult};
use super::summary::{MethodSummary, PairStats};

/// Everything an evaluation produced (serialisable: the `evaluate` stage writes it, the
/// `report` stage reads it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvaluationResult {
    /// The configuration that ran.
    pub config: EvaluationConfig,
    /// blake3 of the configuration's JSON.
    pub config_hash: String,
    /// Curve thresholds, `(n_thresholds)`.
    pub thresholds: Vec<f64>,
    /// One entry per method, in config order (then in-memory providers).
    pub methods: Vec<MethodResult>,
    /// Pairs a method could not be scored on (the batch goes on).
    pub failures: Vec<PairFailure>,
    /// Interpolation sequences.
    pub sequences: Vec<SequenceResult>,
    /// Per-vertex mean error on one shape, per method.
    pub heat_map: Option<HeatMap>,
    /// blake3 of every file read.
    pub inputs: Vec<InputHash>,
    /// Wall-clock phases of this run (not serialised: outputs stay deterministic).
    #[serde(skip)]
    pub timing: Timing,
}

/// One method's results.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MethodResult {
    /// Label.
    pub label: String,
    /// Per pair, in pair order (failed pairs left out).
    pub pairs: Vec<PairResult>,
    /// Aggregate.
    pub summary: MethodSummary,
}

/// One pair of one method.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PairResult {
    /// Source shape.
    pub source: String,
    /// Target shape (the errors are geodesics on it).
    pub target: String,
    /// Statistics.
    pub stats: PairStats,
}

/// A pair a method failed on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PairFailure {
    /// Method label.
    pub method: String,
    /// Source shape.
    pub source: String,
    /// Target shape.
    pub target: String,
    /// Why.
    pub error: String,
}

/// Per-vertex mean error on `shape` over the pairs it is part of: a point's error is placed on its
/// source vertex when `shape` is the source, on its true target vertex when it is the target.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HeatMap {
    /// Shape name.
    pub shape: String,
    /// Its mesh.
    pub mesh: MeshData,
    /// (method label, `(n_vertices)` mean error; `None` where no ground-truth point lies).
    pub per_vertex: Vec<(String, Vec<Option<f64>>)>,
}

/// A file and its content hash.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct InputHash {
    /// Path as read.
    pub path: String,
    /// blake3, hex.
    pub blake3: String,
    /// Size in bytes.
    pub bytes: u64,
}

/// Wall-clock seconds per phase and where geodesic rows came from.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// Reading shapes and ground truth.
    pub load_s: f64,
    /// Geodesic rows (marching or cache reads).
    pub geodesics_s: f64,
    /// Maps and errors.
    pub errors_s: f64,
    /// Interpolation sequences.
    pub sequences_s: f64,
    /// Whole run.
    pub total_s: f64,
    /// Shapes whose rows were computed / read from disk / reused from memory.
    pub rows_computed: usize,
    /// See `rows_computed`.
    pub rows_from_disk: usize,
    /// See `rows_computed`.
    pub rows_from_memory: usize,
}

/// Extra inputs given in memory: predicted maps of methods run in-process and sequences.
#[derive(Default)]
pub struct EvaluationInputs<'a> {
    /// (label, provider), scored after the config's methods.
    pub maps: Vec<(String, &'a dyn MapProvider)>,
    /// Sequences, measured after the config's.
    pub sequences: Vec<InterpolationSequence>,
}

/// Runs the evaluation of `config` (geodesic disk cache as configured, no in-memory reuse).
pub fn run_evaluation(config: &EvaluationConfig) -> Result<EvaluationResult, EvalError> {
    let store = GeodesicStore::new(config.geodesics.method, config.geodesics.cache_dir.clone(), false);
    run_evaluation_with(config, &store, EvaluationInputs::default())
}

struct Shape {
    name: String,
    mesh: Mesh,
}

enum Method<'a> {
    Truth,
    Owned(Box<dyn MapProvider>),
    Borrowed(&'a dyn MapProvider),
}

impl Method<'_> {
    fn provider(&self) -> Option<&dyn MapProvider> {
        match self {
            Method::Truth => None,
            Method::Owned(b) => Some(b.as_ref()),
            Method::Borrowed(b) => Some(*b),
        }
    }
}

/// Ground-truth points of a pair: source vertices and their true target vertices.
struct GtPoints {
    source: Vec<VertexId>,
    truth: Vec<VertexId>,
}

/// Runs the evaluation with a given geodesic store (e.g. one kept in memory across runs) and
/// in-memory inputs.
pub fn run_evaluation_with(
    config: &EvaluationConfig,
    store: &GeodesicStore,
    extra: EvaluationInputs<'_>,
) -> Result<EvaluationResult, EvalError> {
    let t0 = Instant::now();
    config.validate()?;
    let mut timing = Timing::default();
    let mut inputs = Vec::new();
    let loaded = load(config, &mut inputs)?;
    timing.load_s = t0.elapsed().as_secs_f64();

    let methods = methods_of(config, extra.maps)?;
    let thresholds = curve_thresholds(config.curve.max_threshold, config.curve.n_thresholds);
    let curve = Curve { thresholds: &thresholds, reported: &config.curve.report_thresholds };
    let scored = score_pairs(&loaded, &methods, store, curve, &mut timing)?;
    let (method_results, failures, heat_map) = aggregate(config, &loaded, &methods, &scored, curve, &mut inputs);

    let ts = Instant::now();
    let sequences = measure_sequences(config, &extra.sequences, &mut inputs)?;
    timing.sequences_s = ts.elapsed().as_secs_f64();

    inputs.sort_by(|a, b| a.path.cmp(&b.path));
    inputs.dedup();
    let config_hash = blake3::hash(&serde_json::to_vec(config).unwrap_or_default()).to_hex().to_string();
    timing.total_s = t0.elapsed().as_secs_f64();
    tracing::info!(
        pairs = loaded.pairs.len(),
        methods = method_results.len(),
        geodesics_s = timing.geodesics_s,
        errors_s = timing.errors_s,
        "evaluation done"
    );
    Ok(EvaluationResult {
        config: config.clone(),
        config_hash,
        thresholds,
        methods: method_results,
        failures,
        sequences,
        heat_map,
        inputs,
        timing,
    })
}

/// The shapes, pairs and per-pair ground truth of a run. A shape that cannot be read (or whose
/// ground truth cannot) fails the pairs it is in, for every method; so does a pair whose ground
/// truth does not fit. The other pairs are scored.
struct Loaded {
    names: Vec<String>,
    shapes: Vec<Shape>,
    pairs: Vec<(usize, usize)>,
    gt: Vec<Result<GtPoints, String>>,
}

/// Reads the shapes and the ground truth, recording every file read in `inputs`.
fn load(config: &EvaluationConfig, inputs: &mut Vec<InputHash>) -> Result<Loaded, EvalError> {
    let names = config.shapes.names();
    let read: Vec<Result<(Mesh, InputHash), EvalError>> = names
        .par_iter()
        .map(|n| read_mesh_hashed(&config.shapes_dir.join(format!("{n}.{}", config.shape_extension))))
        .collect();
    let mut broken: Vec<Option<String>> = vec![None; names.len()];
    let shapes: Vec<Shape> = names
        .iter()
        .zip(read)
        .enumerate()
        .map(|(i, (n, r))| match r {
            Ok((mesh, h)) => {
                inputs.push(h);
                Shape { name: n.clone(), mesh }
            }
            Err(e) => {
                broken[i] = Some(e.to_string());
                Shape { name: n.clone(), mesh: Mesh::default() }
            }
        })
        .collect();
    let per_shape_gt = load_shape_ground_truth(config, &shapes, &mut broken, inputs)?;
    let pairs = config.pair_indices();
    if pairs.is_empty() {
        return Err(EvalError::Config { field: "pairs", message: "no pair to evaluate".into() });
    }
    let gt = pairs
        .iter()
        .map(|&(s, t)| match (&broken[s], &broken[t]) {
            (Some(e), _) | (None, Some(e)) => Err(e.clone()),
            (None, None) => pair_ground_truth(config, &shapes, &per_shape_gt, s, t, inputs).map_err(|e| e.to_string()),
        })
        .collect();
    Ok(Loaded { names, shapes, pairs, gt })
}

/// The config's methods, then the in-memory ones (labels must be unique).
fn methods_of<'a>(
    config: &EvaluationConfig,
    extra: Vec<(String, &'a dyn MapProvider)>,
) -> Result<Vec<(String, Method<'a>)>, EvalError> {
    let mut methods: Vec<(String, Method)> =
        config.methods.iter().map(|m| (m.label(), m.provider().map_or(Method::Truth, Method::Owned))).collect();
    for (label, p) in extra {
        if methods.iter().any(|(l, _)| *l == label) {
            return Err(EvalError::Config { field: "methods", message: format!("label {label:?} used twice") });
        }
        methods.push((label, Method::Borrowed(p)));
    }
    Ok(methods)
}

/// The error curve's thresholds and the ones reported on their own.
#[derive(Clone, Copy)]
struct Curve<'a> {
    thresholds: &'a [f64],
    reported: &'a [f64],
}

/// One method on one pair: the statistics and the point errors (kept until aggregation).
type Scored = Result<(PairStats, Vec<f64>), String>;

/// Scores every method on every pair, `[pair][method]`. Pairs are grouped by target: one target's
/// geodesic rows serve all its pairs and methods and are dropped before the next target.
fn score_pairs(
    loaded: &Loaded,
    methods: &[(String, Method)],
    store: &GeodesicStore,
    curve: Curve,
    timing: &mut Timing,
) -> Result<Vec<Vec<Scored>>, EvalError> {
    let gt = &loaded.gt;
    let mut scored: Vec<Vec<Scored>> = (0..loaded.pairs.len()).map(|_| Vec::new()).collect();
    let mut by_target: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
    for (p, &(_, t)) in loaded.pairs.iter().enumerate() {
        by_target.entry(t).or_default().push(p);
    }
    let fail_all = |e: &str| -> Vec<Scored> { methods.iter().map(|_| Err(e.to_string())).collect() };
    for (&t, members) in &by_target {
        for &p in members {
            if let Err(e) = &gt[p] {
                scored[p] = fail_all(e);
            }
        }
        let members: Vec<usize> = members.iter().copied().filter(|&p| gt[p].is_ok()).collect();
        if members.is_empty() {
            continue;
        }
        let target = &loaded.shapes[t];
        let truth = |p: usize| gt[p].as_ref().map(|g| g.truth.as_slice()).unwrap_or_default();
        let needed: Vec<VertexId> =
            sorted_unique(&members.iter().flat_map(|&p| truth(p).iter().copied()).collect::<Vec<_>>());
        let tg = Instant::now();
        // A target whose rows cannot be had (no area, a geodesic failure) fails its pairs only.
        let rows = store.rows(&target.name, &target.mesh, &needed).and_then(|(rows, origin)| {
            if !rows.has_area() {
                return Err(EvalError::ZeroArea { shape: target.name.clone() });
            }
            Ok((rows, origin))
        });
        timing.geodesics_s += tg.elapsed().as_secs_f64();
        let rows = match rows {
            Ok((rows, origin)) => {
                match origin {
                    RowsOrigin::Computed => timing.rows_computed += 1,
                    RowsOrigin::Disk => timing.rows_from_disk += 1,
                    RowsOrigin::Memory => timing.rows_from_memory += 1,
                }
                rows
            }
            // A full or read-only disk (the row cache's writes) is the machine's failure, not
            // the pairs': the evaluation stops, as every stage does, instead of failing them.
            Err(e) if crate::atomic::is_storage_error(&e) => return Err(e),
            Err(e) => {
                let e = format!("{}: {e}", target.name);
                for &p in &members {
                    scored[p] = fail_all(&e);
                }
                continue;
            }
        };
        let te = Instant::now();
        let results: Vec<(usize, Vec<Scored>)> =
            members.par_iter().map(|&p| (p, score_pair(loaded, methods, &rows, curve, p))).collect();
        for (p, r) in results {
            scored[p] = r;
        }
        timing.errors_s += te.elapsed().as_secs_f64();
    }
    Ok(scored)
}

/// Every method on pair `p`, with the target's geodesic `rows`.
fn score_pair(
    loaded: &Loaded,
    methods: &[(String, Method)],
    rows: &ShapeGeodesics,
    curve: Curve,
    p: usize,
) -> Vec<Scored> {
    let (s, t) = loaded.pairs[p];
    let ctx = PairContext {
        source: &loaded.shapes[s].name,
        target: &loaded.shapes[t].name,
        source_mesh: &loaded.shapes[s].mesh,
        target_mesh: &loaded.shapes[t].mesh,
    };
    let Ok(g) = &loaded.gt[p] else { return methods.iter().map(|_| Err("no ground truth".to_string())).collect() };
    methods
        .iter()
        .map(|(_, m)| {
            let predicted = match m.provider() {
                None => g.truth.clone(),
                Some(prov) => {
                    let map = prov.map(&ctx).map_err(|e| e.to_string())?;
                    g.source.iter().map(|&v| map.as_slice()[v as usize]).collect()
                }
            };
            let e = geodesic_errors(rows, &g.truth, &predicted).map_err(|e| e.to_string())?;
            Ok((PairStats::of(&e.errors, e.n_unreachable, curve.thresholds, curve.reported), e.errors))
        })
        .collect()
}

/// Per method: its pair results and summary, its failures, its heat-map column; the files the
/// providers read are added to `inputs`.
fn aggregate(
    config: &EvaluationConfig,
    loaded: &Loaded,
    methods: &[(String, Method)],
    scored: &[Vec<Scored>],
    curve: Curve,
    inputs: &mut Vec<InputHash>,
) -> (Vec<MethodResult>, Vec<PairFailure>, Option<HeatMap>) {
    let names = &loaded.names;
    let heat_shape = config.heat_map_shape.clone().unwrap_or_else(|| names[0].clone());
    let heat_idx = names.iter().position(|n| *n == heat_shape).unwrap_or(0);
    let mut failures = Vec::new();
    let mut method_results = Vec::new();
    let mut heat = Vec::new();
    for (mi, (label, m)) in methods.iter().enumerate() {
        let mut pair_results = Vec::new();
        let mut pooled = Vec::new();
        let mut heat_src = Vec::new();
        let mut heat_err = Vec::new();
        for (p, &(s, t)) in loaded.pairs.iter().enumerate() {
            match &scored[p][mi] {
                Ok((stats, errors)) => {
                    pooled.extend_from_slice(errors);
                    // A point's error is shown where it lies on the heat-map shape: at the source
                    // vertex when the shape is the source, at the true vertex when it is the target.
                    if let Ok(g) = &loaded.gt[p] {
                        if s == heat_idx {
                            heat_src.extend_from_slice(&g.source);
                            heat_err.extend_from_slice(errors);
                        } else if t == heat_idx {
                            heat_src.extend_from_slice(&g.truth);
                            heat_err.extend_from_slice(errors);
                        }
                    }
                    pair_results.push(PairResult {
                        source: names[s].clone(),
                        target: names[t].clone(),
                        stats: stats.clone(),
                    });
                }
                Err(e) => failures.push(PairFailure {
                    method: label.clone(),
                    source: names[s].clone(),
                    target: names[t].clone(),
                    // One line, whatever the file names hold.
                    error: e.replace(['\n', '\r'], " "),
                }),
            }
            if let Some(prov) = m.provider() {
                hash_provider_inputs(prov, loaded, s, t, inputs);
            }
        }
        let stats: Vec<&PairStats> = pair_results.iter().map(|p| &p.stats).collect();
        let n_failed = loaded.pairs.len() - pair_results.len();
        let summary = MethodSummary::of(&stats, &mut pooled, n_failed, curve.thresholds, curve.reported);
        if !heat_src.is_empty() {
            let pv = per_vertex_mean(loaded.shapes[heat_idx].mesh.n_vertices(), &heat_src, &heat_err);
            heat.push((label.clone(), pv.into_iter().map(|v| (!v.is_nan()).then_some(v)).collect()));
        }
        method_results.push(MethodResult { label: label.clone(), pairs: pair_results, summary });
    }
    let heat_map = (!heat.is_empty()).then(|| HeatMap {
        shape: names[heat_idx].clone(),
        mesh: MeshData::of(&loaded.shapes[heat_idx].mesh),
        per_vertex: heat,
    });
    (method_results, failures, heat_map)
}

/// Records the files a provider read for pair `(s, t)` (those that can be hashed).
fn hash_provider_inputs(prov: &dyn MapProvider, loaded: &Loaded, s: usize, t: usize, inputs: &mut Vec<InputHash>) {
    let ctx = PairContext {
        source: &loaded.names[s],
        target: &loaded.names[t],
        source_mesh: &loaded.shapes[s].mesh,
        target_mesh: &loaded.shapes[t].mesh,
    };
    for f in prov.input_files(&ctx) {
        if let Ok(h) = hash_file(&f) {
            inputs.push(h);
        }
    }
}

/// The config's interpolation sequences (their files recorded in `inputs`), then the in-memory ones.
fn measure_sequences(
    config: &EvaluationConfig,
    extra: &[InterpolationSequence],
    inputs: &mut Vec<InputHash>,
) -> Result<Vec<SequenceResult>, EvalError> {
    let mut sequences = Vec::new();
    for c in &config.sequences {
        let s = InterpolationSequence::read(c)?;
        for p in std::iter::once(&c.reference).chain(&c.frames).chain(&c.target) {
            inputs.push(hash_file(p)?);
        }
        sequences.push(evaluate_sequence(&s)?);
    }
    for s in extra {
        sequences.push(evaluate_sequence(s)?);
    }
    Ok(sequences)
}

impl EvaluationResult {
    /// Writes the result as JSON atomically (what the `report` stage reads).
    pub fn write_json(&self, path: &Path) -> Result<(), EvalError> {
        let bytes = serde_json::to_vec(self).map_err(|e| EvalError::io(path, e))?;
        crate::atomic::write_atomic(path, &bytes).map_err(|e| EvalError::io(path, e))
    }

    /// Reads a result written by [`write_json`](Self::write_json).
    pub fn read_json(path: &Path) -> Result<Self, EvalError> {
        let bytes = std::fs::read(path).map_err(|e| EvalError::io(path, e))?;
        serde_json::from_slice(&bytes).map_err(|e| EvalError::io(path, e))
    }

    /// The result of the method labelled `label`.
    pub fn method(&self, label: &str) -> Option<&MethodResult> {
        self.methods.iter().find(|m| m.label == label)
    }
}

fn hash_bytes(path: &Path, bytes: &[u8]) -> InputHash {
    InputHash {
        path: path.display().to_string(),
        blake3: blake3::hash(bytes).to_hex().to_string(),
        bytes: bytes.len() as u64,
    }
}

fn hash_file(path: &Path) -> Result<InputHash, EvalError> {
    let bytes = std::fs::read(path).map_err(|e| EvalError::io(path, e))?;
    Ok(hash_bytes(path, &bytes))
}

fn read_mesh_hashed(path: &Path) -> Result<(Mesh, InputHash), EvalError> {
    let format = MeshFormat::from_path(path).ok_or_else(|| EvalError::io(path, "unknown mesh format"))?;
    let bytes = std::fs::read(path).map_err(|e| EvalError::io(path, crate::mesh::io::explain_read_error(path, e)))?;
    let mesh = parse_mesh(&bytes, format, path).map_err(|e| EvalError::io(path, e.kind))?;
    Ok((mesh, hash_bytes(path, &bytes)))
}

/// Ground truth that belongs to one shape (template points or keypoints).
enum ShapeGt {
    None,
    Template(Vec<Vec<VertexId>>),
    Keypoints(Vec<Keypoints>),
}

/// The ground truth of every shape; a shape already broken gets none, and one whose file cannot
/// be read or does not fit its mesh is marked broken.
fn load_shape_ground_truth(
    config: &EvaluationConfig,
    shapes: &[Shape],
    broken: &mut [Option<String>],
    inputs: &mut Vec<InputHash>,
) -> Result<ShapeGt, EvalError> {
    match &config.ground_truth {
        GroundTruthConfig::Template { dir, extension, one_based } => {
            let base = if *one_based { IndexBase::One } else { IndexBase::Zero };
            let mut all = Vec::new();
            for (s, b) in shapes.iter().zip(broken.iter_mut()) {
                let p = dir.join(format!("{}.{extension}", s.name));
                let v = match b {
                    Some(_) => Ok(Vec::new()),
                    None => read_vts_checked(&p, base, s.mesh.n_vertices())
                        .map_err(|e| EvalError::io(&p, e.kind))
                        .and_then(|v| Ok((v, hash_file(&p)?)))
                        .map(|(v, h)| {
                            inputs.push(h);
                            v
                        }),
                };
                all.push(v.unwrap_or_else(|e| {
                    *b = Some(e.to_string());
                    Vec::new()
                }));
            }
            Ok(ShapeGt::Template(all))
        }
        GroundTruthConfig::Keypoints { dir, extension } => {
            let mut all = Vec::new();
            for (s, b) in shapes.iter().zip(broken.iter_mut()) {
                let p = dir.join(format!("{}.{extension}", s.name));
                let read = || -> Result<(Keypoints, InputHash), EvalError> {
                    let k = Keypoints::read(&p)?;
                    let vs: Vec<VertexId> = k.iter().map(|(_, v)| v).collect();
                    check_range(&p.display().to_string(), &vs, s.mesh.n_vertices())?;
                    Ok((k, hash_file(&p)?))
                };
                let k = match b {
                    Some(_) => Keypoints::default(),
                    None => match read() {
                        Ok((k, h)) => {
                            inputs.push(h);
                            k
                        }
                        Err(e) => {
                            *b = Some(e.to_string());
                            Keypoints::default()
                        }
                    },
                };
                all.push(k);
            }
            Ok(ShapeGt::Keypoints(all))
        }
        GroundTruthConfig::SharedTopology | GroundTruthConfig::DenseMaps { .. } => Ok(ShapeGt::None),
    }
}

/// Evenly strided subset of `0..n` of size `m` (all when `m ≥ n`).
fn strided(n: usize, m: Option<usize>) -> Vec<usize> {
    match m {
        Some(m) if m < n => (0..m).map(|i| i * n / m).collect(),
        _ => (0..n).collect(),
    }
}

fn pair_ground_truth(
    config: &EvaluationConfig,
    shapes: &[Shape],
    gt: &ShapeGt,
    s: usize,
    t: usize,
    inputs: &mut Vec<InputHash>,
) -> Result<GtPoints, EvalError> {
    let (src, tgt) = (&shapes[s], &shapes[t]);
    let (source, truth): (Vec<VertexId>, Vec<VertexId>) = match (&config.ground_truth, gt) {
        (GroundTruthConfig::Template { .. }, ShapeGt::Template(v)) => {
            let (a, b) = (&v[s], &v[t]);
            if a.len() != b.len() {
                return Err(EvalError::MapLength {
                    what: format!("template points of {} (vs {})", tgt.name, src.name),
                    expected: a.len(),
                    got: b.len(),
                });
            }
            strided(a.len(), config.max_points).into_iter().map(|k| (a[k], b[k])).unzip()
        }
        (GroundTruthConfig::Keypoints { .. }, ShapeGt::Keypoints(k)) => {
            let (_, a, b) = k[s].shared_with(&k[t]);
            strided(a.len(), config.max_points).into_iter().map(|i| (a[i], b[i])).unzip()
        }
        (GroundTruthConfig::SharedTopology, _) => {
            let n = src.mesh.n_vertices();
            if n != tgt.mesh.n_vertices() {
                return Err(EvalError::TopologyMismatch {
                    source_shape: src.name.clone(),
                    target_shape: tgt.name.clone(),
                    n_source: n,
                    n_target: tgt.mesh.n_vertices(),
                });
            }
            strided(n, config.max_points).into_iter().map(|v| (v as VertexId, v as VertexId)).unzip()
        }
        (GroundTruthConfig::DenseMaps { dir, pattern, one_based }, _) => {
            let p: PathBuf = dir.join(super::correspondence::expand_pair_pattern(pattern, &src.name, &tgt.name));
            let base = if *one_based { IndexBase::One } else { IndexBase::Zero };
            let m = read_point_map(&p, base).map_err(|e| EvalError::io(&p, e.kind))?;
            if m.len() != src.mesh.n_vertices() {
                return Err(EvalError::MapLength {
                    what: p.display().to_string(),
                    expected: src.mesh.n_vertices(),
                    got: m.len(),
                });
            }
            check_range(&p.display().to_string(), &m, tgt.mesh.n_vertices())?;
            inputs.push(hash_file(&p)?);
            strided(m.len(), config.max_points).into_iter().map(|v| (v as VertexId, m[v])).unzip()
        }
        _ => unreachable_gt(),
    };
    if source.is_empty() {
        return Err(EvalError::NoCommonPoints { source_shape: src.name.clone(), target_shape: tgt.name.clone() });
    }
    Ok(GtPoints { source, truth })
}

fn unreachable_gt() -> (Vec<VertexId>, Vec<VertexId>) {
    // `load_shape_ground_truth` returns the variant matching the config; an empty point list
    // here turns into `NoCommonPoints` rather than a panic.
    (Vec::new(), Vec::new())
}

//! Geodesic error of a correspondence (Princeton protocol, Kim et al. 2011; spec §7.1).
//!
//! Convention. A pair is (source S, target T) and a predicted map sends S's vertices to T's. The
//! ground truth gives point pairs (s_k, t_k) — with template maps φ_S, φ_T: s_k = φ_S(k),
//! t_k = φ_T(k). The error of point k is
//!
//! err_k = D_T(t_k, map(s_k)) / √A_T,
//!
//! with D_T the geodesic distance on the full-resolution target and A_T its total area: the
//! spec's err_k = D̂_X(φ_X(k), T(φ_Y(k))) / √A_X with Y = S, X = T. Distances are taken from the
//! row of the *true* point t_k (one fast-marching field per distinct true point of T), so only
//! the rows of distinct ground-truth target points are ever computed ([`ShapeGeodesics`]).
//! The other direction (a map T → S measured on S) is the pair (T, S).

use std::io::Write;
use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::geometry::geodesic::{GeodesicMethod, GeodesicSolver};
use crate::geometry::total_area;
use crate::mesh::{Mesh, VertexId};

use super::error::EvalError;

/// Geodesic distances on one shape from a set of source vertices: `(n_sources, n_vertices)` f32
/// rows, in the mesh's length unit, plus √(total area) for the normalisation.
#[derive(Debug, Clone, PartialEq)]
pub struct ShapeGeodesics {
    n_vertices: usize,
    sources: Vec<VertexId>,
    row_of: Vec<u32>,
    data: Vec<f32>,
    sqrt_area: f64,
}

const NO_ROW: u32 = u32::MAX;

impl ShapeGeodesics {
    /// Marches from every distinct vertex of `sources` (in parallel, one field each).
    pub fn compute(mesh: &Mesh, method: GeodesicMethod, sources: &[VertexId], shape: &str) -> Result<Self, EvalError> {
        let geo_err = |error| EvalError::Geodesic { shape: shape.to_string(), error };
        let solver = GeodesicSolver::new(mesh, method).map_err(geo_err)?;
        let sources = sorted_unique(sources);
        let n = mesh.n_vertices();
        let rows: Vec<Vec<f32>> = sources
            .par_iter()
            .map(|&s| solver.distances_from(&[s]).map(|d| d.into_iter().map(|x| x as f32).collect()))
            .collect::<Result<_, _>>()
            .map_err(geo_err)?;
        let mut data = Vec::with_capacity(rows.len() * n);
        for r in rows {
            data.extend_from_slice(&r);
        }
        Self::from_rows(n, sources, data, total_area(mesh).sqrt())
    }

    fn from_rows(n_vertices: usize, sources: Vec<VertexId>, data: Vec<f32>, sqrt_area: f64) -> Result<Self, EvalError> {
        debug_assert_eq!(data.len(), sources.len() * n_vertices);
        let mut row_of = vec![NO_ROW; n_vertices];
        for (r, &s) in sources.iter().enumerate() {
            row_of[s as usize] = r as u32;
        }
        Ok(Self { n_vertices, sources, row_of, data, sqrt_area })
    }

    /// Number of vertices of the shape.
    pub fn n_vertices(&self) -> usize {
        self.n_vertices
    }

    /// The distinct source vertices, sorted.
    pub fn sources(&self) -> &[VertexId] {
        &self.sources
    }

    /// √(total area) of the shape.
    pub fn sqrt_area(&self) -> f64 {
        self.sqrt_area
    }

    /// True when √area can normalise errors: positive and finite (coordinates near the f64 range
    /// overflow the area, and every error would read 0).
    pub fn has_area(&self) -> bool {
        self.sqrt_area > 0.0 && self.sqrt_area.is_finite()
    }

    /// Whether every vertex of `needed` has a row.
    pub fn covers(&self, needed: &[VertexId]) -> bool {
        needed.iter().all(|&v| self.row_of.get(v as usize).is_some_and(|&r| r != NO_ROW))
    }

    /// Distances from source vertex `from`, `(n_vertices)`; `None` if `from` has no row.
    pub fn row(&self, from: VertexId) -> Option<&[f32]> {
        let r = *self.row_of.get(from as usize)?;
        (r != NO_ROW).then(|| &self.data[r as usize * self.n_vertices..(r as usize + 1) * self.n_vertices])
    }

    /// Bytes held in memory (for cache sizing).
    pub fn memory_bytes(&self) -> usize {
        self.data.len() * 4 + self.row_of.len() * 4 + self.sources.len() * 4
    }

    /// Writes the rows atomically (little-endian: magic, n_vertices u64, n_sources u64, √area f64,
    /// 32-byte key, sources u32, rows f32, then the blake3 of all that, 32 bytes).
    pub fn save(&self, path: &Path, key: &[u8; 32]) -> Result<(), EvalError> {
        crate::atomic::write_atomic_with(path, |w| {
            let mut h = blake3::Hasher::new();
            let mut put = |b: &[u8]| -> std::io::Result<()> {
                h.update(b);
                w.write_all(b)
            };
            put(CACHE_MAGIC)?;
            put(&(self.n_vertices as u64).to_le_bytes())?;
            put(&(self.sources.len() as u64).to_le_bytes())?;
            put(&self.sqrt_area.to_le_bytes())?;
            put(key)?;
            for s in &self.sources {
                put(&s.to_le_bytes())?;
            }
            for d in &self.data {
                put(&d.to_le_bytes())?;
            }
            w.write_all(h.finalize().as_bytes())
        })
        .map_err(|e| EvalError::io(path, e))
    }

    /// Reads rows written by [`save`](Self::save); `Ok(None)` if the file holds another key
    /// (another mesh, method or source set).
    pub fn load(path: &Path, key: &[u8; 32]) -> Result<Option<Self>, EvalError> {
        let bytes = std::fs::read(path).map_err(|e| EvalError::io(path, e))?;
        let bad = |message: &str| EvalError::Parse { path: path.to_path_buf(), line: 0, message: message.to_string() };
        let header = CACHE_MAGIC.len() + 8 + 8 + 8 + 32;
        if bytes.len() < header + 32 || &bytes[..CACHE_MAGIC.len()] != CACHE_MAGIC {
            return Err(bad("not a geodesic cache file (or an older version of one)"));
        }
        let (bytes, digest) = bytes.split_at(bytes.len() - 32);
        if blake3::hash(bytes).as_bytes() != digest {
            return Err(bad("checksum mismatch: the file is damaged"));
        }
        let mut at = CACHE_MAGIC.len();
        let mut take = |k: usize| {
            let s = &bytes[at..at + k];
            at += k;
            s
        };
        let n = u64::from_le_bytes(take(8).try_into().unwrap_or_default()) as usize;
        let m = u64::from_le_bytes(take(8).try_into().unwrap_or_default()) as usize;
        let sqrt_area = f64::from_le_bytes(take(8).try_into().unwrap_or_default());
        if take(32) != key {
            return Ok(None);
        }
        let expected = m.checked_mul(n).and_then(|c| c.checked_mul(4)).and_then(|c| c.checked_add(header + 4 * m));
        if expected != Some(bytes.len()) {
            return Err(bad("file size does not match its header"));
        }
        let sources: Vec<u32> = bytes[header..header + 4 * m]
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        if sources.iter().any(|&s| s as usize >= n) || sources.windows(2).any(|w| w[0] >= w[1]) {
            return Err(bad("source list out of range or unsorted"));
        }
        let data =
            bytes[header + 4 * m..].chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
        Self::from_rows(n, sources, data, sqrt_area).map(Some)
    }
}

/// Version 02 added the trailing checksum; version 01 files are recomputed.
const CACHE_MAGIC: &[u8; 8] = b"NMGEOD02";

/// The cache key of a shape's rows: blake3 of the mesh (positions and faces), the method, the
/// source set and the code identity (a rebuilt binary never trusts another build's rows).
pub fn cache_key(mesh: &Mesh, method: GeodesicMethod, sources: &[VertexId]) -> [u8; 32] {
    let mut h = blake3::Hasher::new();
    h.update(b"neuromorph geodesic rows v1");
    h.update(crate::build_info::CODE_ID.as_bytes());
    for v in mesh.vertices() {
        for c in v.iter() {
            h.update(&c.to_le_bytes());
        }
    }
    for f in mesh.faces() {
        for k in f {
            h.update(&k.to_le_bytes());
        }
    }
    h.update(method.to_string().as_bytes());
    for s in sorted_unique(sources) {
        h.update(&s.to_le_bytes());
    }
    *h.finalize().as_bytes()
}

/// Where rows come from: computed, or loaded from / saved to `cache_dir` (one file per shape and
/// source set), optionally kept in memory for later calls (across evaluations in one process).
#[derive(Debug, Default)]
pub struct GeodesicStore {
    /// Fast marching (default) or Dijkstra.
    pub method: GeodesicMethod,
    /// Disk cache folder (`None`: no disk cache).
    pub cache_dir: Option<PathBuf>,
    /// Keep every shape's rows in memory after first use.
    pub keep_in_memory: bool,
    memory: std::sync::Mutex<std::collections::HashMap<[u8; 32], std::sync::Arc<ShapeGeodesics>>>,
}

/// Where a shape's rows came from in one [`GeodesicStore::rows`] call.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RowsOrigin {
    /// Computed now (fast marching).
    Computed,
    /// Read from the disk cache.
    Disk,
    /// Reused from memory.
    Memory,
}

impl GeodesicStore {
    /// A store for `method` with an optional disk cache.
    pub fn new(method: GeodesicMethod, cache_dir: Option<PathBuf>, keep_in_memory: bool) -> Self {
        Self { method, cache_dir, keep_in_memory, memory: Default::default() }
    }

    /// The rows of `shape` from `sources` (memory, then disk, then computed and saved).
    pub fn rows(
        &self,
        shape: &str,
        mesh: &Mesh,
        sources: &[VertexId],
    ) -> Result<(std::sync::Arc<ShapeGeodesics>, RowsOrigin), EvalError> {
        let key = cache_key(mesh, self.method, sources);
        if let Some(g) = self.memory.lock().ok().and_then(|m| m.get(&key).cloned()) {
            return Ok((g, RowsOrigin::Memory));
        }
        let path = self.cache_dir.as_ref().map(|d| d.join(format!("{}-{}.geod", file_safe(shape), hex16(&key))));
        let mut origin = RowsOrigin::Computed;
        let mut loaded = None;
        if let Some(p) = path.as_ref().filter(|p| p.is_file()) {
            // A corrupt or foreign cache file is recomputed and overwritten, never trusted.
            if let Ok(Some(g)) = ShapeGeodesics::load(p, &key) {
                loaded = Some(g);
                origin = RowsOrigin::Disk;
            }
        }
        let g = match loaded {
            Some(g) => g,
            None => {
                let g = ShapeGeodesics::compute(mesh, self.method, sources, shape)?;
                if let Some(p) = &path {
                    g.save(p, &key)?;
                }
                g
            }
        };
        let g = std::sync::Arc::new(g);
        if self.keep_in_memory {
            if let Ok(mut m) = self.memory.lock() {
                m.insert(key, g.clone());
            }
        }
        Ok((g, origin))
    }
}

fn hex16(key: &[u8; 32]) -> String {
    key[..8].iter().map(|b| format!("{b:02x}")).collect()
}

fn file_safe(name: &str) -> String {
    name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '_' }).collect()
}

pub(crate) fn sorted_unique(v: &[VertexId]) -> Vec<VertexId> {
    let mut s = v.to_vec();
    s.sort_unstable();
    s.dedup();
    s
}

/// Normalised geodesic errors of one pair's points.
#[derive(Debug, Clone, PartialEq)]
pub struct PointErrors {
    /// err_k = D_T(t_k, p_k) / √A_T, `(n_points)`.
    pub errors: Vec<f64>,
    /// Points whose prediction lies in another connected component than the truth; their
    /// error is the largest finite distance of the true point's row (the farthest the surface allows).
    pub n_unreachable: usize,
}

/// err_k = D_T(truth_k, predicted_k) / √A_T for every point, with the rows of `geo` (which must
/// cover every true point).
pub fn geodesic_errors(
    geo: &ShapeGeodesics,
    truth: &[VertexId],
    predicted: &[VertexId],
) -> Result<PointErrors, EvalError> {
    if truth.len() != predicted.len() {
        return Err(EvalError::MapLength {
            what: "predicted points".into(),
            expected: truth.len(),
            got: predicted.len(),
        });
    }
    super::correspondence::check_range("predicted points", predicted, geo.n_vertices)?;
    if !geo.has_area() {
        return Err(EvalError::ZeroArea { shape: "target".into() });
    }
    let mut n_unreachable = 0;
    let mut errors = Vec::with_capacity(truth.len());
    for (k, (&t, &p)) in truth.iter().zip(predicted).enumerate() {
        let row = geo.row(t).ok_or_else(|| EvalError::IndexOutOfRange {
            what: "true point without a geodesic row".into(),
            entry: k,
            index: t as u64,
            n_vertices: geo.n_vertices,
        })?;
        let mut d = row[p as usize];
        if !d.is_finite() {
            n_unreachable += 1;
            d = row.iter().copied().filter(|x| x.is_finite()).fold(0.0, f32::max);
        }
        errors.push(d as f64 / geo.sqrt_area);
    }
    Ok(PointErrors { errors, n_unreachable })
}

/// Thresholds of the cumulative error curve: `n` values evenly from 0 to `max` (both included).
pub fn curve_thresholds(max: f64, n: usize) -> Vec<f64> {
    match n {
        0 => vec![],
        1 => vec![max],
        _ => (0..n).map(|i| max * i as f64 / (n - 1) as f64).collect(),
    }
}

/// Fraction of `errors` at or below each threshold, `(thresholds.len())`, in [0, 1].
pub fn cumulative_curve(errors: &[f64], thresholds: &[f64]) -> Vec<f64> {
    let mut sorted: Vec<f64> = errors.to_vec();
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len().max(1) as f64;
    thresholds.iter().map(|&t| sorted.partition_point(|&e| e <= t) as f64 / n).collect()
}

/// Per-vertex mean error on the source shape: each point's error is assigned to its source
/// vertex and averaged over the points that share it, `(n_source_vertices)`, NaN where no point lies.
pub fn per_vertex_mean(n_vertices: usize, source_vertices: &[VertexId], errors: &[f64]) -> Vec<f64> {
    let mut sum = vec![0.0; n_vertices];
    let mut count = vec![0u32; n_vertices];
    for (&v, &e) in source_vertices.iter().zip(errors) {
        if let Some(s) = sum.get_mut(v as usize) {
            *s += e;
            count[v as usize] += 1;
        }
    }
    sum.iter().zip(&count).map(|(&s, &c)| if c > 0 { s / c as f64 } else { f64::NAN }).collect()
}

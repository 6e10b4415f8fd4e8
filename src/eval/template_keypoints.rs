//! Sparse keypoint ground truth derived from template correspondences: the SHREC'20-style
//! stand-in built from SMAL_r (docs/keypoints.md).
//!
//! Every shape of a template dataset names, for each of K template points, the vertex it lands
//! on (`.vts`). A fixed, well-spread subset of `count` template points becomes the keypoints of
//! every shape: farthest-point sampling over the template points of one reference shape, in 3-D
//! (Euclidean; the points are centred on their mean first, which only decides the start: the
//! template point farthest from the centre). Keypoint id k is template point k (0-based, the
//! `.vts` line number − 1), and its vertex on a shape is that shape's `.vts` entry k.
//!
//! To exercise partial annotations, a fraction `missing` of the (shape, keypoint) annotations is
//! dropped. The candidates are visited in the order of a seeded blake3 hash of (seed, shape name,
//! id), so the choice does not depend on the order of the shapes or on threads. A candidate is
//! skipped (kept) when dropping it would leave some pair of shapes sharing fewer than
//! [`MIN_SHARED`] keypoints, or the shape itself with fewer; the walk goes on to the next
//! candidate until the requested number is dropped or the candidates run out, and the outcome
//! says how many were dropped and how many were refused.

use std::collections::BTreeSet;
use std::path::Path;

use crate::math::Vec3;
use crate::mesh::io::{read_mesh, read_vts_checked, IndexBase};
use crate::mesh::VertexId;

use super::error::EvalError;
use super::keypoints::Keypoints;

/// No pair of shapes is left with fewer shared keypoints than this (nor a shape with fewer).
pub const MIN_SHARED: usize = 3;

/// The template points of one shape: vertex and position of each (index = template point).
#[derive(Debug, Clone, PartialEq)]
pub struct TemplateShape {
    /// 0-based vertex of each template point, `(K)`.
    pub points: Vec<VertexId>,
    /// Position of each template point's vertex, `(K)`, mesh units.
    pub positions: Vec<Vec3>,
}

impl TemplateShape {
    /// Reads a mesh and its template file, checking every index against the mesh's vertex count.
    /// Errors name the file (the mesh, or the template file).
    pub fn read(mesh_path: &Path, template_path: &Path, base: IndexBase) -> Result<Self, EvalError> {
        let mesh = read_mesh(mesh_path).map_err(|e| EvalError::io(mesh_path, e.kind))?;
        let points = read_vts_checked(template_path, base, mesh.n_vertices())
            .map_err(|e| EvalError::io(template_path, e.kind))?;
        let v = mesh.vertices();
        let positions = points.iter().map(|&p| v[p as usize]).collect();
        Ok(Self { points, positions })
    }

    /// Number of template points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True without template points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

/// The most common of `lengths` (ties: the one seen first); `None` when empty. Template files
/// whose length differs from it are the broken ones.
pub fn common_length(lengths: impl IntoIterator<Item = usize>) -> Option<usize> {
    let mut counts: Vec<(usize, usize)> = Vec::new();
    for l in lengths {
        match counts.iter_mut().find(|(v, _)| *v == l) {
            Some((_, c)) => *c += 1,
            None => counts.push((l, 1)),
        }
    }
    // `max_by_key` keeps the last maximum: scan reversed so the first seen wins a tie.
    counts.iter().rev().max_by_key(|(_, c)| *c).map(|&(v, _)| v)
}

/// `count` indices into `points`, farthest-point sampled (Euclidean): the first is the point
/// farthest from the mean of all points, each next one the point farthest from those chosen.
/// Ties go to the lowest index, so the result is deterministic. Coincident points (two template
/// points on one vertex) are only chosen once every other point is at distance 0.
pub fn farthest_point_sample(points: &[Vec3], count: usize) -> Result<Vec<usize>, EvalError> {
    if count > points.len() {
        return Err(EvalError::KeypointCount { requested: count, available: points.len() });
    }
    if count == 0 {
        return Ok(Vec::new());
    }
    let mean = points.iter().fold(Vec3::zeros(), |a, p| a + p) / points.len() as f64;
    let start = points
        .iter()
        .enumerate()
        .fold((0, f64::NEG_INFINITY), |best, (i, p)| {
            let d = (p - mean).norm_squared();
            if d > best.1 {
                (i, d)
            } else {
                best
            }
        })
        .0;
    let chosen = crate::geometry::farthest::farthest_points(points, count, start);
    Ok(chosen)
}

/// Which annotations [`drop_annotations`] removed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DropOutcome {
    /// Per shape (in input order), the dropped ids.
    pub dropped: Vec<BTreeSet<u64>>,
    /// round(missing × shapes × ids): the number asked for.
    pub requested: usize,
    /// Candidates kept because dropping them would break [`MIN_SHARED`] (among those visited).
    pub refused: usize,
}

impl DropOutcome {
    /// Annotations dropped in all.
    pub fn n_dropped(&self) -> usize {
        self.dropped.iter().map(BTreeSet::len).sum()
    }
}

/// Place of annotation (shape `name`, keypoint `id`) in the drop order of `seed`.
fn drop_rank(seed: u64, name: &str, id: u64) -> u64 {
    crate::seed::hashed_seed(b"neuromorph keypoint drop\0", seed, &[name.as_bytes(), &[0], &id.to_le_bytes()])
}

/// Drops round(`missing` × shapes × ids) of the (shape, id) annotations of `names` (every shape
/// starts with all `ids`), chosen by `seed` as described in the module docs, never leaving a pair
/// of shapes (or a shape) with fewer than [`MIN_SHARED`] keypoints. `missing` ∈ [0, 1).
pub fn drop_annotations(names: &[&str], ids: &[u64], missing: f64, seed: u64) -> Result<DropOutcome, EvalError> {
    if !(0.0..1.0).contains(&missing) {
        return Err(EvalError::Config { field: "missing", message: format!("{missing} is not in [0, 1)") });
    }
    let n = names.len();
    let requested = (missing * (n * ids.len()) as f64).round() as usize;
    let mut dropped = vec![BTreeSet::new(); n];
    let mut kept = vec![ids.len(); n];
    // shared[s * n + t]: keypoints s and t both still have.
    let mut shared = vec![ids.len(); n * n];
    let mut candidates: Vec<(u64, usize, u64)> =
        (0..n).flat_map(|s| ids.iter().map(move |&k| (drop_rank(seed, names[s], k), s, k))).collect();
    candidates.sort_unstable();
    let mut refused = 0;
    let mut done = 0;
    for &(_, s, k) in &candidates {
        if done == requested {
            break;
        }
        let others: Vec<usize> = (0..n).filter(|&t| t != s && !dropped[t].contains(&k)).collect();
        if kept[s] <= MIN_SHARED || others.iter().any(|&t| shared[s * n + t] <= MIN_SHARED) {
            refused += 1;
            continue;
        }
        dropped[s].insert(k);
        kept[s] -= 1;
        for t in others {
            shared[s * n + t] -= 1;
            shared[t * n + s] -= 1;
        }
        done += 1;
    }
    Ok(DropOutcome { dropped, requested, refused })
}

/// The keypoints of one shape: id k → `points[k]` for each of `ids` not in `dropped`.
pub fn shape_keypoints(points: &[VertexId], ids: &[u64], dropped: &BTreeSet<u64>) -> Result<Keypoints, EvalError> {
    let mut pairs = Vec::with_capacity(ids.len());
    for &k in ids.iter().filter(|k| !dropped.contains(k)) {
        let v = usize::try_from(k)
            .ok()
            .and_then(|i| points.get(i))
            .copied()
            .ok_or_else(|| EvalError::KeypointCount { requested: k as usize + 1, available: points.len() })?;
        pairs.push((k, v));
    }
    Keypoints::new(pairs)
}

/// The stand-in of a whole collection.
#[derive(Debug, Clone, PartialEq)]
pub struct DerivedKeypoints {
    /// Keypoint ids = template points, in farthest-point order.
    pub ids: Vec<u64>,
    /// Per shape, its keypoints.
    pub keypoints: Vec<Keypoints>,
    /// The dropped annotations.
    pub drops: DropOutcome,
}

/// Keypoints of every shape of `shapes` (name, template points; equal lengths): ids sampled on
/// `shapes[reference]`, then `missing` of the annotations dropped with `seed`.
pub fn derive_keypoints(
    shapes: &[(&str, &TemplateShape)],
    reference: usize,
    count: usize,
    missing: f64,
    seed: u64,
) -> Result<DerivedKeypoints, EvalError> {
    let r = shapes.get(reference).ok_or(EvalError::EmptyPointSet { what: "reference shape" })?;
    let ids: Vec<u64> = farthest_point_sample(&r.1.positions, count)?.into_iter().map(|i| i as u64).collect();
    let names: Vec<&str> = shapes.iter().map(|s| s.0).collect();
    let drops = drop_annotations(&names, &ids, missing, seed)?;
    let keypoints = shapes
        .iter()
        .zip(&drops.dropped)
        .map(|((_, t), d)| shape_keypoints(&t.points, &ids, d))
        .collect::<Result<_, _>>()?;
    Ok(DerivedKeypoints { ids, keypoints, drops })
}

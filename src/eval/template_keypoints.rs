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

#[cfg(test)]
mod tests {
    use super::*;

    /// A 10 × 10 grid in the plane z = 0, unit spacing.
    fn grid() -> Vec<Vec3> {
        (0..100).map(|i| Vec3::new((i % 10) as f64, (i / 10) as f64, 0.0)).collect()
    }

    fn min_pairwise(points: &[Vec3], idx: &[usize]) -> f64 {
        let mut m = f64::INFINITY;
        for (a, &i) in idx.iter().enumerate() {
            for &j in &idx[a + 1..] {
                m = m.min((points[i] - points[j]).norm());
            }
        }
        m
    }

    #[test]
    fn farthest_point_sampling_is_spread_and_deterministic() {
        let g = grid();
        let s = farthest_point_sample(&g, 4).unwrap();
        // The first is a corner (farthest from the centre; ties → lowest index: (0, 0)), then the
        // opposite corner, then the two others.
        assert_eq!(s, vec![0, 99, 9, 90]);
        let s9 = farthest_point_sample(&g, 9).unwrap();
        assert_eq!(&s9[..4], &s[..]);
        assert_eq!(s9.iter().collect::<BTreeSet<_>>().len(), 9);
        // Nine points on a 10 × 10 grid: spacing at least 4 (a 3 × 3 lattice of step 4.5 would
        // give 4.5; FPS is within a factor 2 of the optimum).
        assert!(min_pairwise(&g, &s9) >= 4.0, "{}", min_pairwise(&g, &s9));
        // Far better spread than the first nine indices (one row, spacing 1).
        assert_eq!(min_pairwise(&g, &(0..9).collect::<Vec<_>>()), 1.0);
        assert_eq!(farthest_point_sample(&g, 9).unwrap(), s9);
        // A translated copy gives the same choice (centred first).
        let moved: Vec<Vec3> = g.iter().map(|p| p + Vec3::new(100.0, -5.0, 3.0)).collect();
        assert_eq!(farthest_point_sample(&moved, 9).unwrap(), s9);
        // Coincident points: a duplicate is never chosen before every distinct point is.
        let mut dup = g.clone();
        dup.push(g[0]);
        let all = farthest_point_sample(&dup, 100).unwrap();
        assert!(!all.contains(&100));
        assert!(matches!(farthest_point_sample(&g, 101), Err(EvalError::KeypointCount { requested: 101, .. })));
        assert!(farthest_point_sample(&g, 0).unwrap().is_empty());
    }

    #[test]
    fn dropping_is_seeded_exact_and_keeps_three_shared() {
        let names = ["a", "b", "c", "d", "e"];
        let ids: Vec<u64> = (0..20).map(|i| i * 7).collect();
        let o = drop_annotations(&names, &ids, 0.1, 42).unwrap();
        assert_eq!((o.requested, o.n_dropped(), o.refused), (10, 10, 0));
        assert_eq!(o, drop_annotations(&names, &ids, 0.1, 42).unwrap(), "same seed, same drops");
        assert_ne!(o.dropped, drop_annotations(&names, &ids, 0.1, 43).unwrap().dropped);
        assert!(o.dropped.iter().flatten().all(|k| ids.contains(k)));
        // Independent of the order of the shapes.
        let rev: Vec<&str> = names.iter().rev().copied().collect();
        let r = drop_annotations(&rev, &ids, 0.1, 42).unwrap();
        let back: Vec<_> = r.dropped.into_iter().rev().collect();
        assert_eq!(back, o.dropped);
        assert_eq!(drop_annotations(&names, &ids, 0.0, 42).unwrap().n_dropped(), 0);

        // Asking for almost everything: the floor of 3 shared keypoints per pair holds, and the
        // outcome says how many were refused.
        let o = drop_annotations(&names, &ids, 0.95, 7).unwrap();
        assert_eq!(o.requested, 95);
        assert!(o.n_dropped() < 95 && o.refused > 0, "{} dropped, {} refused", o.n_dropped(), o.refused);
        for s in 0..names.len() {
            for t in s + 1..names.len() {
                let shared = ids.iter().filter(|k| !o.dropped[s].contains(k) && !o.dropped[t].contains(k)).count();
                assert!(shared >= MIN_SHARED, "{s}-{t}: {shared}");
            }
        }
        // One shape alone keeps at least three.
        let o = drop_annotations(&["x"], &ids, 0.99, 1).unwrap();
        assert_eq!(o.n_dropped(), 20 - MIN_SHARED);
        assert!(drop_annotations(&names, &ids, 1.0, 1).is_err());
        assert!(drop_annotations(&names, &ids, -0.1, 1).is_err());
        assert!(drop_annotations(&names, &ids, f64::NAN, 1).is_err());
    }

    #[test]
    fn derived_keypoints_follow_the_template() {
        let g = grid();
        let a = TemplateShape { points: (0..100).collect(), positions: g.clone() };
        // Shape b: template point k on vertex 99 − k.
        let b = TemplateShape { points: (0..100).rev().collect(), positions: g.iter().rev().copied().collect() };
        let d = derive_keypoints(&[("a", &a), ("b", &b)], 0, 4, 0.25, 3).unwrap();
        assert_eq!(d.ids, vec![0, 99, 9, 90]);
        assert_eq!(d.drops.n_dropped(), 2);
        for (kp, t) in d.keypoints.iter().zip([&a, &b]) {
            for (id, v) in kp.iter() {
                assert_eq!(v, t.points[id as usize]);
            }
        }
        let (shared, _, _) = d.keypoints[0].shared_with(&d.keypoints[1]);
        assert!(shared.len() >= MIN_SHARED);
        assert_eq!(d.keypoints[0].len() + d.keypoints[1].len(), 8 - 2);
        // The ids come from the reference shape: b's positions are a's reversed, so its FPS
        // starts at its own lowest index of the farthest corner.
        let d_b = derive_keypoints(&[("a", &a), ("b", &b)], 1, 4, 0.0, 3).unwrap();
        assert_eq!(d_b.ids, vec![0, 99, 9, 90]);
        assert!(derive_keypoints(&[("a", &a)], 1, 4, 0.0, 3).is_err());
        assert!(matches!(
            shape_keypoints(&[1, 2], &[0, 5], &BTreeSet::new()),
            Err(EvalError::KeypointCount { requested: 6, available: 2 })
        ));
    }

    #[test]
    fn reading_checks_range_and_names_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let mesh = dir.path().join("m.off");
        std::fs::write(&mesh, "OFF\n4 2 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 1 2\n3 0 1 3\n").unwrap();
        let vts = dir.path().join("m.vts");
        std::fs::write(&vts, "1\n4\n2\n").unwrap();
        let t = TemplateShape::read(&mesh, &vts, IndexBase::One).unwrap();
        assert_eq!(t.points, vec![0, 3, 1]);
        assert_eq!(t.positions[1], Vec3::new(0.0, 0.0, 1.0));
        // 0-based, 4 is out of range for 4 vertices.
        let e = TemplateShape::read(&mesh, &vts, IndexBase::Zero).unwrap_err().to_string();
        assert!(e.contains("m.vts") && !e.contains('\n'), "{e}");
        let e = TemplateShape::read(&mesh, &dir.path().join("none.vts"), IndexBase::One).unwrap_err().to_string();
        assert!(e.contains("none.vts"), "{e}");
        let e = TemplateShape::read(&dir.path().join("none.off"), &vts, IndexBase::One).unwrap_err().to_string();
        assert!(e.contains("none.off"), "{e}");
        assert_eq!(common_length([5, 3, 3, 5, 4]), Some(5));
        assert_eq!(common_length([3, 5, 5]), Some(5));
        assert_eq!(common_length([]), None);
    }
}

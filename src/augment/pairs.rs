//! Which (source, target) pairs an augment run interpolates, including `nearest = k`: each shape
//! with its k nearest shapes in the D2 pose descriptor.
//!
//! D2 (Osada et al., *Shape distributions*, 2002) is the histogram of distances between random
//! pairs of surface points. Computed on the shape after the official normalisation (centred,
//! total area 0.44), it ignores translation, rotation, scale and triangulation, and it follows the
//! pose: spreading the limbs moves mass to long distances, folding them to short ones. So shapes
//! close in D2 are close in pose and proportions, which is what makes a short, plausible
//! interpolation. Distances between descriptors are L1 (both histograms sum to 1, so 0..2).

use serde::{Deserialize, Serialize};

use crate::geometry::{normalize_official, sample_surface, OFFICIAL_TOTAL_AREA};
use crate::mesh::Mesh;

/// Point pairs drawn per shape for its D2 histogram.
pub const D2_PAIRS: usize = 20_000;
/// Histogram bins.
pub const D2_BINS: usize = 64;
/// Upper edge of the last bin: distances of an area-0.44 shape (a body is ≈ 1.2 long) stay below.
pub const D2_MAX_DISTANCE: f64 = 2.0;

/// Which pairs, among the shapes in their order.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PairChoice {
    /// (i, j) for i < j: n(n−1)/2 pairs.
    #[default]
    Unordered,
    /// (i, j) for all i ≠ j: n(n−1) pairs.
    Ordered,
    /// Explicit `[source, target]` name pairs.
    List(Vec<[String; 2]>),
    /// (i, j) for the k shapes j ≠ i nearest to i in the D2 descriptor, nearest first: n·k pairs
    /// (both directions when two shapes are each other's neighbours).
    Nearest(usize),
}

impl PairChoice {
    /// Short label (`unordered`, `ordered`, `list`, `nearest`).
    pub fn label(&self) -> &'static str {
        match self {
            Self::Unordered => "unordered",
            Self::Ordered => "ordered",
            Self::List(_) => "list",
            Self::Nearest(_) => "nearest",
        }
    }

    /// True when the pairs depend on the shapes' geometry (their descriptors).
    pub fn needs_descriptors(&self) -> bool {
        matches!(self, Self::Nearest(_))
    }

    /// (source, target) indices into `names`. `descriptors` (one per shape, `None` for a shape that
    /// failed to load) is only read by `nearest`; a shape without one has no nearest pairs and is
    /// never chosen as a neighbour. List entries naming unknown shapes are errors.
    pub fn pairs(&self, names: &[String], descriptors: &[Option<Vec<f64>>]) -> Result<Vec<(usize, usize)>, String> {
        let n = names.len();
        Ok(match self {
            Self::Unordered => (0..n).flat_map(|i| (i + 1..n).map(move |j| (i, j))).collect(),
            Self::Ordered => (0..n).flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j))).collect(),
            Self::List(l) => {
                let at = |s: &str| {
                    names.iter().position(|x| x == s).ok_or_else(|| format!("pair shape {s:?} is not among the shapes"))
                };
                l.iter().map(|[a, b]| Ok((at(a)?, at(b)?))).collect::<Result<_, String>>()?
            }
            Self::Nearest(k) => {
                let mut out = Vec::new();
                for i in 0..n {
                    let Some(di) = descriptors.get(i).and_then(|d| d.as_ref()) else { continue };
                    let mut near: Vec<(f64, usize)> = (0..n)
                        .filter(|&j| j != i)
                        .filter_map(|j| Some((l1(di, descriptors.get(j)?.as_ref()?), j)))
                        .collect();
                    near.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                    out.extend(near.into_iter().take(*k).map(|(_, j)| (i, j)));
                }
                out
            }
        })
    }
}

fn l1(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum()
}

/// The D2 histogram of `mesh` (after the official normalisation), `(D2_BINS)`, summing to 1:
/// [`D2_PAIRS`] distances between points drawn by area from `seed`; longer distances fall in
/// the last bin. `None` for a mesh without area.
pub fn d2_descriptor(mesh: &Mesh, seed: u64) -> Option<Vec<f64>> {
    let (norm, _) = normalize_official(mesh, OFFICIAL_TOTAL_AREA).ok()?;
    let s = sample_surface(&norm, 2 * D2_PAIRS, seed)?;
    let mut h = vec![0.0; D2_BINS];
    for p in s.points.chunks_exact(2) {
        let d = (p[0] - p[1]).norm();
        let bin = ((d / D2_MAX_DISTANCE) * D2_BINS as f64) as usize;
        h[bin.min(D2_BINS - 1)] += 1.0;
    }
    h.iter_mut().for_each(|v| *v /= D2_PAIRS as f64);
    Some(h)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(n: usize) -> Vec<String> {
        (0..n).map(|i| format!("s{i}")).collect()
    }

    #[test]
    fn counts_and_order_of_the_pair_choices() {
        let n = names(5);
        assert_eq!(PairChoice::Unordered.pairs(&n, &[]).unwrap().len(), 10);
        assert_eq!(PairChoice::Ordered.pairs(&n, &[]).unwrap().len(), 20);
        let l = PairChoice::List(vec![["s3".into(), "s1".into()]]);
        assert_eq!(l.pairs(&n, &[]).unwrap(), [(3, 1)]);
        assert!(PairChoice::List(vec![["s3".into(), "x".into()]]).pairs(&n, &[]).is_err());
        // 1-D "descriptors": each shape's nearest are its neighbours on the line.
        let d: Vec<Option<Vec<f64>>> = [0.0, 1.0, 3.0, 7.0, 8.0].iter().map(|&x| Some(vec![x])).collect();
        let p = PairChoice::Nearest(2).pairs(&n, &d).unwrap();
        assert_eq!(p, [(0, 1), (0, 2), (1, 0), (1, 2), (2, 1), (2, 0), (3, 4), (3, 2), (4, 3), (4, 2)]);
        let mut d2 = d.clone();
        d2[1] = None;
        let p = PairChoice::Nearest(1).pairs(&n, &d2).unwrap();
        assert_eq!(p, [(0, 2), (2, 0), (3, 4), (4, 3)]);
    }

    #[test]
    fn d2_ignores_rigid_motion_and_scale_and_sees_pose() {
        let v: Vec<[f64; 3]> =
            (0..8).map(|i| [(i & 1) as f64 - 0.5, ((i >> 1) & 1) as f64 - 0.5, ((i >> 2) & 1) as f64 - 0.5]).collect();
        let f: Vec<[u32; 3]> = vec![
            [0, 2, 1],
            [1, 2, 3],
            [4, 5, 6],
            [5, 7, 6],
            [0, 1, 4],
            [1, 5, 4],
            [2, 6, 3],
            [3, 6, 7],
            [0, 4, 2],
            [2, 4, 6],
            [1, 3, 5],
            [3, 7, 5],
        ];
        let mesh = Mesh::from_arrays(&v, &f).unwrap();
        let moved = Mesh::from_arrays(
            &v.iter().map(|p| [3.0 * p[2] + 1.0, 3.0 * p[0] - 2.0, 3.0 * p[1]]).collect::<Vec<_>>(),
            &f,
        )
        .unwrap();
        let stretched = Mesh::from_arrays(&v.iter().map(|p| [4.0 * p[0], p[1], p[2]]).collect::<Vec<_>>(), &f).unwrap();
        let a = d2_descriptor(&mesh, 1).unwrap();
        let b = d2_descriptor(&moved, 1).unwrap();
        let c = d2_descriptor(&stretched, 1).unwrap();
        assert!((a.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        // Same seed, same sampled faces and weights: equal up to rounding of the moved points.
        assert!(l1(&a, &b) < 0.01, "{}", l1(&a, &b));
        assert!(l1(&a, &c) > 0.3, "{}", l1(&a, &c));
    }
}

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

/// The L1 distance between two descriptor vectors.
pub fn l1(a: &[f64], b: &[f64]) -> f64 {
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

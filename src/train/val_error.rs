//! Test error during training: the mean geodesic error of the network's hard correspondences on
//! a fixed subset of validation pairs, measured at every validation and logged beside the losses
//! (`val_error` in `train_log.csv`), so a learning curve costs one cheap pass per validation.
//!
//! The measure is the evaluation protocol (spec §7.1) carried to the training sub-meshes, where
//! the geodesics already are: for every Y sub-vertex with a ground-truth point, the official
//! `assignmentinv` (column argmax of Π, no rotation, no remeshing — exactly what `match` runs)
//! gives an X sub-vertex; its error is the X sub-mesh geodesic distance to the X sub-vertex
//! nearest (in 3-D) to the true full-resolution vertex, divided by √area of the X sub-mesh. The
//! rounding of the truth to the nearest sub-vertex puts a floor under the figure (about half an
//! edge, ≈ 0.02 at 600 vertices); it tracks the full-resolution error of `evaluate`, which
//! remains the figure to report.

use std::path::{Path, PathBuf};

use candle_core::Device;
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use serde::{Deserialize, Serialize};

use crate::geometry::total_area;
use crate::mesh::io::{read_vts_checked, IndexBase};
use crate::mesh::Mesh;
use crate::model::NeuroMorph;

use super::dataset::{PairDataset, TrainShape};
use super::error::{Result, TrainError};

/// Where the validation shapes' ground truth comes from.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum ValTruthSpec {
    /// All validation meshes share one triangulation: vertex k of X is vertex k of Y.
    SharedTopology,
    /// Template files `<dir>/<stem>.<extension>`: line k holds the vertex of this shape that
    /// template point k lands on (FAUST_r `.vts`, 0-based; SMAL_r, 1-based).
    Template {
        /// Folder of the files.
        dir: PathBuf,
        /// File extension (default `vts`).
        #[serde(default = "default_extension")]
        extension: String,
        /// Indices start at 1 (default false).
        #[serde(default)]
        one_based: bool,
    },
}

fn default_extension() -> String {
    "vts".into()
}

/// The ground truth of one validation shape, carried to its sub-mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct ShapeTruth {
    /// `(n_sub)` template point of every sub-vertex (`u32::MAX`: none).
    pub sub_to_template: Vec<u32>,
    /// `(n_template)` the sub-vertex nearest to where each template point lands.
    pub template_to_sub: Vec<u32>,
    /// √(area) of the sub-mesh (the normalisation of the error).
    pub sqrt_area: f64,
}

/// No template point.
const NONE: u32 = u32::MAX;

impl ShapeTruth {
    /// From the full mesh as read (`original`), the full index of every sub-vertex (`samples`),
    /// the sub-mesh and the template file (`None`: shared topology, template point = full vertex).
    /// Nearest is taken in the original coordinates, where the sub-vertices are the full vertices
    /// `samples` (the preprocessing normalisation is a similarity, so the nearest vertex is the same).
    pub fn new(original: &Mesh, samples: &[u32], sub: &Mesh, template: Option<&[u32]>) -> Result<Self> {
        let n_full = original.n_vertices();
        if samples.len() != sub.n_vertices() || samples.iter().any(|&s| s as usize >= n_full) {
            return Err(TrainError::Dataset(format!(
                "ground truth: {} samples for a {}-vertex sub-mesh of a {n_full}-vertex mesh",
                samples.len(),
                sub.n_vertices()
            )));
        }
        let identity: Vec<u32>;
        let lands: &[u32] = match template {
            Some(t) => t,
            None => {
                identity = (0..n_full as u32).collect();
                &identity
            }
        };
        // Full vertex → template point (the first one landing there).
        let mut full_to_template = vec![NONE; n_full];
        for (k, &v) in lands.iter().enumerate().rev() {
            full_to_template[v as usize] = k as u32;
        }
        let sub_to_template = samples.iter().map(|&s| full_to_template[s as usize]).collect();
        let rows: Vec<[f64; 3]> = samples
            .iter()
            .map(|&s| {
                let p = original.vertices()[s as usize];
                [p.x, p.y, p.z]
            })
            .collect();
        let tree: ImmutableKdTree<f64, 3> = ImmutableKdTree::new_from_slice(&rows);
        let template_to_sub = lands
            .iter()
            .map(|&v| {
                let p = original.vertices()[v as usize];
                tree.nearest_one::<SquaredEuclidean>(&[p.x, p.y, p.z]).item as u32
            })
            .collect();
        Ok(Self { sub_to_template, template_to_sub, sqrt_area: total_area(sub).sqrt() })
    }

    /// Reads a shape's ground truth: its mesh file and, for a template, `<dir>/<stem>.<ext>`.
    pub fn load(mesh_file: &Path, samples: &[u32], sub: &Mesh, spec: &ValTruthSpec) -> Result<Self> {
        let original = crate::mesh::io::read_mesh(mesh_file).map_err(|e| TrainError::dataset("ground truth", e))?;
        let template = match spec {
            ValTruthSpec::SharedTopology => None,
            ValTruthSpec::Template { dir, extension, one_based } => {
                let stem = mesh_file.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
                let path = dir.join(format!("{stem}.{extension}"));
                let base = if *one_based { IndexBase::One } else { IndexBase::Zero };
                Some(
                    read_vts_checked(&path, base, original.n_vertices())
                        .map_err(|e| TrainError::dataset("ground truth", e))?,
                )
            }
        };
        Self::new(&original, samples, sub, template.as_deref())
    }
}

/// The fixed pairs and the truth of every validation shape.
#[derive(Debug, Clone)]
pub struct ValErrorSet {
    /// Indices of the measured pairs in the validation set (X ≠ Y).
    pairs: Vec<usize>,
    /// Per validation shape.
    truths: Vec<ShapeTruth>,
    /// At most this many points per pair (evenly strided).
    max_points: usize,
}

/// What one measurement gives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValError {
    /// Mean normalised geodesic error over all measured points of all pairs.
    pub mean: f64,
    /// Fraction of points with error ≤ 0.05.
    pub under_005: f64,
}

impl ValErrorSet {
    /// `n_pairs` pairs of distinct shapes in the validation set's fixed order (the first of the
    /// epoch-0 order, the same the validation loss starts with), up to `max_points` points each.
    pub fn new(val: &PairDataset, truths: Vec<ShapeTruth>, n_pairs: usize, max_points: usize) -> Result<Self> {
        if truths.len() != val.shapes().len() {
            return Err(TrainError::Dataset(format!(
                "ground truth for {} of {} validation shapes",
                truths.len(),
                val.shapes().len()
            )));
        }
        for (t, s) in truths.iter().zip(val.shapes()) {
            if t.sub_to_template.len() != s.sub.n_vertices()
                || t.template_to_sub.iter().any(|&v| v as usize >= s.sub.n_vertices())
            {
                return Err(TrainError::Dataset(format!("{}: ground truth does not fit the sub-mesh", s.name)));
            }
            if s.geodesics.is_none() {
                return Err(TrainError::Dataset(format!("{}: no sub-mesh geodesics for the test error", s.name)));
            }
        }
        let pairs: Vec<usize> = val
            .epoch_order(0, None)
            .into_iter()
            .filter(|&k| {
                let (i, j) = val.pair(k);
                i != j
            })
            .take(n_pairs.max(1))
            .collect();
        if pairs.is_empty() {
            return Err(TrainError::Dataset("the test error needs two validation shapes".into()));
        }
        Ok(Self { pairs, truths, max_points: max_points.max(1) })
    }

    /// Number of measured pairs.
    pub fn n_pairs(&self) -> usize {
        self.pairs.len()
    }

    /// Measures the current model.
    pub fn measure(&self, model: &NeuroMorph, val: &PairDataset, device: &Device) -> Result<ValError> {
        let (mut sum, mut under, mut count) = (0.0f64, 0usize, 0usize);
        for &k in &self.pairs {
            let (i, j) = val.pair(k);
            let (sx, sy) = (&val.shapes()[i], &val.shapes()[j]);
            let (tx, ty) = (&self.truths[i], &self.truths[j]);
            let pred = crate::infer::predict(model, &as_prepared(sx), &as_prepared(sy), device)
                .map_err(|e| TrainError::dataset(format!("test error of {} → {}", sx.name, sy.name), e))?;
            let dx = sx.geodesics.as_ref().ok_or_else(|| TrainError::Dataset(format!("{}: no geodesics", sx.name)))?;
            let points: Vec<usize> = (0..sy.sub.n_vertices()).filter(|&v| ty.sub_to_template[v] != NONE).collect();
            let stride = points.len().div_ceil(self.max_points).max(1);
            for &v in points.iter().step_by(stride) {
                let Some(&truth) = tx.template_to_sub.get(ty.sub_to_template[v] as usize) else { continue };
                let got = pred.assignmentinv[v] as usize;
                let e = f64::from(dx.data[got * dx.n + truth as usize]) / tx.sqrt_area;
                sum += e;
                under += usize::from(e <= 0.05);
                count += 1;
            }
        }
        if count == 0 {
            return Err(TrainError::Dataset("the test error found no ground-truth points".into()));
        }
        Ok(ValError { mean: sum / count as f64, under_005: under as f64 / count as f64 })
    }
}

/// A training shape seen as an already prepared inference input (its sub-mesh is the full mesh).
pub(crate) fn as_prepared(s: &TrainShape) -> crate::infer::PreparedShape {
    crate::infer::PreparedShape {
        name: s.name.clone(),
        original: s.sub.clone(),
        norm: crate::geometry::NormalizeParams { center: [0.0; 3], scale: 1.0 },
        full: s.sub.clone(),
        sub: s.sub.clone(),
        samples: (0..s.sub.n_vertices() as u32).collect(),
    }
}

//! Training pairs (spec §1.5, §5): all ordered pairs of a shape collection (self-pairs optional);
//! each draw takes an independent random remeshing of X and of Y and one shared rotation about
//! the data set's up-axis, recomputes the (official) normals after the rotation, and restricts the
//! clamped sub-mesh geodesics to the drawn vertices.
//!
//! Every draw is a pure function of `(seed, epoch, pair index)` and the order of an epoch of
//! `(seed, epoch)`, so any epoch can be regenerated and a run resumed mid-epoch.

use candle_core::{DType, Device, Tensor};
use rand::seq::SliceRandom;
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::geometry::geodesic::DistanceMatrix;
use crate::geometry::{rotation_about_axis, vertex_normals_neuromorph, Axis, Remeshing};
use crate::mesh::Mesh;
use crate::model::loss::ArapGraph;
use crate::model::{PairInput, ShapeInput};

use super::error::{Result, TrainError};
use super::rng::derived_rng;

/// One preprocessed training shape: the sub-mesh, its remeshings and its geodesics.
#[derive(Debug, Clone)]
pub struct TrainShape {
    /// Shape name (the input file's stem).
    pub name: String,
    /// The (≈2000-vertex) sub-mesh, official normalisation.
    pub sub: Mesh,
    /// Random remeshings of the sub-mesh; empty = always the sub-mesh itself.
    pub remeshings: Vec<Remeshing>,
    /// Sub-mesh geodesics with the loader clamp (> 1e2 → 2) applied; `None` = no geodesic loss.
    pub geodesics: Option<DistanceMatrix>,
    /// `(n)` full-mesh vertex of every sub-mesh vertex (identity when built from parts).
    pub samples: Vec<u32>,
}

impl TrainShape {
    /// A shape from its parts; `geodesics` (raw, unclamped) must be `(n, n)` for the sub-mesh,
    /// every remeshing index in range.
    pub fn new(
        name: String,
        sub: Mesh,
        remeshings: Vec<Remeshing>,
        geodesics: Option<&DistanceMatrix>,
    ) -> Result<Self> {
        let n = sub.n_vertices();
        if let Some(d) = geodesics {
            if d.n != n || d.data.len() != n * n {
                return Err(TrainError::Dataset(format!(
                    "{name}: geodesic matrix is {}×{} for a {n}-vertex sub-mesh",
                    d.n, d.n
                )));
            }
        }
        for (k, r) in remeshings.iter().enumerate() {
            if let Some(&bad) = r.idx.iter().find(|&&i| i as usize >= n) {
                return Err(TrainError::Dataset(format!("{name}: remeshing {k} refers to vertex {bad} of {n}")));
            }
            if let Some(f) = r.faces.iter().find(|f| f.iter().any(|&v| v as usize >= r.idx.len())) {
                return Err(TrainError::Dataset(format!(
                    "{name}: remeshing {k} has face {f:?} past its {} vertices",
                    r.idx.len()
                )));
            }
        }
        let samples = (0..n as u32).collect();
        Ok(Self { name, sub, remeshings, geodesics: geodesics.map(DistanceMatrix::clamped), samples })
    }

    /// From a preprocessing artifact (spec §1: sub-mesh, remeshings, geodesics).
    pub fn from_artifact(a: &crate::preprocess::ShapeArtifact) -> Result<Self> {
        let mut s = Self::new(a.name.clone(), a.sub.clone(), a.remeshings.clone(), Some(&a.geodesics))?;
        if a.samples.len() != s.sub.n_vertices() {
            return Err(TrainError::Dataset(format!(
                "{}: {} samples for a {}-vertex sub-mesh",
                a.name,
                a.samples.len(),
                s.sub.n_vertices()
            )));
        }
        s.samples = a.samples.clone();
        Ok(s)
    }

    /// Preprocesses an in-memory mesh exactly as the preprocessing stage does
    /// ([`crate::preprocess::preprocess_shape`]).
    pub fn from_mesh(name: &str, mesh: &Mesh, cfg: &crate::preprocess::PreprocessConfig) -> Result<Self> {
        let mut a = crate::preprocess::preprocess_shape(mesh, cfg)
            .map_err(|e| TrainError::dataset(format!("{name}: preprocessing"), e))?;
        a.name = name.to_string();
        Self::from_artifact(&a)
    }
}

/// How pairs are formed and augmented.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DatasetConfig {
    /// Include the pairs (i, i) (official: yes).
    pub self_pairs: bool,
    /// Draw a random remeshing of each shape per pair (official: yes); otherwise the sub-mesh.
    pub remesh: bool,
    /// Rotate X and Y by one shared random angle about `up_axis` (official: yes).
    pub rotate: bool,
    /// The up-axis of the data set (FAUST, SMAL: y; MANO: z).
    pub up_axis: Axis,
}

impl Default for DatasetConfig {
    fn default() -> Self {
        Self { self_pairs: true, remesh: true, rotate: true, up_axis: Axis::Y }
    }
}

/// One shape as drawn for a pair.
#[derive(Debug, Clone)]
pub struct ShapeSample {
    /// Shape name.
    pub name: String,
    /// Rotated vertices [n][3] (f32, as the network takes them).
    pub vert: Vec<[f32; 3]>,
    /// Official normals of the rotated vertices [n][3].
    pub normal: Vec<[f32; 3]>,
    /// Triangles over `vert`.
    pub faces: Vec<[u32; 3]>,
    /// Sub-mesh vertex of every drawn vertex (identity without remeshing).
    pub idx: Vec<u32>,
    /// Which remeshing was drawn (`None`: the sub-mesh).
    pub remeshing: Option<usize>,
    /// Clamped geodesics restricted to the drawn vertices, row-major [n·n] (if available).
    pub dist: Option<Vec<f32>>,
}

impl ShapeSample {
    /// Number of vertices.
    pub fn n(&self) -> usize {
        self.vert.len()
    }
}

/// One drawn training pair.
#[derive(Debug, Clone)]
pub struct PairSample {
    /// Index of the pair in the data set.
    pub pair: usize,
    /// Source X.
    pub x: ShapeSample,
    /// Target Y.
    pub y: ShapeSample,
    /// The shared rotation angle (radians; 0 without rotation).
    pub angle: f64,
}

/// Tensors of a pair for the network and the losses.
#[derive(Debug)]
pub struct PairTensors {
    /// Network input.
    pub input: PairInput,
    /// X's ARAP graph.
    pub arap: ArapGraph,
    /// (D_X [n,n], D_Y [m,m]) when both shapes carry geodesics.
    pub dist: Option<(Tensor, Tensor)>,
}

impl PairSample {
    /// The network input with `num_timesteps` intermediate steps, in `dtype` on `device`.
    pub fn tensors(&self, num_timesteps: usize, dtype: DType, device: &Device) -> Result<PairTensors> {
        let x = ShapeInput::from_arrays(&self.x.vert, &self.x.normal, &self.x.faces, dtype, device)?;
        let y = ShapeInput::from_arrays(&self.y.vert, &self.y.normal, &self.y.faces, dtype, device)?;
        let arap = ArapGraph::from_faces(self.x.n(), &self.x.faces)?;
        let dist = match (&self.x.dist, &self.y.dist) {
            (Some(dx), Some(dy)) => {
                let (n, m) = (self.x.n(), self.y.n());
                let dx = Tensor::from_slice(dx, (n, n), device)?.to_dtype(dtype)?;
                let dy = Tensor::from_slice(dy, (m, m), device)?.to_dtype(dtype)?;
                Some((dx, dy))
            }
            _ => None,
        };
        Ok(PairTensors { input: PairInput { x, y, num_timesteps }, arap, dist })
    }
}

/// All ordered pairs of a shape collection with the official augmentation.
#[derive(Debug, Clone)]
pub struct PairDataset {
    shapes: Vec<TrainShape>,
    pairs: Vec<(u32, u32)>,
    config: DatasetConfig,
    seed: u64,
    /// Domain prefix of the random streams (separates training from validation draws).
    domain: String,
}

impl PairDataset {
    /// Pairs `(i, j)` in the official order k → (⌊k/N⌋, k mod N), self-pairs dropped if disabled.
    /// `domain` names the random streams (`"train"`, `"val"`).
    pub fn new(shapes: Vec<TrainShape>, config: DatasetConfig, seed: u64, domain: &str) -> Result<Self> {
        let n = shapes.len();
        let pairs: Vec<(u32, u32)> = (0..n * n)
            .map(|k| ((k / n) as u32, (k % n) as u32))
            .filter(|&(i, j)| config.self_pairs || i != j)
            .collect();
        if pairs.is_empty() {
            return Err(TrainError::Dataset(format!("{n} shapes give no {domain} pairs")));
        }
        Ok(Self { shapes, pairs, config, seed, domain: domain.to_string() })
    }

    /// Number of pairs.
    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    /// Always false (construction rejects an empty set).
    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }

    /// The shapes.
    pub fn shapes(&self) -> &[TrainShape] {
        &self.shapes
    }

    /// Shape indices (X, Y) of pair `k`.
    pub fn pair(&self, k: usize) -> (usize, usize) {
        let (i, j) = self.pairs[k];
        (i as usize, j as usize)
    }

    /// The augmentation settings.
    pub fn config(&self) -> &DatasetConfig {
        &self.config
    }

    /// True when every shape has geodesics (the geodesic loss can run).
    pub fn has_geodesics(&self) -> bool {
        self.shapes.iter().all(|s| s.geodesics.is_some())
    }

    /// The pair order of `epoch`: a permutation of all pairs from `(seed, epoch)`, truncated to
    /// `limit` pairs when given (a random subset per epoch).
    pub fn epoch_order(&self, epoch: u64, limit: Option<usize>) -> Vec<usize> {
        let mut order: Vec<usize> = (0..self.len()).collect();
        let mut rng = derived_rng(&format!("{}.order", self.domain), self.seed, &[epoch]);
        order.shuffle(&mut rng);
        if let Some(l) = limit {
            order.truncate(l.max(1));
        }
        order
    }

    /// Draws pair `k` for `epoch`: remeshing of X, remeshing of Y, then the angle, all from the
    /// stream `(seed, epoch, k)`.
    pub fn draw(&self, epoch: u64, k: usize) -> Result<PairSample> {
        let (i, j) = self.pair(k);
        let mut rng = derived_rng(&format!("{}.draw", self.domain), self.seed, &[epoch, k as u64]);
        let rx = self.pick_remeshing(i, &mut rng);
        let ry = self.pick_remeshing(j, &mut rng);
        let angle = if self.config.rotate { rng.gen_range(0.0..std::f64::consts::TAU) } else { 0.0 };
        let x = self.sample_shape(i, rx, angle)?;
        let y = self.sample_shape(j, ry, angle)?;
        Ok(PairSample { pair: k, x, y, angle })
    }

    fn pick_remeshing(&self, s: usize, rng: &mut impl Rng) -> Option<usize> {
        let r = self.shapes[s].remeshings.len();
        (self.config.remesh && r > 0).then(|| rng.gen_range(0..r))
    }

    fn sample_shape(&self, s: usize, remeshing: Option<usize>, angle: f64) -> Result<ShapeSample> {
        let shape = &self.shapes[s];
        let (idx, faces): (Vec<u32>, Vec<[u32; 3]>) = match remeshing {
            Some(r) => (shape.remeshings[r].idx.clone(), shape.remeshings[r].faces.clone()),
            None => ((0..shape.sub.n_vertices() as u32).collect(), shape.sub.faces().to_vec()),
        };
        // v' = v·R (row vectors), applied before the normals as the official code does.
        let rt = rotation_about_axis(self.config.up_axis, angle).transpose();
        let verts = shape.sub.vertices();
        let vert: Vec<[f32; 3]> = idx
            .iter()
            .map(|&v| {
                let p = rt * verts[v as usize];
                [p.x as f32, p.y as f32, p.z as f32]
            })
            .collect();
        let normal = vertex_normals_neuromorph(&vert, &faces);
        let dist = match (&shape.geodesics, remeshing) {
            (Some(d), Some(_)) => Some(
                d.restrict(&idx)
                    .ok_or_else(|| TrainError::Dataset(format!("{}: remeshing index out of range", shape.name)))?
                    .data,
            ),
            (Some(d), None) => Some(d.data.clone()),
            (None, _) => None,
        };
        Ok(ShapeSample { name: shape.name.clone(), vert, normal, faces, idx, remeshing, dist })
    }
}

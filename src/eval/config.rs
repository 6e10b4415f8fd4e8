//! What an evaluation runs on: shapes, ground truth, pairs, methods, geodesics, curve, sequences.
//! Deserialises from the `[evaluate]` table of a pipeline TOML (unknown keys rejected).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::geometry::geodesic::GeodesicMethod;
use crate::mesh::io::IndexBase;

use super::baselines::{IdentityMap, MapFiles, MapProvider, NearestNeighbourMap, RandomMap};
use super::error::EvalError;

/// An evaluation run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvaluationConfig {
    /// Folder of the full-resolution shapes (`<shapes_dir>/<name>.<shape_extension>`).
    pub shapes_dir: PathBuf,
    /// Mesh file extension (off, obj, ply).
    #[serde(default = "default_shape_extension")]
    pub shape_extension: String,
    /// Shape names, in order (pairs are formed in this order).
    pub shapes: ShapeList,
    /// The ground truth.
    pub ground_truth: GroundTruthConfig,
    /// Which (source, target) pairs.
    #[serde(default)]
    pub pairs: PairSelection,
    /// Methods to score; each a predicted map or a baseline.
    pub methods: Vec<MethodConfig>,
    /// Geodesic distances.
    #[serde(default)]
    pub geodesics: GeodesicConfig,
    /// Cumulative curve and reported thresholds.
    #[serde(default)]
    pub curve: CurveConfig,
    /// Evaluate only this many ground-truth points per pair, evenly strided (`None`: all, the protocol).
    #[serde(default)]
    pub max_points: Option<usize>,
    /// Shape whose per-vertex mean error (over the pairs it is part of) is drawn as a heat map
    /// (`None`: the first shape).
    #[serde(default)]
    pub heat_map_shape: Option<String>,
    /// Interpolation sequences to measure (conformal distortion, MIPS, volume, Chamfer).
    #[serde(default)]
    pub sequences: Vec<SequenceConfig>,
}

fn default_shape_extension() -> String {
    "off".into()
}

impl EvaluationConfig {
    /// The FAUST_r protocol on the test split 080–099: template ground truth (0-based `.vts`),
    /// 190 unordered pairs, full-resolution fast marching; methods to be filled in.
    pub fn faust_r_test(faust_r_dir: impl Into<PathBuf>) -> Self {
        let d: PathBuf = faust_r_dir.into();
        Self {
            shapes_dir: d.join("shapes"),
            shape_extension: "off".into(),
            shapes: ShapeList::Range { first: 80, last: 99, width: 3 },
            ground_truth: GroundTruthConfig::Template {
                dir: d.join("correspondences"),
                extension: "vts".into(),
                one_based: false,
            },
            pairs: PairSelection::Unordered,
            methods: Vec::new(),
            geodesics: GeodesicConfig::default(),
            curve: CurveConfig::default(),
            max_points: None,
            heat_map_shape: None,
            sequences: Vec::new(),
        }
    }

    /// Checks what can be checked without reading files.
    pub fn validate(&self) -> Result<(), EvalError> {
        let names = self.shapes.names();
        if names.is_empty() {
            return Err(EvalError::Config { field: "shapes", message: "no shapes".into() });
        }
        ShapePairs { names: &names, pairs: Some(&self.pairs) }
            .validate()
            .map_err(|e| EvalError::Config { field: e.field(), message: e.to_string() })?;
        let mut labels = std::collections::HashSet::new();
        for m in &self.methods {
            if !labels.insert(m.label()) {
                return Err(EvalError::Config {
                    field: "methods",
                    message: format!("label {:?} used twice", m.label()),
                });
            }
        }
        let positive = |t: f64| t.is_finite() && t > 0.0;
        if self.curve.n_thresholds < 2
            || !positive(self.curve.max_threshold)
            || !self.curve.report_thresholds.iter().all(|&t| positive(t))
        {
            return Err(EvalError::Config {
                field: "curve",
                message: "need n_thresholds ≥ 2 and finite positive thresholds".into(),
            });
        }
        if self.max_points == Some(0) {
            return Err(EvalError::Config { field: "max_points", message: "must be positive".into() });
        }
        if let Some(h) = &self.heat_map_shape {
            if !names.contains(h) {
                return Err(EvalError::Config {
                    field: "heat_map_shape",
                    message: format!("{h:?} is not in `shapes`"),
                });
            }
        }
        Ok(())
    }

    /// `unordered`, `ordered` or `list`.
    pub fn pairs_label(&self) -> &'static str {
        self.pairs.label()
    }

    /// The ordered (source, target) pairs, as indices into `shapes`.
    pub fn pair_indices(&self) -> Vec<(usize, usize)> {
        self.pairs.indices(&self.shapes.names())
    }
}

/// Shape names: a list, or a zero-padded number range (FAUST_r `080`..`099`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ShapeList {
    /// Explicit names (file stems).
    Names(Vec<String>),
    /// `first..=last`, formatted with `width` digits.
    Range {
        /// First number.
        first: u32,
        /// Last number (included).
        last: u32,
        /// Zero-padded width.
        width: usize,
    },
}

impl ShapeList {
    /// The names, in order.
    pub fn names(&self) -> Vec<String> {
        match self {
            Self::Names(v) => v.clone(),
            Self::Range { first, last, width } => (*first..=*last).map(|i| format!("{i:0w$}", w = *width)).collect(),
        }
    }
}

/// The ground truth of the dataset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum GroundTruthConfig {
    /// Template points per shape (`<dir>/<name>.<extension>`, one vertex a line): point k of S
    /// corresponds to point k of T. FAUST_r: 0-based; SMAL_r: 1-based.
    Template {
        /// Folder of the files.
        dir: PathBuf,
        /// File extension.
        #[serde(default = "default_vts")]
        extension: String,
        /// Indices start at 1.
        #[serde(default)]
        one_based: bool,
    },
    /// All shapes share one vertex set (FAUST registrations, SMPL): vertex i ↔ vertex i.
    SharedTopology,
    /// Dense ground-truth maps per pair, one target vertex per source vertex.
    DenseMaps {
        /// Folder of the files.
        dir: PathBuf,
        /// File name with `{source}` and `{target}` (names) or `{source_num}` and `{target_num}`
        /// (trailing numbers: the camel `maps/` files are `{source_num}_to_{target_num}`).
        #[serde(default = "default_pattern")]
        pattern: String,
        /// Indices start at 1.
        #[serde(default)]
        one_based: bool,
    },
    /// Sparse keypoints per shape (`keypoint_id vertex_index` lines, see [`super::keypoints`]).
    Keypoints {
        /// Folder of the files.
        dir: PathBuf,
        /// File extension.
        #[serde(default = "default_txt")]
        extension: String,
    },
}

fn default_vts() -> String {
    "vts".into()
}
fn default_txt() -> String {
    "txt".into()
}
fn default_pattern() -> String {
    "{source}_to_{target}".into()
}

/// Which pairs are evaluated. Source i is mapped onto target j and measured on j.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PairSelection {
    /// (i, j) for i < j in shape order: n(n−1)/2 pairs (190 on FAUST_r test), the FAUST protocol.
    #[default]
    Unordered,
    /// (i, j) for all i ≠ j: both directions, n(n−1) pairs (380 on FAUST_r test).
    Ordered,
    /// Explicit `[source, target]` name pairs.
    List(Vec<[String; 2]>),
}

impl PairSelection {
    /// `unordered`, `ordered` or `list`.
    pub fn label(&self) -> &'static str {
        match self {
            Self::Unordered => "unordered",
            Self::Ordered => "ordered",
            Self::List(_) => "list",
        }
    }

    /// The ordered (source, target) pairs, as indices into `names` (a listed pair with a name
    /// not among them is left out).
    pub fn indices<S: AsRef<str>>(&self, names: &[S]) -> Vec<(usize, usize)> {
        let n = names.len();
        match self {
            Self::Unordered => (0..n).flat_map(|i| (i + 1..n).map(move |j| (i, j))).collect(),
            Self::Ordered => (0..n).flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j))).collect(),
            Self::List(l) => {
                let at = |s: &str| names.iter().position(|n| n.as_ref() == s);
                l.iter().filter_map(|[a, b]| Some((at(a)?, at(b)?))).collect()
            }
        }
    }
}

/// Shape names in order and the pairs among them, as the evaluation and the per-pair stages
/// declare them (`shapes`, `pairs`): the one check of the two together and the one pairing.
#[derive(Debug, Clone, Copy)]
pub struct ShapePairs<'a> {
    /// The shape names (file stems), in pair order.
    pub names: &'a [String],
    /// The pairs among them (`None`: a per-shape stage without pairs).
    pub pairs: Option<&'a PairSelection>,
}

/// Why a list of shapes and its pairs do not fit together.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ShapePairsError {
    /// A name appears twice in `shapes`.
    #[error("shape {0:?} is listed twice")]
    Duplicate(String),
    /// A listed pair names a shape that `shapes` does not.
    #[error("pair shape {0:?} is not in `shapes`")]
    UnknownPairShape(String),
}

impl ShapePairsError {
    /// The key of the configuration at fault.
    pub fn field(&self) -> &'static str {
        match self {
            Self::Duplicate(_) => "shapes",
            Self::UnknownPairShape(_) => "pairs",
        }
    }
}

impl ShapePairs<'_> {
    /// Each shape once; with an explicit pair list, every shape of it among the shapes.
    pub fn validate(&self) -> Result<(), ShapePairsError> {
        let mut seen = std::collections::HashSet::new();
        if let Some(dup) = self.names.iter().find(|n| !seen.insert(n.as_str())) {
            return Err(ShapePairsError::Duplicate(dup.clone()));
        }
        if let Some(PairSelection::List(l)) = self.pairs {
            if let Some(bad) = l.iter().flatten().find(|n| !seen.contains(n.as_str())) {
                return Err(ShapePairsError::UnknownPairShape(bad.clone()));
            }
        }
        Ok(())
    }

    /// The ordered (source, target) pairs, as indices into `names` (none without pairs).
    pub fn indices(&self) -> Vec<(usize, usize)> {
        self.pairs.map(|p| p.indices(self.names)).unwrap_or_default()
    }
}

/// A method to score.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum MethodConfig {
    /// The ground truth itself (scores exactly 0; a check of the pipeline).
    GroundTruth {
        /// Label in reports.
        #[serde(default)]
        label: Option<String>,
    },
    /// Vertex i → vertex i (shared topology only).
    Identity {
        /// Label in reports.
        #[serde(default)]
        label: Option<String>,
    },
    /// Nearest vertex in 3-D after the official normalisation.
    NearestNeighbour {
        /// Label in reports.
        #[serde(default)]
        label: Option<String>,
    },
    /// Uniform random target vertices.
    Random {
        /// Label in reports.
        #[serde(default)]
        label: Option<String>,
        /// Seed.
        #[serde(default)]
        seed: u64,
    },
    /// Predicted maps from files (`<dir>/<pattern>`, line i = target vertex of source vertex i).
    MapFiles {
        /// Label in reports.
        #[serde(default)]
        label: Option<String>,
        /// Folder.
        dir: PathBuf,
        /// File name with `{source}` and `{target}`.
        #[serde(default = "default_pattern")]
        pattern: String,
        /// Indices start at 1.
        #[serde(default)]
        one_based: bool,
    },
}

impl MethodConfig {
    /// The label shown in reports.
    pub fn label(&self) -> String {
        let (l, d) = match self {
            Self::GroundTruth { label } => (label, "ground_truth"),
            Self::Identity { label } => (label, "identity"),
            Self::NearestNeighbour { label } => (label, "nearest_neighbour"),
            Self::Random { label, .. } => (label, "random"),
            Self::MapFiles { label, .. } => (label, "map_files"),
        };
        l.clone().unwrap_or_else(|| d.to_string())
    }

    /// The provider of the method's maps (`None` for the ground truth, which predicts the true points).
    pub fn provider(&self) -> Option<Box<dyn MapProvider>> {
        match self {
            Self::GroundTruth { .. } => None,
            Self::Identity { .. } => Some(Box::new(IdentityMap)),
            Self::NearestNeighbour { .. } => Some(Box::new(NearestNeighbourMap)),
            Self::Random { seed, .. } => Some(Box::new(RandomMap { seed: *seed })),
            Self::MapFiles { dir, pattern, one_based, .. } => Some(Box::new(MapFiles {
                dir: dir.clone(),
                pattern: pattern.clone(),
                base: if *one_based { IndexBase::One } else { IndexBase::Zero },
            })),
        }
    }
}

/// Geodesic distances.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GeodesicConfig {
    /// Fast marching (default) or Dijkstra.
    #[serde(default)]
    pub method: GeodesicMethod,
    /// Disk cache of per-shape rows (`None`: computed each run).
    #[serde(default)]
    pub cache_dir: Option<PathBuf>,
}

/// The cumulative error curve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurveConfig {
    /// Largest threshold (√area units).
    #[serde(default = "default_max_threshold")]
    pub max_threshold: f64,
    /// Thresholds from 0 to `max_threshold`, both included.
    #[serde(default = "default_n_thresholds")]
    pub n_thresholds: usize,
    /// Thresholds whose fraction gets its own CSV column and summary entry.
    #[serde(default = "default_report_thresholds")]
    pub report_thresholds: Vec<f64>,
}

fn default_max_threshold() -> f64 {
    0.25
}
fn default_n_thresholds() -> usize {
    101
}
fn default_report_thresholds() -> Vec<f64> {
    vec![0.05, 0.1, 0.25]
}

impl Default for CurveConfig {
    fn default() -> Self {
        Self {
            max_threshold: default_max_threshold(),
            n_thresholds: default_n_thresholds(),
            report_thresholds: default_report_thresholds(),
        }
    }
}

/// An interpolation sequence on disk: frames are meshes with the reference's connectivity.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SequenceConfig {
    /// Label.
    pub name: String,
    /// The reference X (rest positions, triangles).
    pub reference: PathBuf,
    /// Frames X(t), in time order.
    pub frames: Vec<PathBuf>,
    /// The target Y, for the Chamfer distance of each frame to it.
    #[serde(default)]
    pub target: Option<PathBuf>,
}

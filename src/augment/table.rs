//! `poses.csv`: one row per pose and interpolation, written by the augment stage and read by the
//! report. Undefined metrics (NaN) are empty fields; the Chamfer distance is set at t = 1 only.

use std::path::Path;

use serde::{Deserialize, Serialize};

/// File name of the table inside an augment stage's folder.
pub const POSES_CSV: &str = "poses.csv";
/// File name of the failed items (item, error) inside an augment stage's folder.
pub const FAILURES_CSV: &str = "failures.csv";

/// One row of `poses.csv`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseRecord {
    /// Source shape (the pose is on its faces and vertex order).
    pub source: String,
    /// Target shape.
    pub target: String,
    /// Time in [0, 1].
    pub t: f64,
    /// `model` (Ψ) or `linear`.
    pub interpolation: String,
    /// `model`, `shared_topology` or `maps`.
    pub correspondence: String,
    /// Vertices of the pose (the source's).
    pub vertices: usize,
    /// Faces of the pose (the source's).
    pub faces: usize,
    /// Official conformal distortion against the source (normalised coordinates).
    pub conformal_distortion: Option<f64>,
    /// The same on the sub-mesh frame the pose was lifted from (the network's resolution).
    #[serde(default)]
    pub conformal_distortion_sub: Option<f64>,
    /// Mean MIPS energy against the source.
    pub mips: Option<f64>,
    /// Enclosed volume over the source's.
    pub volume_ratio: Option<f64>,
    /// Symmetric vertex Chamfer distance to the target (normalised coordinates), t = 1 only.
    pub chamfer_to_target: Option<f64>,
    /// The official one-sided Chamfer X(1) → Y (normalised coordinates), t = 1 only.
    #[serde(default)]
    pub chamfer_x1_to_y: Option<f64>,
    /// The pose's first mesh file, relative to the stage's folder (empty: not written, e.g. the
    /// linear baseline).
    pub file: String,
}

/// `Some(v)` unless `v` is NaN.
pub fn defined(v: f64) -> Option<f64> {
    (!v.is_nan()).then_some(v)
}

/// The CSV bytes of `rows`, with a header.
pub fn poses_csv(rows: &[PoseRecord]) -> Result<Vec<u8>, csv::Error> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r)?;
    }
    if rows.is_empty() {
        w.write_record([
            "source",
            "target",
            "t",
            "interpolation",
            "correspondence",
            "vertices",
            "faces",
            "conformal_distortion",
            "conformal_distortion_sub",
            "mips",
            "volume_ratio",
            "chamfer_to_target",
            "chamfer_x1_to_y",
            "file",
        ])?;
    }
    w.into_inner().map_err(|e| csv::Error::from(e.into_error()))
}

/// Reads a `poses.csv`.
pub fn read_poses_csv(path: &Path) -> Result<Vec<PoseRecord>, csv::Error> {
    csv::Reader::from_path(path)?.deserialize().collect()
}

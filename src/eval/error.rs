//! Errors of the evaluation: inputs that do not fit together, files that cannot be read.

use std::path::PathBuf;

use crate::geometry::geodesic::GeodesicError;

/// The cause of an [`EvalError::Io`]: the OS error, the mesh reader's, the parser's, or a message.
pub type IoCause = Box<dyn std::error::Error + Send + Sync + 'static>;

/// An evaluation input that cannot be measured.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// A deformed frame has a different vertex count from its reference mesh.
    #[error("frame {frame} has {got} vertices, the reference mesh has {expected}")]
    VertexCountMismatch {
        /// 0-based frame number.
        frame: usize,
        /// What was expected.
        expected: usize,
        /// What was given.
        got: usize,
    },
    /// A point set that must not be empty is empty.
    #[error("the {what} point set is empty")]
    EmptyPointSet {
        /// What was being read or checked.
        what: &'static str,
    },
    /// A sequence without frames.
    #[error("the sequence has no frames")]
    NoFrames,
    /// A reference triangle with zero area has no Jacobian.
    #[error("reference face {face} has zero area: its Jacobian is undefined")]
    DegenerateReferenceFace {
        /// 0-based face number.
        face: usize,
    },
    /// Sampled triangle indices out of range, or not one index list per frame.
    #[error("sample index {index} (frame {frame}) is out of range for {n_faces} faces")]
    SampleIndexOutOfRange {
        /// 0-based frame number.
        frame: usize,
        /// The index.
        index: usize,
        /// Number of faces.
        n_faces: usize,
    },
    /// One index list per frame is needed.
    #[error("{got} index lists given for {expected} frames")]
    SampleFrameCountMismatch {
        /// What was expected.
        expected: usize,
        /// What was given.
        got: usize,
    },
    /// A volume ratio needs two non-zero volumes.
    #[error("volume change is undefined for a zero volume (reference {reference}, frame {volume})")]
    ZeroVolume {
        /// The reference mesh's volume.
        reference: f64,
        /// The frame's volume.
        volume: f64,
    },
    /// A file could not be read or written (the OS error, the mesh reader's or the parser's).
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: IoCause,
    },
    /// A malformed line in a text input (keypoint file, map file, cache file).
    #[error("{}: line {line}: {message}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line in the file.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A point map has the wrong number of entries for its source shape.
    #[error("map {what} has {got} entries, its source shape has {expected} vertices")]
    MapLength {
        /// What was being read or checked.
        what: String,
        /// What was expected.
        expected: usize,
        /// What was given.
        got: usize,
    },
    /// A point map (or ground-truth list) names a vertex the target does not have.
    #[error("{what}: entry {entry} is vertex {index}, the shape has {n_vertices} vertices")]
    IndexOutOfRange {
        /// What was being read or checked.
        what: String,
        /// The entry.
        entry: usize,
        /// The index.
        index: u64,
        /// Number of vertices.
        n_vertices: usize,
    },
    /// The identity map needs both shapes to share one vertex set.
    #[error("identity map {source_shape} → {target_shape}: {n_source} vs {n_target} vertices (no shared topology)")]
    TopologyMismatch {
        /// The source shape's name.
        source_shape: String,
        /// The target shape's name.
        target_shape: String,
        /// Number of source vertices.
        n_source: usize,
        /// Number of target vertices.
        n_target: usize,
    },
    /// Geodesic distances failed.
    #[error("geodesics on {shape}: {error}")]
    Geodesic {
        /// The shape's name.
        shape: String,
        /// The cause.
        error: GeodesicError,
    },
    /// A shape without area cannot normalise a geodesic error.
    #[error("shape {shape} has zero (or overflowing) total area: the geodesic error (÷√area) is undefined")]
    ZeroArea {
        /// The shape's name.
        shape: String,
    },
    /// The configuration is inconsistent (named field, why).
    #[error("evaluation config: {field}: {message}")]
    Config {
        /// The field.
        field: &'static str,
        /// What is wrong.
        message: String,
    },
    /// More keypoints asked for than there are template points.
    #[error("{requested} keypoints asked for, the template has {available} points")]
    KeypointCount {
        /// How many were requested.
        requested: usize,
        /// How many there are.
        available: usize,
    },
    /// A template file whose length differs from the other shapes'.
    #[error("{}: {got} template points, the other shapes have {expected}", path.display())]
    TemplatePointCount {
        /// The file.
        path: PathBuf,
        /// What was expected.
        expected: usize,
        /// What was given.
        got: usize,
    },
    /// A pair with no ground-truth point to evaluate.
    #[error("pair {source_shape} → {target_shape} has no ground-truth point in common")]
    NoCommonPoints {
        /// The source shape's name.
        source_shape: String,
        /// The target shape's name.
        target_shape: String,
    },
}

impl EvalError {
    /// An IO error at `path`, caused by `source` (an error, or a message).
    pub fn io(path: impl Into<PathBuf>, source: impl Into<IoCause>) -> Self {
        Self::Io { path: path.into(), source: source.into() }
    }
}

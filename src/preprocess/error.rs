//! Errors of preprocessing and of the artifact files.

use std::path::PathBuf;

use crate::geometry::decimate::DecimateError;
use crate::geometry::geodesic::GeodesicError;
use crate::geometry::random_remeshing::RemeshError;
use crate::mesh::io::MeshIoError;
use crate::mesh::MeshError;

/// Why one shape could not be preprocessed. Each is one line naming the step that failed.
#[derive(Debug, thiserror::Error)]
pub enum PreprocessError {
    /// The mesh is too small to preprocess.
    #[error("mesh too small: {n_vertices} vertices and {n_faces} faces used (need at least 4 vertices and 2 faces)")]
    TooSmall {
        /// Number of vertices.
        n_vertices: usize,
        /// Number of faces.
        n_faces: usize,
    },
    /// The sub-mesh would make a geodesic matrix too large to hold.
    #[error("{n_vertices}-vertex sub-mesh: the geodesic matrix would exceed the {max}-vertex limit")]
    TooLarge {
        /// Number of vertices.
        n_vertices: usize,
        /// The largest allowed value.
        max: usize,
    },
    /// A configuration value is out of range.
    #[error("invalid preprocessing config: {reason}")]
    InvalidConfig {
        /// Why.
        reason: String,
    },
    /// Normalisation produced an invalid mesh.
    #[error("normalisation: {0}")]
    Normalize(#[source] MeshError),
    /// Decimation to the sub-mesh failed.
    #[error("decimation: {0}")]
    Decimate(#[from] DecimateError),
    /// The random remeshings failed.
    #[error("remeshing: {0}")]
    Remesh(#[from] RemeshError),
    /// Geodesics failed.
    #[error("geodesics: {0}")]
    Geodesic(#[from] GeodesicError),
    /// The input mesh file could not be read.
    #[error(transparent)]
    Read(#[from] MeshIoError),
    /// The input file could not be read for hashing.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Writing or reading an artifact failed.
    #[error(transparent)]
    Artifact(#[from] ArtifactError),
}

/// An artifact file that cannot be written or read, with the file named.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {kind}")]
pub struct ArtifactError {
    /// The artifact file.
    pub path: PathBuf,
    /// What went wrong.
    pub kind: ArtifactErrorKind,
}

impl ArtifactError {
    pub(crate) fn new(path: impl Into<PathBuf>, kind: ArtifactErrorKind) -> Self {
        Self { path: path.into(), kind }
    }
}

/// What is wrong with an artifact file.
#[derive(Debug, thiserror::Error)]
pub enum ArtifactErrorKind {
    /// Reading or writing the file failed.
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// The safetensors container is malformed.
    #[error("not a valid safetensors file: {0}")]
    Safetensors(String),
    /// The header metadata lacks a key, or it does not parse.
    #[error("metadata key {key:?}: {problem}")]
    Metadata {
        /// The key.
        key: &'static str,
        /// What is wrong.
        problem: String,
    },
    /// The file is another format or a newer version.
    #[error("format {found:?} version {version:?} (this build reads {expected:?} version {expected_version})")]
    Format {
        /// What was found.
        found: String,
        /// The version found.
        version: String,
        /// What was expected.
        expected: &'static str,
        /// The version expected.
        expected_version: u32,
    },
    /// A tensor is missing.
    #[error("tensor {name:?} is missing")]
    MissingTensor {
        /// The name.
        name: String,
    },
    /// A tensor has the wrong element type.
    #[error("tensor {name:?} has dtype {found}, expected {expected}")]
    Dtype {
        /// The name.
        name: String,
        /// What was found.
        found: String,
        /// What was expected.
        expected: &'static str,
    },
    /// A tensor has the wrong shape.
    #[error("tensor {name:?} has shape {found:?}, expected {expected}")]
    Shape {
        /// The name.
        name: String,
        /// What was found.
        found: Vec<usize>,
        /// What was expected.
        expected: String,
    },
    /// An index tensor refers past the end of what it indexes.
    #[error("tensor {name:?} holds index {index} at position {position}, but the bound is {bound}")]
    IndexOutOfRange {
        /// The name.
        name: String,
        /// The position.
        position: usize,
        /// The index.
        index: i64,
        /// The bound.
        bound: usize,
    },
    /// The stored mesh is invalid (non-finite coordinate).
    #[error("sub-mesh: {0}")]
    Mesh(#[from] MeshError),
    /// The file holds tensors this format does not define.
    #[error("unexpected tensor {name:?}")]
    UnexpectedTensor {
        /// The name.
        name: String,
    },
    /// The content does not match its recorded checksum (a damaged file).
    #[error("{0}")]
    Checksum(String),
}

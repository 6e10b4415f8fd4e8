//! IO errors: always the file, plus where in it and why.

use std::path::{Path, PathBuf};

/// A mesh file that could not be read or written.
#[derive(Debug, thiserror::Error)]
#[error("{}: {kind}", path.display())]
pub struct MeshIoError {
    /// The file.
    pub path: PathBuf,
    /// What went wrong, and where.
    pub kind: MeshIoErrorKind,
}

impl MeshIoError {
    /// Error for `path`.
    pub fn new(path: &Path, kind: MeshIoErrorKind) -> Self {
        Self { path: path.to_path_buf(), kind }
    }
}

/// The cause of a [`MeshIoError`].
#[derive(Debug, thiserror::Error)]
pub enum MeshIoErrorKind {
    /// The extension names no supported format.
    #[error("unknown mesh format (expected .off, .obj or .ply)")]
    UnknownFormat,
    /// The operating system refused.
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// Malformed content at a line.
    #[error("line {line}: {message}")]
    Parse { line: usize, message: String },
    /// The arrays do not form a valid mesh.
    #[error("{0}")]
    Mesh(#[from] crate::mesh::MeshError),
}

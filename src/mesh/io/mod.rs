//! Mesh file IO, format chosen by extension: OFF, OBJ, PLY; plus ground-truth `.vts` files and
//! point-to-point map files.

pub mod error;
pub mod off;

use std::path::Path;

pub use error::{MeshIoError, MeshIoErrorKind};

use crate::mesh::Mesh;

/// Mesh file formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeshFormat {
    /// Object File Format (`.off`).
    Off,
}

impl MeshFormat {
    /// Format from a path's extension (case-insensitive).
    pub fn from_path(path: &Path) -> Option<Self> {
        match path.extension()?.to_str()?.to_ascii_lowercase().as_str() {
            "off" => Some(Self::Off),
            _ => None,
        }
    }
}

/// Reads a mesh, choosing the reader by extension.
pub fn read_mesh(path: &Path) -> Result<Mesh, MeshIoError> {
    match MeshFormat::from_path(path) {
        Some(MeshFormat::Off) => off::read_off(path),
        None => Err(MeshIoError::new(path, MeshIoErrorKind::UnknownFormat)),
    }
}

//! Mesh file IO, format chosen by extension (case-insensitive): OFF, OBJ, PLY (ascii, binary
//! little/big endian); plus ground-truth `.vts` files and point-to-point map files.
//!
//! Readers never panic and never trust declared counts for allocation; every error names the file
//! and the line, element, face or vertex. The byte-level parsers (`off::parse_off`,
//! `obj::parse_obj`, `ply::parse_ply`, [`parse_mesh`]) are public for fuzzing. Every write goes
//! through [`crate::atomic::write_atomic_with`].

pub mod correspondence;
pub mod error;
#[doc(hidden)]
pub mod lex;
pub mod obj;
pub mod off;
pub mod ply;
pub mod write;

use std::io::Write;
use std::path::Path;

pub use correspondence::{read_point_map, read_vts, read_vts_checked, validate_indices, IndexBase};
pub use error::{MeshIoError, MeshIoErrorKind};
pub use write::{PlyEncoding, Precision, WriteOptions};

use crate::mesh::Mesh;

/// Mesh file formats: the one spelling of a format, in pipeline files (`format = "ply"`), on
/// the command line (`--format ply`) and as a file extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum MeshFormat {
    /// Object File Format (`.off`).
    Off,
    /// Stanford PLY (`.ply`).
    Ply,
    /// Wavefront OBJ (`.obj`).
    Obj,
}

impl MeshFormat {
    /// Every format, in the order the command line lists them.
    pub const ALL: [Self; 3] = [Self::Off, Self::Ply, Self::Obj];

    /// Format from a path's extension (case-insensitive).
    pub fn from_path(path: &Path) -> Option<Self> {
        Self::from_extension(path.extension()?.to_str()?)
    }

    /// Format from an extension without the dot (case-insensitive).
    pub fn from_extension(extension: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|f| f.extension().eq_ignore_ascii_case(extension))
    }

    /// The usual extension, without the dot.
    pub fn extension(self) -> &'static str {
        match self {
            Self::Off => "off",
            Self::Obj => "obj",
            Self::Ply => "ply",
        }
    }
}

fn format_of(path: &Path) -> Result<MeshFormat, MeshIoError> {
    MeshFormat::from_path(path).ok_or_else(|| MeshIoError::new(path, MeshIoErrorKind::UnknownFormat))
}

/// Reads a mesh, choosing the reader by extension.
pub fn read_mesh(path: &Path) -> Result<Mesh, MeshIoError> {
    let format = format_of(path)?;
    let bytes = std::fs::read(path).map_err(|e| MeshIoError::new(path, explain_read_error(path, e).into()))?;
    parse_mesh(&bytes, format, path)
}

/// A read error of `path`, saying so when it is a broken symbolic link ("No such file" about a
/// file that is listed is confusing).
pub fn explain_read_error(path: &Path, e: std::io::Error) -> std::io::Error {
    let link = std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_symlink());
    if link && std::fs::metadata(path).is_err() {
        std::io::Error::new(e.kind(), format!("broken symbolic link: {e}"))
    } else {
        e
    }
}

/// Parses a mesh held in memory; `origin` names it in errors.
pub fn parse_mesh(bytes: &[u8], format: MeshFormat, origin: &Path) -> Result<Mesh, MeshIoError> {
    match format {
        MeshFormat::Off => off::parse_off(bytes, origin),
        MeshFormat::Obj => obj::parse_obj(bytes, origin),
        MeshFormat::Ply => ply::parse_ply(bytes, origin),
    }
}

/// Reads many meshes on the rayon pool; results in input order.
pub fn read_meshes_parallel<P: AsRef<Path> + Sync>(paths: &[P]) -> Vec<Result<Mesh, MeshIoError>> {
    use rayon::prelude::*;
    paths.par_iter().map(|p| read_mesh(p.as_ref())).collect()
}

/// Writes a mesh with default options (f32 coordinates; binary little-endian PLY).
pub fn write_mesh(path: &Path, mesh: &Mesh) -> Result<(), MeshIoError> {
    write_mesh_with(path, mesh, &WriteOptions::default())
}

/// Writes a mesh atomically, format chosen by extension.
pub fn write_mesh_with(path: &Path, mesh: &Mesh, options: &WriteOptions) -> Result<(), MeshIoError> {
    let format = format_of(path)?;
    crate::atomic::write_atomic_with(path, |w| encode_mesh_to(w, mesh, format, options))
        .map_err(|e| MeshIoError::new(path, e.into()))
}

/// Encodes a mesh into any writer.
pub fn encode_mesh_to<W: Write>(
    w: &mut W,
    mesh: &Mesh,
    format: MeshFormat,
    options: &WriteOptions,
) -> std::io::Result<()> {
    match format {
        MeshFormat::Off => off::write_off_to(w, mesh, options.precision),
        MeshFormat::Obj => obj::write_obj_to(w, mesh, options.precision),
        MeshFormat::Ply => ply::write_ply_to(w, mesh, options.precision, options.ply_encoding),
    }
}

/// Encodes a mesh into bytes.
pub fn encode_mesh(mesh: &Mesh, format: MeshFormat, options: &WriteOptions) -> Vec<u8> {
    let mut out = Vec::new();
    // Writing into a Vec cannot fail.
    let _ = encode_mesh_to(&mut out, mesh, format, options);
    out
}

//! Writer options and helpers shared by the format writers.

use std::io::Write;

use crate::math::Vec3;

/// Precision of written coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Precision {
    /// 32-bit floats (the network's precision; halves PLY size). Text formats write the shortest
    /// decimal that reads back to the same f32.
    #[default]
    F32,
    /// 64-bit floats, written so they read back bit-exactly.
    F64,
}

/// PLY payload encoding.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PlyEncoding {
    /// Text.
    Ascii,
    /// Binary, little endian (the common choice).
    #[default]
    BinaryLittleEndian,
    /// Binary, big endian.
    BinaryBigEndian,
}

/// Options of [`super::write_mesh_with`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct WriteOptions {
    /// Coordinate precision (all formats).
    pub precision: Precision,
    /// PLY encoding (ignored by OFF and OBJ).
    pub ply_encoding: PlyEncoding,
}

/// Writes `x y z` of a position (no newline).
pub fn write_coord<W: Write>(w: &mut W, v: &Vec3, precision: Precision) -> std::io::Result<()> {
    match precision {
        Precision::F32 => write!(w, "{} {} {}", v.x as f32, v.y as f32, v.z as f32),
        Precision::F64 => write!(w, "{} {} {}", v.x, v.y, v.z),
    }
}

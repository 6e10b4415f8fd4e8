//! Ground-truth files: `.vts` (template point k → vertex of this shape) and point-to-point maps
//! (line i: the target vertex of source vertex i). Both are one integer a line; the index base is
//! always stated by the caller, never guessed from the data (a file without a 0 is not proof of
//! one-based indices).

use std::path::Path;

use super::lex::{parse_int, tokens, Lines};
use super::{MeshIoError, MeshIoErrorKind};

/// The index base of a ground-truth file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IndexBase {
    /// First vertex is 0 (FAUST_r `.vts`, camel maps).
    Zero,
    /// First vertex is 1 (SMAL_r `.vts`, MATLAB exports).
    One,
}

/// Reads a `.vts` file; returns 0-based vertex indices, `(n_points)`.
pub fn read_vts(path: &Path, base: IndexBase) -> Result<Vec<u32>, MeshIoError> {
    read_index_file(path, base)
}

/// Reads a point-to-point map file; entry i is the 0-based target vertex of source vertex i,
/// `(n_source_vertices)`.
pub fn read_point_map(path: &Path, base: IndexBase) -> Result<Vec<u32>, MeshIoError> {
    read_index_file(path, base)
}

/// Like [`read_vts`], also checking every index against the shape's vertex count.
pub fn read_vts_checked(path: &Path, base: IndexBase, n_vertices: usize) -> Result<Vec<u32>, MeshIoError> {
    let v = read_vts(path, base)?;
    validate_indices(&v, n_vertices).map_err(|k| MeshIoError::new(path, k))?;
    Ok(v)
}

/// Checks 0-based indices against a vertex count; the error names the first bad entry.
pub fn validate_indices(indices: &[u32], n_vertices: usize) -> Result<(), MeshIoErrorKind> {
    match indices.iter().position(|&i| i as usize >= n_vertices) {
        Some(entry) => Err(MeshIoErrorKind::IndexOutOfRange { entry, index: indices[entry].into(), n_vertices }),
        None => Ok(()),
    }
}

fn read_index_file(path: &Path, base: IndexBase) -> Result<Vec<u32>, MeshIoError> {
    let bytes = std::fs::read(path).map_err(|e| MeshIoError::new(path, e.into()))?;
    parse_index_file(&bytes, base).map_err(|k| MeshIoError::new(path, k))
}

/// Parses one-integer-a-line bytes (blank lines skipped) into 0-based indices.
pub fn parse_index_file(bytes: &[u8], base: IndexBase) -> Result<Vec<u32>, MeshIoErrorKind> {
    let bytes = super::lex::text(bytes)?;
    let mut lines = Lines::new(bytes);
    let mut out = Vec::with_capacity(bytes.len() / 4);
    while let Some((line, l)) = lines.next_line() {
        let mut toks = tokens(l);
        let Some(t) = toks.next() else { continue };
        let extra = toks.count();
        if extra > 0 {
            return Err(MeshIoErrorKind::ExtraValues { line, expected: 1, found: 1 + extra });
        }
        let v = parse_int(t, line)?;
        if v < 0 {
            return Err(MeshIoErrorKind::NegativeIndex { index: v, face: None, line: Some(line) });
        }
        let v = match base {
            IndexBase::Zero => v,
            IndexBase::One if v == 0 => return Err(MeshIoErrorKind::ZeroInOneBased { line }),
            IndexBase::One => v - 1,
        };
        let v =
            u32::try_from(v).map_err(|_| MeshIoErrorKind::BadNumber { line, token: super::error::token_text(t) })?;
        out.push(v);
    }
    Ok(out)
}

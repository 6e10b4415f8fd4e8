//! Wavefront OBJ: reader and writer.
//!
//! Read: `v x y z [w | r g b]` (values after z ignored) and `f` polygons with `v`, `v/vt`,
//! `v//vn` or `v/vt/vn` corners, 1-based or negative (relative) indices, fan-triangulated.
//! Texture coordinates, normals, groups, objects, materials, lines and points are ignored; all
//! groups and objects form one mesh.
//!
//! Vertices keep the file's order and unreferenced vertices are kept. This is why the reader is
//! our own and not `tobj`: `tobj` renumbers each model's vertices in first-use order, drops
//! unused ones and duplicates vertices shared between groups, which breaks ground-truth
//! correspondences (they index the file's vertex order) and disconnects the surface at group
//! boundaries. `tobj` serves as the independent reference in the tests (same triangles, same
//! corner positions).

use std::io::Write;
use std::path::Path;

use super::lex::{parse_f64, parse_int, tokens, Lines};
use super::write::{write_coord, Precision};
use super::{MeshIoError, MeshIoErrorKind};
use crate::math::Vec3;
use crate::mesh::Mesh;

/// Reads an OBJ file.
pub fn read_obj(path: &Path) -> Result<Mesh, MeshIoError> {
    let bytes = std::fs::read(path).map_err(|e| MeshIoError::new(path, e.into()))?;
    parse_obj(&bytes, path)
}

/// Parses OBJ bytes; `origin` names the source in errors.
pub fn parse_obj(bytes: &[u8], origin: &Path) -> Result<Mesh, MeshIoError> {
    super::lex::text(bytes).and_then(parse).map_err(|k| MeshIoError::new(origin, k))
}

/// A face corner as written: the position index (1-based, or negative = relative) and its line.
struct Corner {
    index: i64,
    /// Vertices defined before this face (negative indices count back from here).
    defined: usize,
}

fn parse(bytes: &[u8]) -> Result<Mesh, MeshIoErrorKind> {
    // OBJ readers skip unknown statements, so binary data would otherwise read as an empty mesh.
    if let Some(at) = memchr::memchr(0, bytes) {
        let line = 1 + memchr::memchr_iter(b'\n', &bytes[..at]).count();
        return Err(MeshIoErrorKind::Header {
            line: Some(line),
            message: "NUL byte: binary data, not OBJ text".into(),
        });
    }
    let mut lines = Lines::new(bytes);
    let mut vertices: Vec<Vec3> = Vec::new();
    // Per face: (first corner, corner count, line).
    let mut faces: Vec<(usize, usize, usize)> = Vec::new();
    let mut corners: Vec<Corner> = Vec::new();
    while let Some((line, l)) = lines.next_content() {
        let mut toks = tokens(l);
        match toks.next() {
            Some(b"v") => {
                let mut c = [0.0f64; 3];
                for (k, slot) in c.iter_mut().enumerate() {
                    let t = toks.next().ok_or(MeshIoErrorKind::TooFewValues {
                        line,
                        element: "vertex",
                        expected: 3,
                        found: k,
                    })?;
                    *slot = parse_f64(t, line)?;
                }
                if c.iter().any(|x| !x.is_finite()) {
                    return Err(MeshIoErrorKind::NonFinite { vertex: vertices.len(), line: Some(line) });
                }
                vertices.push(Vec3::new(c[0], c[1], c[2]));
            }
            Some(b"f") => {
                let start = corners.len();
                for t in toks {
                    let pos = t.split(|&b| b == b'/').next().unwrap_or_default();
                    corners.push(Corner { index: parse_int(pos, line)?, defined: vertices.len() });
                }
                faces.push((start, corners.len() - start, line));
            }
            _ => {}
        }
    }
    let n = vertices.len();
    if n == 0 {
        let message =
            format!("no vertex ('v') lines: empty, or not an OBJ file{}", super::lex::format_hint(bytes, "OBJ"));
        return Err(MeshIoErrorKind::Header { line: None, message });
    }
    let mut tris = Vec::with_capacity(faces.len());
    let mut idx: Vec<u32> = Vec::new();
    for (f, &(start, k, line)) in faces.iter().enumerate() {
        if k < 3 {
            return Err(MeshIoErrorKind::FaceTooSmall { face: f, n: k as u64, line: Some(line) });
        }
        idx.clear();
        for c in &corners[start..start + k] {
            // 1-based; negative counts back from the last vertex defined before the face.
            let zero_based = if c.index > 0 { c.index - 1 } else { c.defined as i64 + c.index };
            if c.index == 0 || zero_based < 0 || zero_based as u64 >= n as u64 {
                return Err(MeshIoErrorKind::FaceIndexOutOfRange {
                    face: f,
                    index: c.index,
                    n_vertices: n,
                    line: Some(line),
                });
            }
            idx.push(zero_based as u32);
        }
        for j in 1..k - 1 {
            tris.push([idx[0], idx[j], idx[j + 1]]);
        }
    }
    Ok(Mesh::new(vertices, tris)?)
}

/// Writes OBJ text (1-based `f a b c`; shortest round-trip decimals).
pub fn write_obj_to<W: Write>(w: &mut W, mesh: &Mesh, precision: Precision) -> std::io::Result<()> {
    writeln!(w, "# written by neuromorph: {} vertices, {} faces", mesh.n_vertices(), mesh.n_faces())?;
    for v in mesh.vertices() {
        w.write_all(b"v ")?;
        write_coord(w, v, precision)?;
        w.write_all(b"\n")?;
    }
    for [a, b, c] in mesh.faces() {
        writeln!(w, "f {} {} {}", a + 1, b + 1, c + 1)?;
    }
    Ok(())
}

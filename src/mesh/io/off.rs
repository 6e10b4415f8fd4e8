//! OFF (Object File Format): reader and writer.
//!
//! Read: `#` comments and blank lines anywhere; headers `OFF`, `COFF`, `NOFF`, `CNOFF`/`NCOFF`
//! (optionally `ST`-prefixed), with the counts on the header line or the next content line (the
//! edge count may be omitted); one vertex per line, values after x y z (colours, normals, texture
//! coordinates) ignored; one face per line, `n i1 .. in` fan-triangulated, values after the
//! indices (face colours) ignored. Counts are checked: a file that ends early names how many
//! elements it held and the line it ended on. Binary OFF and `4OFF`/`nOFF` are refused.

use std::io::Write;
use std::path::Path;

use super::lex::{capped_capacity, parse_count, parse_f64, parse_int, tokens, Lines};
use super::write::{write_coord, Precision};
use super::{MeshIoError, MeshIoErrorKind};
use crate::math::Vec3;
use crate::mesh::Mesh;

/// Reads an OFF file.
pub fn read_off(path: &Path) -> Result<Mesh, MeshIoError> {
    let bytes = std::fs::read(path).map_err(|e| MeshIoError::new(path, e.into()))?;
    parse_off(&bytes, path)
}

/// Parses OFF bytes; `origin` names the source in errors.
pub fn parse_off(bytes: &[u8], origin: &Path) -> Result<Mesh, MeshIoError> {
    super::lex::text(bytes).and_then(parse).map_err(|k| MeshIoError::new(origin, k))
}

const MAX_COUNT: u64 = u32::MAX as u64;

fn header_kind(tok: &[u8]) -> Result<(), String> {
    let t = tok.strip_prefix(b"ST").unwrap_or(tok);
    match t {
        b"OFF" | b"COFF" | b"NOFF" | b"CNOFF" | b"NCOFF" => Ok(()),
        b"4OFF" | b"nOFF" | b"C4OFF" | b"N4OFF" => {
            Err(format!("{} (not 3-D) is not supported", super::error::token_text(tok)))
        }
        _ => Err(format!("expected OFF/COFF/NOFF/CNOFF, found {:?}", super::error::token_text(tok))),
    }
}

/// Parses the bytes of an OFF file.
pub fn parse(bytes: &[u8]) -> Result<Mesh, MeshIoErrorKind> {
    let mut lines = Lines::new(bytes);
    let header_err = |line: Option<usize>, message: String| MeshIoErrorKind::Header { line, message };

    let Some((hline, hcontent)) = lines.next_content() else {
        return Err(header_err(None, "empty file (no OFF header)".into()));
    };
    let mut htoks = tokens(hcontent);
    let first = htoks.next().unwrap_or_default();
    header_kind(first).map_err(|m| header_err(Some(hline), m + &super::lex::format_hint(bytes, "OFF")))?;

    // Counts: on the header line, or on the following content line(s).
    let mut counts: Vec<(u64, usize)> = Vec::with_capacity(3);
    let mut rest_on_header: Vec<&[u8]> = htoks.collect();
    if rest_on_header.first() == Some(&&b"BINARY"[..]) {
        return Err(header_err(Some(hline), "binary OFF is not supported".into()));
    }
    let mut count_line = hline;
    loop {
        for t in rest_on_header.drain(..) {
            if counts.len() == 3 {
                return Err(header_err(Some(count_line), "unexpected value after the three counts".into()));
            }
            counts.push((parse_count(t, count_line)?, count_line));
        }
        if counts.len() >= 2 {
            break;
        }
        let Some((n, l)) = lines.next_content() else {
            return Err(MeshIoErrorKind::Header {
                line: Some(lines.line()),
                message: "file ends before the vertex/face counts".into(),
            });
        };
        count_line = n;
        rest_on_header = tokens(l).collect();
    }
    let (nv, nf) = (counts[0].0, counts[1].0);
    for (what, n) in [("vertex", nv), ("face", nf)] {
        if n > MAX_COUNT {
            return Err(MeshIoErrorKind::CountTooLarge { element: what.into(), count: n, max: MAX_COUNT });
        }
    }

    // Shortest lines: "0 0 0\n" (6 bytes) per vertex, "3 0 0 0\n" (8) per face.
    let mut vertices = Vec::with_capacity(capped_capacity(nv, lines.remaining(), 6));
    for i in 0..nv as usize {
        let Some((line, l)) = lines.next_content() else {
            return Err(MeshIoErrorKind::Truncated {
                element: "vertex".into(),
                expected: nv,
                found: i as u64,
                line: Some(lines.line()),
            });
        };
        let mut it = tokens(l);
        let mut c = [0.0f64; 3];
        for (k, slot) in c.iter_mut().enumerate() {
            let t =
                it.next().ok_or(MeshIoErrorKind::TooFewValues { line, element: "vertex", expected: 3, found: k })?;
            *slot = parse_f64(t, line)?;
        }
        if c.iter().any(|x| !x.is_finite()) {
            return Err(MeshIoErrorKind::NonFinite { vertex: i, line: Some(line) });
        }
        vertices.push(Vec3::new(c[0], c[1], c[2]));
    }

    let mut faces = Vec::with_capacity(capped_capacity(nf, lines.remaining(), 8));
    let mut corners: Vec<u32> = Vec::with_capacity(8);
    for f in 0..nf as usize {
        let Some((line, l)) = lines.next_content() else {
            return Err(MeshIoErrorKind::Truncated {
                element: "face".into(),
                expected: nf,
                found: f as u64,
                line: Some(lines.line()),
            });
        };
        let mut it = tokens(l);
        let k_tok = it.next().unwrap_or_default();
        let k = parse_int(k_tok, line)?;
        if k < 3 {
            return Err(MeshIoErrorKind::FaceTooSmall { face: f, n: k.max(0) as u64, line: Some(line) });
        }
        corners.clear();
        // Bounded by the tokens actually on the line, whatever `k` declares.
        for found in 0..k as u64 {
            let t = it.next().ok_or(MeshIoErrorKind::TooFewValues {
                line,
                element: "face",
                expected: usize::try_from(k).unwrap_or(usize::MAX),
                found: found as usize,
            })?;
            let idx = parse_int(t, line)?;
            if idx < 0 {
                return Err(MeshIoErrorKind::NegativeIndex { index: idx, face: Some(f), line: Some(line) });
            }
            if idx as u64 >= nv {
                return Err(MeshIoErrorKind::FaceIndexOutOfRange {
                    face: f,
                    index: idx,
                    n_vertices: nv as usize,
                    line: Some(line),
                });
            }
            corners.push(idx as u32);
        }
        for j in 1..corners.len() - 1 {
            faces.push([corners[0], corners[j], corners[j + 1]]);
        }
    }
    Ok(Mesh::new(vertices, faces)?)
}

/// Writes OFF text (`{}` formatting: shortest text that parses back to the same value).
pub fn write_off_to<W: Write>(w: &mut W, mesh: &Mesh, precision: Precision) -> std::io::Result<()> {
    writeln!(w, "OFF")?;
    writeln!(w, "{} {} 0", mesh.n_vertices(), mesh.n_faces())?;
    for v in mesh.vertices() {
        write_coord(w, v, precision)?;
        w.write_all(b"\n")?;
    }
    for [a, b, c] in mesh.faces() {
        writeln!(w, "3 {a} {b} {c}")?;
    }
    Ok(())
}

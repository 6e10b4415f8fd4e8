//! PLY (Stanford polygon format): reader (ascii, binary little and big endian) and writer.
//!
//! Read: the header is parsed by `ply-rs-bw`, after checks of our own that it can hold no
//! surprise (UTF-8, `end_header` present, no duplicate element or property names, which the
//! crate would silently merge and so misalign a binary payload). Required: element `vertex`
//! with scalar `x`, `y`, `z` of any numeric type, and element `face` with an integer list
//! `vertex_indices` (or `vertex_index`); every other element and property is read past and
//! ignored. Before any element is read, its declared count is checked against the bytes left
//! (binary) and capacity is capped by them, so a declared 10^12 allocates nothing. Binary
//! elements are decoded by `ply-rs-bw`; ascii lines by our tokenizer, so errors name the line and
//! the token (and `nan`/`inf`, which the crate's grammar refuses, reach the non-finite check).

use std::io::Write;
use std::path::Path;

use ply_rs_bw::parser::{Parser, Reader};
use ply_rs_bw::ply::{
    ElementDef, Encoding, Header, Property, PropertyAccess, PropertyAccessResult, PropertyType, ScalarType,
};

use super::error::{one_line, token_text};
use super::lex::{capped_capacity, parse_count, parse_f64, parse_int, strip_comment, tokens, Lines};
use super::write::{write_coord, PlyEncoding, Precision};
use super::{MeshIoError, MeshIoErrorKind};
use crate::math::Vec3;
use crate::mesh::Mesh;

/// Reads a PLY file.
pub fn read_ply(path: &Path) -> Result<Mesh, MeshIoError> {
    let bytes = std::fs::read(path).map_err(|e| MeshIoError::new(path, e.into()))?;
    parse_ply(&bytes, path)
}

/// Parses PLY bytes; `origin` names the source in errors.
pub fn parse_ply(bytes: &[u8], origin: &Path) -> Result<Mesh, MeshIoError> {
    super::lex::text(bytes).and_then(parse).map_err(|k| MeshIoError::new(origin, k))
}

const MAX_COUNT: u64 = u32::MAX as u64;
const INDEX_NAMES: [&str; 2] = ["vertex_indices", "vertex_index"];

/// One decoded element: the values we use, whatever element it belongs to.
#[derive(Default)]
struct Item {
    xyz: [f64; 3],
    indices: Vec<i64>,
}

fn scalar_f64(p: &Property) -> Option<f64> {
    Some(match *p {
        Property::Char(v) => v.into(),
        Property::UChar(v) => v.into(),
        Property::Short(v) => v.into(),
        Property::UShort(v) => v.into(),
        Property::Int(v) => v.into(),
        Property::UInt(v) => v.into(),
        Property::Float(v) => v.into(),
        Property::Double(v) => v,
        _ => return None,
    })
}

fn list_i64(p: Property) -> Option<Vec<i64>> {
    Some(match p {
        Property::ListChar(v) => v.into_iter().map(i64::from).collect(),
        Property::ListUChar(v) => v.into_iter().map(i64::from).collect(),
        Property::ListShort(v) => v.into_iter().map(i64::from).collect(),
        Property::ListUShort(v) => v.into_iter().map(i64::from).collect(),
        Property::ListInt(v) => v.into_iter().map(i64::from).collect(),
        Property::ListUInt(v) => v.into_iter().map(i64::from).collect(),
        _ => return None,
    })
}

impl PropertyAccess for Item {
    fn new() -> Self {
        Self::default()
    }
    fn set_property(&mut self, name: &str, property: Property) -> PropertyAccessResult {
        let axis = match name {
            "x" => Some(0),
            "y" => Some(1),
            "z" => Some(2),
            _ => None,
        };
        if let Some(a) = axis {
            return match scalar_f64(&property) {
                Some(v) => {
                    self.xyz[a] = v;
                    PropertyAccessResult::Set
                }
                None => PropertyAccessResult::UnsupportedType,
            };
        }
        if INDEX_NAMES.contains(&name) {
            return match list_i64(property) {
                Some(v) => {
                    self.indices = v;
                    PropertyAccessResult::Set
                }
                None => PropertyAccessResult::UnsupportedType,
            };
        }
        PropertyAccessResult::Ignored
    }
}

fn scalar_size(t: &ScalarType) -> usize {
    match t {
        ScalarType::Char | ScalarType::UChar => 1,
        ScalarType::Short | ScalarType::UShort => 2,
        ScalarType::Int | ScalarType::UInt | ScalarType::Float => 4,
        ScalarType::Double => 8,
    }
}

fn is_integer(t: &ScalarType) -> bool {
    !matches!(t, ScalarType::Float | ScalarType::Double)
}

/// Smallest binary size of one element: scalars plus list counts (empty lists).
fn min_binary_size(def: &ElementDef) -> usize {
    def.properties
        .values()
        .map(|p| match &p.data_type {
            PropertyType::Scalar(t) => scalar_size(t),
            PropertyType::List(c, _) => scalar_size(c),
        })
        .sum()
}

fn element_label(name: &str) -> &'static str {
    match name {
        "vertex" => "vertex",
        "face" => "face",
        _ => "element",
    }
}

/// Where the header ends, checked line by line before `ply-rs-bw` sees it.
struct HeaderScan {
    len: usize,
    lines: usize,
    elements: usize,
    properties: usize,
}

fn scan_header(bytes: &[u8]) -> Result<HeaderScan, MeshIoErrorKind> {
    let mut lines = Lines::new(bytes);
    let (mut elements, mut properties) = (0, 0);
    while let Some((n, l)) = lines.next_line() {
        let s = std::str::from_utf8(l).map_err(|_| MeshIoErrorKind::InvalidUtf8 { line: n })?;
        let s = s.trim();
        if n == 1 && s != "ply" {
            let message = format!("first line must be 'ply'{}", super::lex::format_hint(bytes, "PLY"));
            return Err(MeshIoErrorKind::Header { line: Some(1), message });
        }
        let word = s.split_ascii_whitespace().next().unwrap_or("");
        match word {
            "element" => elements += 1,
            "property" => properties += 1,
            "end_header" => {
                return Ok(HeaderScan { len: bytes.len() - lines.remaining(), lines: n, elements, properties })
            }
            _ => {}
        }
    }
    if lines.line() == 0 {
        return Err(MeshIoErrorKind::Header { line: None, message: "empty file".into() });
    }
    Err(MeshIoErrorKind::Header { line: Some(lines.line()), message: "no 'end_header' line".into() })
}

fn check_header(h: &Header, scan: &HeaderScan) -> Result<(), MeshIoErrorKind> {
    let n_props: usize = h.elements.values().map(|e| e.properties.len()).sum();
    if h.elements.len() != scan.elements || n_props != scan.properties {
        return Err(MeshIoErrorKind::Header { line: None, message: "duplicate element or property name".into() });
    }
    let vertex =
        h.elements.get("vertex").ok_or_else(|| MeshIoErrorKind::MissingElement { element: "vertex".into() })?;
    for axis in ["x", "y", "z"] {
        match vertex.properties.get(axis).map(|p| &p.data_type) {
            Some(PropertyType::Scalar(_)) => {}
            _ => return Err(MeshIoErrorKind::MissingProperty { element: "vertex".into(), property: axis.into() }),
        }
    }
    let face = h.elements.get("face").ok_or_else(|| MeshIoErrorKind::MissingElement { element: "face".into() })?;
    let list = INDEX_NAMES.iter().find_map(|n| face.properties.get(*n)).map(|p| &p.data_type);
    match list {
        Some(PropertyType::List(c, t)) if is_integer(c) && is_integer(t) => {}
        _ => {
            return Err(MeshIoErrorKind::MissingProperty { element: "face".into(), property: "vertex_indices".into() })
        }
    }
    for (what, n) in [("vertex", vertex.count), ("face", face.count)] {
        if n as u64 > MAX_COUNT {
            return Err(MeshIoErrorKind::CountTooLarge { element: what.into(), count: n as u64, max: MAX_COUNT });
        }
    }
    Ok(())
}

/// What the reader keeps: vertex positions and the face index lists, flattened.
struct Collected {
    vertices: Vec<Vec3>,
    /// Per face: (first index into `indices`, count, line in ascii files).
    faces: Vec<(usize, usize, Option<usize>)>,
    indices: Vec<i64>,
}

impl Collected {
    fn take(&mut self, element: &str, item: Item, line: Option<usize>) -> Result<(), MeshIoErrorKind> {
        match element {
            "vertex" => {
                if item.xyz.iter().any(|c| !c.is_finite()) {
                    return Err(MeshIoErrorKind::NonFinite { vertex: self.vertices.len(), line });
                }
                self.vertices.push(Vec3::new(item.xyz[0], item.xyz[1], item.xyz[2]));
            }
            "face" => {
                self.faces.push((self.indices.len(), item.indices.len(), line));
                self.indices.extend_from_slice(&item.indices);
            }
            _ => {}
        }
        Ok(())
    }
}

fn parse(bytes: &[u8]) -> Result<Mesh, MeshIoErrorKind> {
    let scan = scan_header(bytes)?;
    let parser = Parser::<Item>::new();
    let mut reader = Reader::new(&bytes[..scan.len]);
    let header = parser
        .read_header(&mut reader)
        .map_err(|e| MeshIoErrorKind::Header { line: e.line(), message: one_line(&e.to_string()) })?;
    check_header(&header, &scan)?;
    let payload = &bytes[scan.len..];

    let mut out = Collected { vertices: Vec::new(), faces: Vec::new(), indices: Vec::new() };
    match header.encoding {
        Encoding::Ascii => read_ascii(payload, scan.lines, &header, &mut out)?,
        Encoding::BinaryLittleEndian | Encoding::BinaryBigEndian => read_binary(&parser, payload, &header, &mut out)?,
    }

    let n = out.vertices.len();
    let mut faces = Vec::with_capacity(out.faces.len());
    for (f, &(start, k, line)) in out.faces.iter().enumerate() {
        let idx = &out.indices[start..start + k];
        if k < 3 {
            return Err(MeshIoErrorKind::FaceTooSmall { face: f, n: k as u64, line });
        }
        for &i in idx {
            if i < 0 {
                return Err(MeshIoErrorKind::NegativeIndex { index: i, face: Some(f), line });
            }
            if i as u64 >= n as u64 {
                return Err(MeshIoErrorKind::FaceIndexOutOfRange { face: f, index: i, n_vertices: n, line });
            }
        }
        for j in 1..k - 1 {
            faces.push([idx[0] as u32, idx[j] as u32, idx[j + 1] as u32]);
        }
    }
    Ok(Mesh::new(out.vertices, faces)?)
}

fn reserve_for(out: &mut Collected, def: &ElementDef, remaining: usize, min_bytes: usize) {
    let cap = capped_capacity(def.count as u64, remaining, min_bytes);
    match def.name.as_str() {
        "vertex" => out.vertices.reserve(cap),
        "face" => {
            out.faces.reserve(cap);
            out.indices.reserve(cap.saturating_mul(3));
        }
        _ => {}
    }
}

fn read_binary(
    parser: &Parser<Item>,
    payload: &[u8],
    header: &Header,
    out: &mut Collected,
) -> Result<(), MeshIoErrorKind> {
    let mut rest = payload;
    let big = header.encoding == Encoding::BinaryBigEndian;
    for (name, def) in &header.elements {
        let min = min_binary_size(def);
        if min == 0 {
            continue; // no properties: nothing stored, however many are declared
        }
        let fit = (rest.len() / min) as u64;
        if def.count as u64 > fit {
            // Cheap pre-check: fewer bytes remain than even the smallest elements need.
            return Err(MeshIoErrorKind::Truncated {
                element: name.clone(),
                expected: def.count as u64,
                found: fit,
                line: None,
            });
        }
        reserve_for(out, def, rest.len(), min);
        for i in 0..def.count {
            let r = if big {
                parser.read_big_endian_element(&mut rest, def)
            } else {
                parser.read_little_endian_element(&mut rest, def)
            };
            let item = r.map_err(|e| {
                if e.kind() == std::io::ErrorKind::UnexpectedEof {
                    MeshIoErrorKind::Truncated {
                        element: name.clone(),
                        expected: def.count as u64,
                        found: i as u64,
                        line: None,
                    }
                } else {
                    MeshIoErrorKind::Header {
                        line: None,
                        message: format!("element '{name}' {i}: {}", one_line(&e.to_string())),
                    }
                }
            })?;
            out.take(name, item, None)?;
        }
    }
    Ok(())
}

fn ascii_scalar(t: &ScalarType, tok: &[u8], line: usize) -> Result<f64, MeshIoErrorKind> {
    if is_integer(t) {
        let v = parse_int(tok, line)?;
        let (lo, hi): (i64, i64) = match t {
            ScalarType::Char => (i8::MIN.into(), i8::MAX.into()),
            ScalarType::UChar => (0, u8::MAX.into()),
            ScalarType::Short => (i16::MIN.into(), i16::MAX.into()),
            ScalarType::UShort => (0, u16::MAX.into()),
            ScalarType::Int => (i32::MIN.into(), i32::MAX.into()),
            _ => (0, u32::MAX.into()),
        };
        if v < lo || v > hi {
            return Err(MeshIoErrorKind::BadNumber { line, token: token_text(tok) });
        }
        Ok(v as f64)
    } else {
        parse_f64(tok, line)
    }
}

fn read_ascii(
    payload: &[u8],
    header_lines: usize,
    header: &Header,
    out: &mut Collected,
) -> Result<(), MeshIoErrorKind> {
    let mut lines = Lines::new(payload);
    for (name, def) in &header.elements {
        if def.properties.is_empty() {
            continue;
        }
        let label = element_label(name);
        reserve_for(out, def, lines.remaining(), 2);
        for i in 0..def.count {
            let Some((n, l)) = next_data_line(&mut lines) else {
                return Err(MeshIoErrorKind::Truncated {
                    element: name.clone(),
                    expected: def.count as u64,
                    found: i as u64,
                    line: Some(header_lines + lines.line()),
                });
            };
            let line = header_lines + n;
            let mut toks = tokens(l);
            let mut found = 0usize;
            let mut next = |need: usize| {
                let t =
                    toks.next().ok_or(MeshIoErrorKind::TooFewValues { line, element: label, expected: need, found });
                found += 1;
                t
            };
            let mut item = Item::default();
            let expected = def.properties.len();
            for (pname, p) in &def.properties {
                match &p.data_type {
                    PropertyType::Scalar(t) => {
                        let tok = next(expected)?;
                        let axis = ["x", "y", "z"].iter().position(|a| a == pname);
                        if let Some(a) = axis {
                            item.xyz[a] = ascii_scalar(t, tok, line)?;
                        }
                    }
                    PropertyType::List(_, _) => {
                        let k = parse_count(next(expected)?, line)?;
                        let keep = INDEX_NAMES.contains(&pname.as_str());
                        for _ in 0..k {
                            let tok = next(expected.saturating_add(usize::try_from(k).unwrap_or(usize::MAX)))?;
                            if keep {
                                item.indices.push(parse_int(tok, line)?);
                            }
                        }
                    }
                }
            }
            out.take(name, item, Some(line))?;
        }
    }
    Ok(())
}

/// Next line holding data (blank lines, and `#` comments some writers add, are skipped).
fn next_data_line<'a>(lines: &mut Lines<'a>) -> Option<(usize, &'a [u8])> {
    while let Some((n, l)) = lines.next_line() {
        let l = strip_comment(l);
        if !l.iter().all(|b| super::lex::is_space(*b)) {
            return Some((n, l));
        }
    }
    None
}

/// Writes a PLY file: `float` (or `double`) x y z and a `uchar`/`int` `vertex_indices` list.
pub fn write_ply_to<W: Write>(
    w: &mut W,
    mesh: &Mesh,
    precision: Precision,
    encoding: PlyEncoding,
) -> std::io::Result<()> {
    let format = match encoding {
        PlyEncoding::Ascii => "ascii",
        PlyEncoding::BinaryLittleEndian => "binary_little_endian",
        PlyEncoding::BinaryBigEndian => "binary_big_endian",
    };
    let ty = match precision {
        Precision::F32 => "float",
        Precision::F64 => "double",
    };
    let index_ty = if mesh.n_vertices() > i32::MAX as usize { "uint" } else { "int" };
    write!(w, "ply\nformat {format} 1.0\ncomment written by neuromorph\nelement vertex {}\n", mesh.n_vertices())?;
    for a in ["x", "y", "z"] {
        writeln!(w, "property {ty} {a}")?;
    }
    write!(w, "element face {}\nproperty list uchar {index_ty} vertex_indices\nend_header\n", mesh.n_faces())?;
    match encoding {
        PlyEncoding::Ascii => {
            for v in mesh.vertices() {
                write_coord(w, v, precision)?;
                w.write_all(b"\n")?;
            }
            for [a, b, c] in mesh.faces() {
                writeln!(w, "3 {a} {b} {c}")?;
            }
        }
        PlyEncoding::BinaryLittleEndian | PlyEncoding::BinaryBigEndian => {
            let le = encoding == PlyEncoding::BinaryLittleEndian;
            let mut buf = Vec::with_capacity(24);
            for v in mesh.vertices() {
                buf.clear();
                for c in [v.x, v.y, v.z] {
                    match (precision, le) {
                        (Precision::F32, true) => buf.extend_from_slice(&(c as f32).to_le_bytes()),
                        (Precision::F32, false) => buf.extend_from_slice(&(c as f32).to_be_bytes()),
                        (Precision::F64, true) => buf.extend_from_slice(&c.to_le_bytes()),
                        (Precision::F64, false) => buf.extend_from_slice(&c.to_be_bytes()),
                    }
                }
                w.write_all(&buf)?;
            }
            for f in mesh.faces() {
                buf.clear();
                buf.push(3);
                for &i in f {
                    buf.extend_from_slice(&if le { i.to_le_bytes() } else { i.to_be_bytes() });
                }
                w.write_all(&buf)?;
            }
        }
    }
    Ok(())
}

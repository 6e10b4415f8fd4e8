//! OFF reader (minimal; to be completed: COFF/NOFF, polygon fans, count checks).

use std::path::Path;

use super::{MeshIoError, MeshIoErrorKind};
use crate::math::Vec3;
use crate::mesh::Mesh;

/// Reads an OFF file.
pub fn read_off(path: &Path) -> Result<Mesh, MeshIoError> {
    let err = |kind| MeshIoError::new(path, kind);
    let text = std::fs::read_to_string(path).map_err(|e| err(MeshIoErrorKind::Io(e)))?;
    let mut tokens = text.lines().enumerate().flat_map(|(i, l)| {
        l.split('#').next().unwrap_or("").split_whitespace().map(move |t| (i + 1, t))
    });
    let parse = |x: Option<(usize, &str)>| -> Result<f64, MeshIoError> {
        let (line, t) = x.ok_or_else(|| err(MeshIoErrorKind::Parse { line: 0, message: "unexpected end of file".into() }))?;
        t.parse::<f64>().map_err(|_| err(MeshIoErrorKind::Parse { line, message: format!("bad number {t:?}") }))
    };
    match tokens.next() {
        Some((_, "OFF")) => {}
        _ => return Err(err(MeshIoErrorKind::Parse { line: 1, message: "missing OFF header".into() })),
    }
    let nv = parse(tokens.next())? as usize;
    let nf = parse(tokens.next())? as usize;
    let _ne = parse(tokens.next())?;
    let mut v = Vec::new();
    for _ in 0..nv {
        v.push(Vec3::new(parse(tokens.next())?, parse(tokens.next())?, parse(tokens.next())?));
    }
    let mut f = Vec::new();
    for _ in 0..nf {
        let k = parse(tokens.next())? as usize;
        let idx: Vec<u32> = (0..k).map(|_| parse(tokens.next()).map(|x| x as u32)).collect::<Result<_, _>>()?;
        for j in 1..k.saturating_sub(1) {
            f.push([idx[0], idx[j], idx[j + 1]]);
        }
    }
    Mesh::new(v, f).map_err(|e| err(MeshIoErrorKind::Mesh(e)))
}

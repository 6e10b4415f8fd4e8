//! Sparse keypoint ground truth (SHREC'20 style): each shape names the vertices of some keypoints,
//! a pair is evaluated on the keypoints both shapes have.
//!
//! File format, one file per shape (`<dir>/<shape>.<ext>`, text):
//! ```text
//! # comment lines and blank lines are skipped
//! keypoint_id vertex_index
//! ```
//! Both are non-negative integers, `vertex_index` 0-based; ids need not be contiguous or sorted
//! (missing keypoints are simply absent); an id may appear only once per file.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

use crate::mesh::VertexId;

use super::error::EvalError;

/// The keypoints of one shape: id → vertex, sorted by id.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Keypoints {
    points: BTreeMap<u64, VertexId>,
}

impl Keypoints {
    /// From (id, vertex) pairs; a repeated id is an error.
    pub fn new(pairs: impl IntoIterator<Item = (u64, VertexId)>) -> Result<Self, EvalError> {
        let mut points = BTreeMap::new();
        for (line, (id, v)) in pairs.into_iter().enumerate() {
            if points.insert(id, v).is_some() {
                return Err(EvalError::Parse {
                    path: "<keypoints>".into(),
                    line: line + 1,
                    message: format!("keypoint id {id} repeated"),
                });
            }
        }
        Ok(Self { points })
    }

    /// Parses a keypoint file.
    pub fn read(path: &Path) -> Result<Self, EvalError> {
        let text = std::fs::read_to_string(path).map_err(|e| EvalError::io(path, e))?;
        Self::parse(&text, path)
    }

    /// Parses keypoint text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &Path) -> Result<Self, EvalError> {
        let mut points = BTreeMap::new();
        for (i, raw) in text.lines().enumerate() {
            let line = i + 1;
            let bad = |message: String| EvalError::Parse { path: origin.to_path_buf(), line, message };
            let l = raw.split('#').next().unwrap_or("").trim();
            if l.is_empty() {
                continue;
            }
            let toks: Vec<&str> = l.split_whitespace().collect();
            if toks.len() != 2 {
                return Err(bad(format!("expected `keypoint_id vertex_index`, found {} values", toks.len())));
            }
            let id: u64 = toks[0].parse().map_err(|_| bad(format!("bad keypoint id {:?}", short(toks[0]))))?;
            let v: VertexId = toks[1].parse().map_err(|_| bad(format!("bad vertex index {:?}", short(toks[1]))))?;
            if points.insert(id, v).is_some() {
                return Err(bad(format!("keypoint id {id} repeated")));
            }
        }
        Ok(Self { points })
    }

    /// Writes the file atomically (ids ascending).
    pub fn write(&self, path: &Path) -> Result<(), EvalError> {
        crate::atomic::write_atomic_with(path, |w| {
            writeln!(w, "# keypoint_id vertex_index (0-based)")?;
            for (id, v) in &self.points {
                writeln!(w, "{id} {v}")?;
            }
            Ok(())
        })
        .map_err(|e| EvalError::io(path, e))
    }

    /// Number of keypoints.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True without keypoints.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Vertex of keypoint `id`.
    pub fn get(&self, id: u64) -> Option<VertexId> {
        self.points.get(&id).copied()
    }

    /// (id, vertex), ids ascending.
    pub fn iter(&self) -> impl Iterator<Item = (u64, VertexId)> + '_ {
        self.points.iter().map(|(&i, &v)| (i, v))
    }

    /// Largest vertex index (for range checks).
    pub fn max_vertex(&self) -> Option<VertexId> {
        self.points.values().copied().max()
    }

    /// The keypoints of `self` (source) and `target` with the same id: (ids, source vertices,
    /// target vertices), ids ascending.
    pub fn shared_with(&self, target: &Keypoints) -> (Vec<u64>, Vec<VertexId>, Vec<VertexId>) {
        let mut ids = Vec::new();
        let mut s = Vec::new();
        let mut t = Vec::new();
        for (&id, &v) in &self.points {
            if let Some(&w) = target.points.get(&id) {
                ids.push(id);
                s.push(v);
                t.push(w);
            }
        }
        (ids, s, t)
    }
}

fn short(t: &str) -> String {
    t.chars().take(24).collect()
}

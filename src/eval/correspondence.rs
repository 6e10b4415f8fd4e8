//! Point-to-point maps between two shapes: for each vertex of a source, a vertex of a target.
//!
//! File format (the camel `maps/A_to_B` format): one integer a line, line i holds the 0-based
//! target vertex of source vertex i; blank lines are skipped. MATLAB exports (1-based) are read
//! with `IndexBase::One`.

use std::io::Write;
use std::path::Path;

use crate::mesh::io::{read_point_map, IndexBase};
use crate::mesh::VertexId;

use super::error::EvalError;

/// A vertex-to-vertex map from a source shape to a target shape, `(n_source_vertices)` entries,
/// each `< n_target`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PointMap {
    targets: Vec<VertexId>,
    n_target: usize,
}

/// The same type under the name the pipeline uses for a predicted correspondence.
pub type Correspondence = PointMap;

impl PointMap {
    /// Builds a map, checking every entry against the target's vertex count.
    pub fn new(targets: Vec<VertexId>, n_target: usize) -> Result<Self, EvalError> {
        check_range("point map", &targets, n_target)?;
        Ok(Self { targets, n_target })
    }

    /// The identity map on `n` vertices (shared topology).
    pub fn identity(n: usize) -> Self {
        Self { targets: (0..n as VertexId).collect(), n_target: n }
    }

    /// Reads a map file and checks its length against the source and its entries against the target.
    pub fn read(path: &Path, base: IndexBase, n_source: usize, n_target: usize) -> Result<Self, EvalError> {
        let targets = read_point_map(path, base).map_err(|e| EvalError::io(path, e.kind))?;
        if targets.len() != n_source {
            return Err(EvalError::MapLength {
                what: path.display().to_string(),
                expected: n_source,
                got: targets.len(),
            });
        }
        check_range(&path.display().to_string(), &targets, n_target)?;
        Ok(Self { targets, n_target })
    }

    /// Writes the map (0-based, one line per source vertex) atomically.
    pub fn write(&self, path: &Path) -> Result<(), EvalError> {
        crate::atomic::write_atomic_with(path, |w| {
            for t in &self.targets {
                writeln!(w, "{t}")?;
            }
            Ok(())
        })
        .map_err(|e| EvalError::io(path, e))
    }

    /// Target vertex of source vertex `v` (`None` if `v` is not a source vertex).
    pub fn get(&self, v: VertexId) -> Option<VertexId> {
        self.targets.get(v as usize).copied()
    }

    /// All entries, `(n_source_vertices)`.
    pub fn as_slice(&self) -> &[VertexId] {
        &self.targets
    }

    /// Number of source vertices.
    pub fn n_source(&self) -> usize {
        self.targets.len()
    }

    /// Number of target vertices.
    pub fn n_target(&self) -> usize {
        self.n_target
    }

    /// `other ∘ self`: source → self's target → other's target. `None` if the shapes do not chain.
    pub fn then(&self, other: &PointMap) -> Option<PointMap> {
        if other.n_source() != self.n_target {
            return None;
        }
        Some(PointMap {
            targets: self.targets.iter().map(|&t| other.targets[t as usize]).collect(),
            n_target: other.n_target,
        })
    }
}

/// A per-pair file name: `{source}` and `{target}` become the shape names, `{source_num}` and
/// `{target_num}` the number the name ends with, without leading zeros (`camel-gallop-01` → `1`,
/// for the camel `maps/1_to_3` naming; the whole name if it ends with no digit).
pub fn expand_pair_pattern(pattern: &str, source: &str, target: &str) -> String {
    pattern
        .replace("{source_num}", &trailing_number(source))
        .replace("{target_num}", &trailing_number(target))
        .replace("{source}", source)
        .replace("{target}", target)
}

fn trailing_number(name: &str) -> String {
    let digits = &name[name.trim_end_matches(|c: char| c.is_ascii_digit()).len()..];
    if digits.is_empty() {
        return name.to_string();
    }
    let t = digits.trim_start_matches('0');
    if t.is_empty() {
        "0".into()
    } else {
        t.into()
    }
}

pub(crate) fn check_range(what: &str, indices: &[VertexId], n_vertices: usize) -> Result<(), EvalError> {
    match indices.iter().position(|&i| i as usize >= n_vertices) {
        Some(entry) => {
            Err(EvalError::IndexOutOfRange { what: what.to_string(), entry, index: indices[entry] as u64, n_vertices })
        }
        None => Ok(()),
    }
}

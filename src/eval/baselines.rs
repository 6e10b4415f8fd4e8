//! Reference maps evaluated by the same code as predictions: identity (shared topology), nearest
//! neighbour in 3-D after the official normalisation, and a seeded uniform random map; plus map
//! files on disk and maps held in memory. All implement [`MapProvider`].

use std::collections::HashMap;
use std::path::PathBuf;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::geometry::{normalize_official, OFFICIAL_TOTAL_AREA};
use crate::mesh::io::IndexBase;
use crate::mesh::{Mesh, VertexId};

use super::correspondence::PointMap;
use super::error::EvalError;

/// One pair as a map provider sees it.
#[derive(Debug, Clone, Copy)]
pub struct PairContext<'a> {
    /// Source shape name.
    pub source: &'a str,
    /// Target shape name.
    pub target: &'a str,
    /// Source mesh (as loaded, full resolution).
    pub source_mesh: &'a Mesh,
    /// Target mesh.
    pub target_mesh: &'a Mesh,
}

/// Something that predicts a dense map source → target for a pair.
pub trait MapProvider: Sync + Send {
    /// The map of `pair`, `(n_source_vertices)` target vertices.
    fn map(&self, pair: &PairContext<'_>) -> Result<PointMap, EvalError>;
    /// Files the map of `pair` is read from (hashed into the summary); none for computed maps.
    fn input_files(&self, _pair: &PairContext<'_>) -> Vec<PathBuf> {
        Vec::new()
    }
}

/// The identity map: vertex i → vertex i. Needs shared topology (equal vertex counts).
#[derive(Debug, Clone, Copy, Default)]
pub struct IdentityMap;

impl MapProvider for IdentityMap {
    fn map(&self, p: &PairContext<'_>) -> Result<PointMap, EvalError> {
        let (ns, nt) = (p.source_mesh.n_vertices(), p.target_mesh.n_vertices());
        if ns != nt {
            return Err(EvalError::TopologyMismatch {
                source_shape: p.source.into(),
                target_shape: p.target.into(),
                n_source: ns,
                n_target: nt,
            });
        }
        Ok(PointMap::identity(ns))
    }
}

/// Nearest target vertex in 3-D after both shapes get the official normalisation (centred on the
/// vertex mean, scaled to area 0.44; no rotation): the "no learning" baseline for aligned data.
#[derive(Debug, Clone, Copy, Default)]
pub struct NearestNeighbourMap;

impl MapProvider for NearestNeighbourMap {
    fn map(&self, p: &PairContext<'_>) -> Result<PointMap, EvalError> {
        nearest_neighbour_map(p.source_mesh, p.target_mesh)
    }
}

/// The nearest-neighbour map of two meshes after the official normalisation.
pub fn nearest_neighbour_map(source: &Mesh, target: &Mesh) -> Result<PointMap, EvalError> {
    if target.n_vertices() == 0 {
        return Err(EvalError::EmptyPointSet { what: "target" });
    }
    let norm = |m: &Mesh| {
        normalize_official(m, OFFICIAL_TOTAL_AREA)
            .map(|(n, _)| n)
            .map_err(|e| EvalError::Config { field: "nearest_neighbour", message: e.to_string() })
    };
    let (s, t) = (norm(source)?, norm(target)?);
    let rows: Vec<[f64; 3]> = t.vertices().iter().map(|v| [v.x, v.y, v.z]).collect();
    let tree: ImmutableKdTree<f64, 3> = ImmutableKdTree::new_from_slice(&rows);
    let targets: Vec<VertexId> = s
        .vertices()
        .par_iter()
        .map(|v| tree.nearest_one::<SquaredEuclidean>(&[v.x, v.y, v.z]).item as VertexId)
        .collect();
    PointMap::new(targets, t.n_vertices())
}

/// Every source vertex to a uniform random target vertex. The stream of a pair depends only on
/// the seed and the two shape names, so results do not depend on pair order or threads.
#[derive(Debug, Clone, Copy, Default)]
pub struct RandomMap {
    /// Base seed.
    pub seed: u64,
}

impl MapProvider for RandomMap {
    fn map(&self, p: &PairContext<'_>) -> Result<PointMap, EvalError> {
        let nt = p.target_mesh.n_vertices();
        if nt == 0 {
            return Err(EvalError::EmptyPointSet { what: "target" });
        }
        let mut rng = ChaCha8Rng::seed_from_u64(pair_seed(self.seed, p.source, p.target));
        let targets = (0..p.source_mesh.n_vertices()).map(|_| rng.gen_range(0..nt) as VertexId).collect();
        PointMap::new(targets, nt)
    }
}

/// A per-pair seed: blake3 of the base seed and both names, first 8 bytes.
pub fn pair_seed(seed: u64, source: &str, target: &str) -> u64 {
    crate::seed::hashed_seed(b"", seed, &[source.as_bytes(), &[0], target.as_bytes()])
}

/// Map files on disk: `<dir>/<pattern>` with `{source}` and `{target}` replaced by the shape names
/// (default pattern `{source}_to_{target}`; `{source_num}_to_{target_num}` gives the camel `maps/`
/// naming, see [`super::correspondence::expand_pair_pattern`]); one target vertex a line.
#[derive(Debug, Clone)]
pub struct MapFiles {
    /// Folder of the files.
    pub dir: PathBuf,
    /// File name pattern with `{source}` and `{target}`.
    pub pattern: String,
    /// Index base of the entries.
    pub base: IndexBase,
}

impl MapFiles {
    /// The file of a pair.
    pub fn path(&self, source: &str, target: &str) -> PathBuf {
        self.dir.join(super::correspondence::expand_pair_pattern(&self.pattern, source, target))
    }
}

impl MapProvider for MapFiles {
    fn map(&self, p: &PairContext<'_>) -> Result<PointMap, EvalError> {
        PointMap::read(
            &self.path(p.source, p.target),
            self.base,
            p.source_mesh.n_vertices(),
            p.target_mesh.n_vertices(),
        )
    }
    fn input_files(&self, p: &PairContext<'_>) -> Vec<PathBuf> {
        vec![self.path(p.source, p.target)]
    }
}

/// Maps held in memory, keyed by (source, target) names: the API for predictions made in-process.
#[derive(Debug, Clone, Default)]
pub struct InMemoryMaps {
    /// The maps.
    pub maps: HashMap<(String, String), PointMap>,
}

impl MapProvider for InMemoryMaps {
    fn map(&self, p: &PairContext<'_>) -> Result<PointMap, EvalError> {
        let m = self.maps.get(&(p.source.to_string(), p.target.to_string())).ok_or_else(|| EvalError::Config {
            field: "in-memory maps",
            message: format!("no map for pair {} → {}", p.source, p.target),
        })?;
        if m.n_source() != p.source_mesh.n_vertices() {
            return Err(EvalError::MapLength {
                what: format!("{} → {}", p.source, p.target),
                expected: p.source_mesh.n_vertices(),
                got: m.n_source(),
            });
        }
        if m.n_target() != p.target_mesh.n_vertices() {
            return Err(EvalError::Config {
                field: "in-memory maps",
                message: format!(
                    "map {} → {} is for {} target vertices, the target has {}",
                    p.source,
                    p.target,
                    m.n_target(),
                    p.target_mesh.n_vertices()
                ),
            });
        }
        Ok(m.clone())
    }
}

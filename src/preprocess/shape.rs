//! Preprocessing of one shape: normalise → decimate → remeshings → geodesic matrix (spec §1).

use std::path::Path;

use super::artifact::ShapeArtifact;
use super::config::{PreprocessConfig, MAX_MATRIX_VERTICES};
use super::error::PreprocessError;
use crate::geometry::decimate::{decimate, DecimateOptions};
use crate::geometry::geodesic::distance_matrix;
use crate::geometry::random_remeshing::{random_remeshings, RemeshOptions};
use crate::geometry::{normalize_official, OFFICIAL_TOTAL_AREA};
use crate::mesh::io::read_mesh;
use crate::mesh::{Mesh, Topology};

/// blake3 of a file's bytes as lowercase hex: the artifact's `source_hash`.
pub fn source_hash(bytes: &[u8]) -> String {
    blake3::hash(bytes).to_hex().to_string()
}

/// Seed stream of the remeshings, distinct from the decimation's (`cfg.seed`).
const REMESH_SEED_SALT: u64 = 0x5245_4d45_5348_0001;

/// Preprocesses one in-memory mesh. `name` and `source_hash` of the result are empty
/// ([`preprocess_file`] fills them).
///
/// Steps: drop faces with a repeated vertex index (zero area, not part of the surface); the
/// official normalisation (spec §1.1) if `cfg.normalize`; decimation to `cfg.target_vertices`
/// with an exact vertex map (§1.2; a mesh already at or below the target is kept, minus
/// unreferenced vertices); `cfg.remeshings.count` random remeshings of the sub-mesh (§1.3) with
/// resolutions in `r_min..=r_max` clipped to the sub-mesh size, so a shape smaller than `r_min`
/// gets identity remeshings as in the official code; the all-pairs geodesic matrix of the
/// sub-mesh (§1.4). Several components are allowed (their cross distances are `+inf`);
/// non-manifold input fails in the decimation with a one-line error.
pub fn preprocess_shape(mesh: &Mesh, cfg: &PreprocessConfig) -> Result<ShapeArtifact, PreprocessError> {
    cfg.validate().map_err(|reason| PreprocessError::InvalidConfig { reason })?;
    let faces: Vec<[u32; 3]> =
        mesh.faces().iter().copied().filter(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2]).collect();
    let clean = Mesh::new(mesh.vertices().to_vec(), faces).map_err(PreprocessError::Normalize)?;
    let topo = Topology::of(&clean);
    let n_used = clean.n_vertices() - topo.unreferenced.len();
    if n_used < 4 || clean.n_faces() < 2 {
        return Err(PreprocessError::TooSmall { n_vertices: n_used, n_faces: clean.n_faces() });
    }
    let (full, normalization) = if cfg.normalize {
        let (m, p) = normalize_official(&clean, OFFICIAL_TOTAL_AREA).map_err(PreprocessError::Normalize)?;
        (m, Some(p))
    } else {
        (clean, None)
    };

    let dec = decimate(
        &full,
        &DecimateOptions { target_vertices: cfg.target_vertices, seed: cfg.seed, ..Default::default() },
    )?;
    let n = dec.mesh.n_vertices();
    if n > MAX_MATRIX_VERTICES {
        return Err(PreprocessError::TooLarge { n_vertices: n, max: MAX_MATRIX_VERTICES });
    }

    let rc = &cfg.remeshings;
    let remeshings = if rc.count == 0 {
        Vec::new()
    } else {
        let r_max = rc.r_max.unwrap_or(n).min(n);
        let opts = RemeshOptions {
            count: rc.count,
            r_min: rc.r_min.min(r_max),
            r_max: Some(r_max),
            seed: cfg.seed ^ REMESH_SEED_SALT,
            ..Default::default()
        };
        random_remeshings(&dec.mesh, &opts)?
    };

    let geodesics = distance_matrix(&dec.mesh, cfg.geodesic)?;
    let params = serde_json::to_value(cfg)
        .map_err(|e| PreprocessError::InvalidConfig { reason: format!("cannot serialise config: {e}") })?;
    Ok(ShapeArtifact {
        name: String::new(),
        source_hash: String::new(),
        params,
        full_vertex_count: mesh.n_vertices(),
        normalization,
        sub: dec.mesh,
        samples: dec.samples,
        remeshings,
        geodesics,
    })
}

/// Reads a mesh file and preprocesses it; the artifact is named after the file stem and carries
/// the blake3 of the file's bytes.
pub fn preprocess_file(path: &Path, cfg: &PreprocessConfig) -> Result<ShapeArtifact, PreprocessError> {
    let bytes = std::fs::read(path).map_err(|source| PreprocessError::Io { path: path.to_path_buf(), source })?;
    let mesh = read_mesh(path)?;
    let mut artifact = preprocess_shape(&mesh, cfg)?;
    artifact.name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    artifact.source_hash = source_hash(&bytes);
    Ok(artifact)
}

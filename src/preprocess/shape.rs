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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::decimate::DecimateError;
    use crate::geometry::geodesic::GeodesicMethod;
    use crate::geometry::total_area;
    use crate::math::Vec3;

    /// A closed UV sphere-like mesh (latitude/longitude grid with poles), radius 1.
    fn uv_sphere(rings: usize, segments: usize) -> Mesh {
        let mut v = vec![Vec3::new(0.0, 0.0, 1.0)];
        for i in 1..rings {
            let th = std::f64::consts::PI * i as f64 / rings as f64;
            for j in 0..segments {
                let ph = 2.0 * std::f64::consts::PI * j as f64 / segments as f64;
                v.push(Vec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()));
            }
        }
        v.push(Vec3::new(0.0, 0.0, -1.0));
        let s = segments as u32;
        let south = v.len() as u32 - 1;
        let id = |i: u32, j: u32| 1 + (i - 1) * s + (j % s);
        let mut f = Vec::new();
        for j in 0..s {
            f.push([0, id(1, j), id(1, j + 1)]);
            f.push([south, id(rings as u32 - 1, j + 1), id(rings as u32 - 1, j)]);
        }
        for i in 1..rings as u32 - 1 {
            for j in 0..s {
                f.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                f.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        Mesh::new(v, f).unwrap()
    }

    fn small_cfg(target: usize, count: usize) -> PreprocessConfig {
        PreprocessConfig {
            target_vertices: target,
            remeshings: super::super::RemeshConfig { count, r_min: 20, r_max: None },
            ..Default::default()
        }
    }

    #[test]
    fn pipeline_on_a_sphere() {
        let m = uv_sphere(16, 24);
        let a = preprocess_shape(&m, &small_cfg(120, 3)).unwrap();
        assert_eq!(a.sub.n_vertices(), 120);
        assert_eq!(a.full_vertex_count, m.n_vertices());
        assert!(a.normalization.is_some());
        // Sub vertices are normalised full vertices, exactly.
        let (full, _) = normalize_official(&m, OFFICIAL_TOTAL_AREA).unwrap();
        for (k, &s) in a.samples.iter().enumerate() {
            assert_eq!(a.sub.vertices()[k], full.vertices()[s as usize]);
        }
        assert!(total_area(&a.sub) < OFFICIAL_TOTAL_AREA && total_area(&a.sub) > 0.3);
        assert_eq!(a.remeshings.len(), 3);
        for r in &a.remeshings {
            assert!(r.idx.len() >= 20 && r.idx.len() <= 120);
        }
        assert_eq!(a.geodesics.n, 120);
        assert!(a.geodesics.data.iter().all(|d| d.is_finite()));
        assert_eq!(a.params["geodesic"], "fast_marching");
        // Deterministic.
        assert_eq!(a, preprocess_shape(&m, &small_cfg(120, 3)).unwrap());
    }

    #[test]
    fn bad_inputs_are_one_line_errors_or_handled() {
        let cfg = small_cfg(50, 2);
        // Tiny: a single triangle, or only degenerate faces.
        let tri = Mesh::from_arrays(&[[0., 0., 0.], [1., 0., 0.], [0., 1., 0.]], &[[0, 1, 2]]).unwrap();
        let e = preprocess_shape(&tri, &cfg).unwrap_err();
        assert!(matches!(e, PreprocessError::TooSmall { .. }), "{e}");
        let degen =
            Mesh::from_arrays(&[[0., 0., 0.], [1., 0., 0.], [0., 1., 0.], [1., 1., 1.]], &[[0, 1, 1], [2, 2, 3]])
                .unwrap();
        assert!(matches!(preprocess_shape(&degen, &cfg).unwrap_err(), PreprocessError::TooSmall { .. }));
        // Non-manifold: a fin on one edge of a sphere.
        let m = uv_sphere(8, 10);
        let (mut v, mut f) = m.clone().into_parts();
        v.push(Vec3::new(3.0, 3.0, 3.0));
        let [a, b, _] = f[0];
        f.push([a, b, v.len() as u32 - 1]);
        let fin = Mesh::new(v, f).unwrap();
        let e = preprocess_shape(&fin, &cfg).unwrap_err();
        assert!(matches!(e, PreprocessError::Decimate(DecimateError::NonManifoldEdge { .. })), "{e}");
        assert!(!e.to_string().contains('\n'), "{e}");
        // Two components: kept, with infinite cross distances.
        let (v1, f1) = uv_sphere(8, 10).into_parts();
        let n1 = v1.len() as u32;
        let mut v2: Vec<Vec3> = v1.iter().map(|p| p + Vec3::new(5.0, 0.0, 0.0)).collect();
        let mut v = v1;
        v.append(&mut v2);
        let mut f = f1.clone();
        f.extend(f1.iter().map(|t| [t[0] + n1, t[1] + n1, t[2] + n1]));
        let two = Mesh::new(v, f).unwrap();
        let a = preprocess_shape(&two, &small_cfg(100, 1)).unwrap();
        assert!(a.geodesics.data.iter().any(|d| d.is_infinite()));
        assert!(a.geodesics.clamped().data.iter().all(|d| d.is_finite()));
        // Smaller than the target and than r_min: kept whole, identity remeshings.
        let small = uv_sphere(4, 5);
        let a =
            preprocess_shape(&small, &PreprocessConfig { geodesic: GeodesicMethod::Dijkstra, ..Default::default() })
                .unwrap();
        assert_eq!(a.sub.n_vertices(), small.n_vertices());
        assert_eq!(a.remeshings.len(), 64);
        assert!(a.remeshings.iter().all(|r| r.idx.len() == small.n_vertices()));
        // Config errors.
        let bad = PreprocessConfig { target_vertices: 2, ..Default::default() };
        assert!(matches!(preprocess_shape(&small, &bad).unwrap_err(), PreprocessError::InvalidConfig { .. }));
    }
}

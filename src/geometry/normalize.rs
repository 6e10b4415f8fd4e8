//! The official normalisation (spec §1.1): centre by the plain vertex mean, scale to total area 0.44.

use crate::math::Vec3;
use crate::mesh::{Mesh, MeshError};

use super::measures::{bounding_box, centroid, total_area};

/// Least total area, relative to the squared bounding-box diagonal, of a mesh that can be
/// normalised (below it every face is degenerate up to round-off).
pub const MIN_RELATIVE_AREA: f64 = 1e-12;

/// Total area the official preprocessing scales every shape to (≈ geodesic diameter 1 for a human).
pub const OFFICIAL_TOTAL_AREA: f64 = 0.44;

/// What the normalisation did, so it can be undone or recorded.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NormalizeParams {
    /// Subtracted vertex mean.
    pub center: [f64; 3],
    /// Multiplied scale factor.
    pub scale: f64,
}

/// Returns `(v − mean) · √(target / A)` with A the total area of the centred mesh.
/// A mesh without area (no faces, every face degenerate, or an area of at most
/// [`MIN_RELATIVE_AREA`] × diagonal²) or whose area or extent overflows f64 is refused
/// ([`MeshError::NoArea`]): no scale would make it a surface of the target area.
pub fn normalize_official(mesh: &Mesh, target_area: f64) -> Result<(Mesh, NormalizeParams), MeshError> {
    let c = centroid(mesh);
    let centred: Vec<Vec3> = mesh.vertices().iter().map(|v| v - c).collect();
    let m = mesh.with_vertices(centred)?;
    let area = total_area(&m);
    let diagonal = bounding_box(&m).map_or(0.0, |b| b.diagonal());
    // Written so that NaN (from inf − inf) also counts as unusable.
    let usable = area.is_finite() && diagonal.is_finite() && area > MIN_RELATIVE_AREA * diagonal * diagonal;
    if !usable {
        return Err(MeshError::NoArea { area, diagonal });
    }
    let scale = (target_area / area).sqrt();
    let scaled = m.vertices().iter().map(|v| v * scale).collect();
    Ok((m.with_vertices(scaled)?, NormalizeParams { center: [c.x, c.y, c.z], scale }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reaches_target_area_and_zero_mean() {
        let m = Mesh::from_arrays(&[[1., 1., 1.], [4., 1., 1.], [1., 5., 1.]], &[[0, 1, 2]]).unwrap();
        let (n, p) = normalize_official(&m, OFFICIAL_TOTAL_AREA).unwrap();
        assert!((total_area(&n) - 0.44).abs() < 1e-12);
        assert!(centroid(&n).norm() < 1e-12);
        assert!((p.scale - (0.44f64 / 6.0).sqrt()).abs() < 1e-12);
        // Idempotent, as the official code relies on re-normalising sub-meshes.
        let (n2, _) = normalize_official(&n, OFFICIAL_TOTAL_AREA).unwrap();
        for (a, b) in n.vertices().iter().zip(n2.vertices()) {
            assert!((a - b).norm() < 1e-12);
        }
    }

    #[test]
    fn refuses_meshes_without_a_usable_area() {
        let tri = |s: f64| Mesh::from_arrays(&[[0., 0., 0.], [s, 0., 0.], [0., s, 0.]], &[[0, 1, 2]]).unwrap();
        let flat = Mesh::from_arrays(&[[0., 0., 0.], [1., 0., 0.], [2., 0., 0.]], &[[0, 1, 2]]).unwrap();
        let points = Mesh::from_arrays(&[[0., 0., 0.], [1., 0., 0.]], &[]).unwrap();
        for (what, m) in [
            ("collinear", flat),
            ("no faces", points),
            ("area overflows", tri(1e300)),
            ("area underflows", tri(1e-300)),
        ] {
            let e = normalize_official(&m, OFFICIAL_TOTAL_AREA).unwrap_err();
            assert!(matches!(e, MeshError::NoArea { .. }), "{what}: {e}");
            assert!(e.to_string().starts_with("degenerate mesh"), "{what}: {e}");
        }
        assert!(normalize_official(&tri(1e300), 1.0).unwrap_err().to_string().contains("too large"));
        assert!(normalize_official(&tri(1e30), OFFICIAL_TOTAL_AREA).is_ok());
    }
}

//! The official normalisation (spec §1.1): centre by the plain vertex mean, scale to total area 0.44.

use crate::math::Vec3;
use crate::mesh::{Mesh, MeshError};

use super::measures::{centroid, total_area};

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
/// A mesh of zero area is only centred (scale 1).
pub fn normalize_official(mesh: &Mesh, target_area: f64) -> Result<(Mesh, NormalizeParams), MeshError> {
    let c = centroid(mesh);
    let centred: Vec<Vec3> = mesh.vertices().iter().map(|v| v - c).collect();
    let m = mesh.with_vertices(centred)?;
    let area = total_area(&m);
    let scale = if area > 0.0 { (target_area / area).sqrt() } else { 1.0 };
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
}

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

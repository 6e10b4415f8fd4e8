//! Per-mesh statistics of a scan row, from `mesh::Topology` and `geometry` measures.

use serde::{Deserialize, Serialize};

use crate::geometry::measures::{bounding_box, total_area, zero_area_faces};
use crate::mesh::{Mesh, Topology};

/// A face counts as zero-area when its area is at most this × (bounding-box diagonal)²: far below
/// any real triangle, above float round-off of a collapsed one.
pub const ZERO_AREA_REL_EPS: f64 = 1e-12;

/// Connectivity and size facts of one mesh.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeshStats {
    /// Vertex count (including unreferenced ones).
    pub vertices: usize,
    /// Triangle count.
    pub faces: usize,
    /// Face-connected components.
    pub components: usize,
    /// Edges with exactly one face.
    pub boundary_edges: usize,
    /// Edges with more than two faces.
    pub non_manifold_edges: usize,
    /// Vertices used by no face.
    pub unreferenced_vertices: usize,
    /// Faces with a repeated index or (near-)zero area (see [`ZERO_AREA_REL_EPS`]).
    pub degenerate_faces: usize,
    /// Total surface area, in squared file units.
    pub total_area: f64,
    /// Bounding box smallest corner (`None` without vertices).
    pub bbox_min: Option<[f64; 3]>,
    /// Bounding box largest corner.
    pub bbox_max: Option<[f64; 3]>,
    /// Genus when the mesh is closed and connected.
    pub genus: Option<i64>,
}

impl MeshStats {
    /// Statistics of `mesh`.
    pub fn of(mesh: &Mesh) -> Self {
        let topo = Topology::of(mesh);
        let mut degenerate = zero_area_faces(mesh, ZERO_AREA_REL_EPS);
        degenerate.extend_from_slice(&topo.index_degenerate_faces);
        degenerate.sort_unstable();
        degenerate.dedup();
        let bbox = bounding_box(mesh);
        Self {
            vertices: mesh.n_vertices(),
            faces: mesh.n_faces(),
            components: topo.n_components,
            boundary_edges: topo.n_boundary_edges(),
            non_manifold_edges: topo.n_non_manifold_edges(),
            unreferenced_vertices: topo.unreferenced.len(),
            degenerate_faces: degenerate.len(),
            total_area: total_area(mesh),
            bbox_min: bbox.map(|b| [b.min.x, b.min.y, b.min.z]),
            bbox_max: bbox.map(|b| [b.max.x, b.max.y, b.max.z]),
            genus: topo.genus(mesh.n_faces()),
        }
    }
}

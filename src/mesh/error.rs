//! Errors of mesh construction (IO errors live in `io::error`).

/// A mesh that cannot be built from the given arrays.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum MeshError {
    /// A face refers to a vertex that does not exist.
    #[error("face {face} refers to vertex {index}, but the mesh has {n_vertices} vertices")]
    FaceIndexOutOfRange {
        /// 0-based face number.
        face: usize,
        /// The index.
        index: u64,
        /// Number of vertices.
        n_vertices: usize,
    },
    /// A coordinate is NaN or infinite.
    #[error("vertex {vertex} has a non-finite coordinate ({value})")]
    NonFiniteCoordinate {
        /// 0-based vertex number.
        vertex: usize,
        /// The offending value.
        value: f64,
    },
    /// Too many vertices for 32-bit indices.
    #[error("{n_vertices} vertices exceed the 32-bit index range")]
    TooManyVertices {
        /// Number of vertices.
        n_vertices: usize,
    },
    /// The surface has no usable area (no faces, all degenerate) or is too large for f64.
    #[error("degenerate mesh: total area {area:e} (bounding-box diagonal {diagonal:e}){}", no_area_hint(*area, *diagonal))]
    NoArea {
        /// The area.
        area: f64,
        /// The bounding-box diagonal.
        diagonal: f64,
    },
}

fn no_area_hint(area: f64, diagonal: f64) -> &'static str {
    if area.is_finite() && diagonal.is_finite() {
        ": no face with a usable area"
    } else {
        ": coordinates too large, the area overflows"
    }
}

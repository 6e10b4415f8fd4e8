//! Errors of mesh construction (IO errors live in `io::error`).

/// A mesh that cannot be built from the given arrays.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum MeshError {
    /// A face refers to a vertex that does not exist.
    #[error("face {face} refers to vertex {index}, but the mesh has {n_vertices} vertices")]
    FaceIndexOutOfRange { face: usize, index: u64, n_vertices: usize },
    /// A coordinate is NaN or infinite.
    #[error("vertex {vertex} has a non-finite coordinate ({value})")]
    NonFiniteCoordinate { vertex: usize, value: f64 },
    /// Too many vertices for 32-bit indices.
    #[error("{n_vertices} vertices exceed the 32-bit index range")]
    TooManyVertices { n_vertices: usize },
}

//! Triangle meshes: the connectivity+positions type, its topology queries and file IO.
//!
//! This layer knows nothing about the network, the pipeline or files beyond `io`.

pub mod error;
pub mod io;
pub mod topology;
pub mod trimesh;

pub use error::MeshError;
pub use topology::{Neighbors, Topology};
pub use trimesh::{FaceId, Mesh, VertexId};

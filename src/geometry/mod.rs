//! Geometry on meshes: measures (areas, normals, bounding boxes), normalisation and rigid
//! transforms, and the algorithms that produce new data from a mesh (geodesics, decimation).
//!
//! Depends on `mesh` only; never on the network or the pipeline.

pub mod geodesic;
pub mod measures;
pub mod normalize;
pub mod normals;
pub mod transform;

pub use measures::{bounding_box, centroid, face_areas, face_normals, total_area, Aabb};
pub use normalize::{normalize_official, NormalizeParams, OFFICIAL_TOTAL_AREA};
pub use normals::{vertex_normals, vertex_normals_neuromorph, NormalWeighting};
pub use transform::{rotate_about_axis, rotation_about_axis, Axis};

//! Geometry on meshes: measures (areas, volumes, normals, bounding boxes), normalisation and rigid
//! transforms, and the algorithms that produce new data from a mesh (geodesics, the edge-collapse
//! engine and its two uses: quadric decimation and surface remeshing; as-rigid-as-possible
//! deformation and interpolation).
//!
//! Depends on `mesh` only; never on the network or the pipeline.

pub mod arap;
pub mod decimate;
#[doc(hidden)]
pub mod edge_collapse;
#[doc(hidden)]
pub mod edit_mesh;
pub mod farthest;
pub mod geodesic;
pub mod measures;
#[doc(hidden)]
pub mod min_heap;
pub mod normalize;
pub mod normals;
pub mod random_remeshing;
pub mod spectral;
pub mod surface_binding;
pub mod surface_sample;
pub mod transform;

pub use arap::{arap_fit, ArapError, ArapFit, ArapOptions, ArapStats};
pub use decimate::{decimate, DecimateError, DecimateOptions, Decimation};
pub use measures::{bounding_box, centroid, face_areas, face_normals, signed_volume, total_area, Aabb};
pub use normalize::{normalize_official, NormalizeParams, OFFICIAL_TOTAL_AREA};
pub use normals::{vertex_normals, vertex_normals_neuromorph, NormalWeighting};
pub use random_remeshing::{random_remeshings, RemeshError, RemeshOptions, Remeshing, ResolutionDraw};
pub use surface_binding::{bind_to_surface, closest_point_on_triangle, BindError, SurfaceBinding};
pub use surface_sample::{sample_surface, SurfaceSamples};
pub use transform::{rotate_about_axis, rotation_about_axis, Axis};

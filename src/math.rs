//! Scalar and vector types shared by every layer (geometry in f64; the network converts to f32 at its edge).

/// Scalar type of mesh geometry.
pub type Real = f64;
/// A 3-vector of mesh geometry (positions, normals, displacements).
pub type Vec3 = nalgebra::Vector3<Real>;
/// A 3×3 matrix (rotations, per-vertex covariances).
pub type Mat3 = nalgebra::Matrix3<Real>;

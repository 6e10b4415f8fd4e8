//! Rigid rotations about a coordinate axis, in the official augmentation's convention (spec §5).

use crate::math::{Mat3, Vec3};
use crate::mesh::{Mesh, MeshError};

/// A coordinate axis (the "up" axis of a dataset).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    /// x (index 0)
    X,
    /// y (index 1): FAUST, SMAL, SHREC20
    Y,
    /// z (index 2): MANO
    Z,
}

impl Axis {
    /// Index 0, 1 or 2.
    pub fn index(self) -> usize {
        self as usize
    }
}

/// The official rotation matrix for row vectors (`v' = v · R`): the block [[c, −s], [s, c]] on the
/// two remaining axes in increasing order, e.g. for y: R = [[c, 0, −s], [0, 1, 0], [s, 0, c]].
pub fn rotation_about_axis(axis: Axis, angle_rad: f64) -> Mat3 {
    let (s, c) = angle_rad.sin_cos();
    let k = axis.index();
    let (p, q) = match k {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    };
    let mut r = Mat3::zeros();
    r[(k, k)] = 1.0;
    r[(p, p)] = c;
    r[(p, q)] = -s;
    r[(q, p)] = s;
    r[(q, q)] = c;
    r
}

/// Rotates every vertex as a row vector, `v' = v · R` (R from [`rotation_about_axis`]).
pub fn rotate_about_axis(mesh: &Mesh, axis: Axis, angle_rad: f64) -> Result<Mesh, MeshError> {
    let r = rotation_about_axis(axis, angle_rad);
    let rt = r.transpose();
    mesh.with_vertices(mesh.vertices().iter().map(|v| -> Vec3 { rt * v }).collect())
}

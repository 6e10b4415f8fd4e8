//! The kinematic tree of a figure and linear-blend skinning: joint rotations about the joints'
//! rest positions are composed from the root down, and every vertex follows a convex combination
//! of its joints' rigid transforms.

use crate::math::{Mat3, Vec3};

use super::implicit::Body;

/// One joint: rest position (world, metres) and parent (`None` for the root).
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// Name (for messages and debugging).
    pub name: &'static str,
    /// Parent joint index; parents come before children.
    pub parent: Option<usize>,
    /// Rest-pose position, metres.
    pub rest: Vec3,
}

/// A rigid transform `x ↦ m x + t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rigid {
    /// Rotation.
    pub m: Mat3,
    /// Translation, metres.
    pub t: Vec3,
}

impl Rigid {
    /// Identity transform.
    pub fn identity() -> Self {
        Self { m: Mat3::identity(), t: Vec3::zeros() }
    }
    /// Applies the transform to a point.
    pub fn apply(&self, p: &Vec3) -> Vec3 {
        self.m * p + self.t
    }
}

/// Joints ordered parents first.
#[derive(Debug, Clone, PartialEq)]
pub struct Skeleton {
    /// The joints.
    pub joints: Vec<Joint>,
}

impl Skeleton {
    /// World transforms of every joint for local rotations `rot` (one per joint, about the joint's
    /// rest position, expressed in the rest frame of its parent chain).
    pub fn world_transforms(&self, rot: &[Mat3]) -> Vec<Rigid> {
        let mut out: Vec<Rigid> = Vec::with_capacity(self.joints.len());
        for (j, joint) in self.joints.iter().enumerate() {
            let r = rot.get(j).copied().unwrap_or_else(Mat3::identity);
            let local = Rigid { m: r, t: joint.rest - r * joint.rest };
            let g = match joint.parent {
                Some(p) => {
                    let gp = out[p];
                    Rigid { m: gp.m * local.m, t: gp.m * local.t + gp.t }
                }
                None => local,
            };
            out.push(g);
        }
        out
    }

    /// True when `a` and `b` are the same joint or parent and child.
    fn adjacent(&self, a: usize, b: usize) -> bool {
        a == b || self.joints[a].parent == Some(b) || self.joints[b].parent == Some(a)
    }
}

/// Sparse skinning weights of one vertex: `(joint, weight)`, weights summing to 1.
pub type VertexWeights = Vec<(u32, f64)>;

/// Skinning weights from the implicit parts: a softmax over the parts' signed distances with
/// temperature `sigma` (metres), restricted to parts carried by the best part's joint or a joint
/// adjacent to it in the tree (so a thigh never follows the other leg), summed per joint.
pub fn skinning_weights(skeleton: &Skeleton, body: &Body, vertices: &[Vec3], sigma: f64) -> Vec<VertexWeights> {
    vertices
        .iter()
        .map(|p| {
            let d: Vec<f64> = body.parts.iter().map(|part| part.primitive.sdf(p)).collect();
            let best = (0..d.len()).min_by(|&a, &b| d[a].total_cmp(&d[b])).unwrap_or(0);
            let best_joint = body.parts[best].joint;
            let mut per_joint = vec![0.0f64; skeleton.joints.len()];
            for (k, part) in body.parts.iter().enumerate() {
                if skeleton.adjacent(best_joint, part.joint) {
                    per_joint[part.joint] += (-(d[k] - d[best]) / sigma).exp();
                }
            }
            let total: f64 = per_joint.iter().sum();
            let mut w: VertexWeights = per_joint
                .iter()
                .enumerate()
                .filter(|(_, &x)| x / total > 1e-3)
                .map(|(j, &x)| (j as u32, x / total))
                .collect();
            let s: f64 = w.iter().map(|x| x.1).sum();
            w.iter_mut().for_each(|x| x.1 /= s);
            w
        })
        .collect()
}

/// Linear-blend skinning: `v'_i = Σ_j w_ij (M_j v_i + t_j)`.
pub fn skin(vertices: &[Vec3], weights: &[VertexWeights], transforms: &[Rigid]) -> Vec<Vec3> {
    vertices
        .iter()
        .zip(weights)
        .map(|(p, w)| w.iter().map(|&(j, x)| transforms[j as usize].apply(p) * x).sum())
        .collect()
}

/// Rotation from angles (radians) about the world x, then y, then z axes: `Rz · Ry · Rx`.
pub fn euler_xyz(ax: f64, ay: f64, az: f64) -> Mat3 {
    nalgebra::Rotation3::from_euler_angles(ax, ay, az).into_inner()
}

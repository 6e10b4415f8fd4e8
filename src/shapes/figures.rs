//! The two figures: skeleton, solid parts on the bones (rest pose) and plausible joint-angle
//! ranges. y is up; the humanoid faces +z with its left side at +x and stands in a T-pose with
//! legs slightly apart; the quadruped faces +x with its left legs at +z. Metres.

use crate::math::Vec3;

use super::implicit::{Body, Part, Primitive};
use super::skeleton::{Joint, Skeleton};

/// Joint-angle range in degrees about the world x, y and z axes (`[min, max]` each).
pub type AngleRange = [[f64; 2]; 3];

/// A figure: skeleton, rest-pose solid and per-joint angle ranges.
#[derive(Debug, Clone)]
pub struct Figure {
    /// Kinematic tree.
    pub skeleton: Skeleton,
    /// Rest-pose solid.
    pub body: Body,
    /// Angle range of every joint (same order as the joints).
    pub ranges: Vec<AngleRange>,
}

fn v(x: f64, y: f64, z: f64) -> Vec3 {
    Vec3::new(x, y, z)
}

fn capsule(joint: usize, a: Vec3, b: Vec3, ra: f64, rb: f64) -> Part {
    Part { primitive: Primitive::Capsule { a, b, ra, rb }, joint }
}

fn ellipsoid(joint: usize, center: Vec3, radii: Vec3) -> Part {
    Part { primitive: Primitive::Ellipsoid { center, radii }, joint }
}

const FIXED: [f64; 2] = [0.0, 0.0];

/// A stylised adult, 1.81 m tall, arms horizontal.
pub fn humanoid() -> Figure {
    let joint = |name, parent, rest| Joint { name, parent, rest };
    let joints = vec![
        joint("pelvis", None, v(0.0, 0.95, 0.0)),
        joint("spine", Some(0), v(0.0, 1.10, 0.0)),
        joint("neck", Some(1), v(0.0, 1.50, 0.0)),
        joint("left_shoulder", Some(1), v(0.17, 1.42, 0.0)),
        joint("left_elbow", Some(3), v(0.45, 1.42, 0.0)),
        joint("right_shoulder", Some(1), v(-0.17, 1.42, 0.0)),
        joint("right_elbow", Some(5), v(-0.45, 1.42, 0.0)),
        joint("left_hip", Some(0), v(0.10, 0.90, 0.0)),
        joint("left_knee", Some(7), v(0.13, 0.50, 0.0)),
        joint("right_hip", Some(0), v(-0.10, 0.90, 0.0)),
        joint("right_knee", Some(9), v(-0.13, 0.50, 0.0)),
    ];
    let mut parts = vec![
        ellipsoid(0, v(0.0, 0.95, 0.0), v(0.165, 0.12, 0.11)),
        capsule(1, v(0.0, 1.0, 0.0), v(0.0, 1.2, 0.0), 0.125, 0.135),
        ellipsoid(1, v(0.0, 1.30, 0.0), v(0.185, 0.20, 0.115)),
        capsule(2, v(0.0, 1.45, 0.0), v(0.0, 1.60, 0.0), 0.055, 0.05),
        ellipsoid(2, v(0.0, 1.70, 0.01), v(0.085, 0.11, 0.10)),
        ellipsoid(2, v(0.0, 1.685, 0.10), v(0.02, 0.03, 0.025)),
    ];
    for s in [1.0, -1.0] {
        let (sh, el, hip, knee) = if s > 0.0 { (3, 4, 7, 8) } else { (5, 6, 9, 10) };
        parts.push(capsule(sh, v(s * 0.17, 1.42, 0.0), v(s * 0.45, 1.42, 0.0), 0.058, 0.045));
        parts.push(capsule(el, v(s * 0.45, 1.42, 0.0), v(s * 0.70, 1.42, 0.0), 0.045, 0.035));
        parts.push(ellipsoid(el, v(s * 0.78, 1.42, 0.0), v(0.08, 0.032, 0.05)));
        parts.push(capsule(hip, v(s * 0.095, 0.92, 0.0), v(s * 0.13, 0.50, 0.0), 0.085, 0.055));
        parts.push(capsule(knee, v(s * 0.13, 0.50, 0.0), v(s * 0.15, 0.09, 0.0), 0.052, 0.038));
        parts.push(capsule(knee, v(s * 0.15, 0.05, -0.02), v(s * 0.16, 0.04, 0.13), 0.042, 0.035));
    }
    let ranges = vec![
        [FIXED, FIXED, FIXED],
        [[-8.0, 25.0], [-25.0, 25.0], [-10.0, 10.0]],
        [[-15.0, 25.0], [-45.0, 45.0], [-12.0, 12.0]],
        [[-25.0, 25.0], [-30.0, 30.0], [-40.0, 50.0]],
        [FIXED, [-75.0, 0.0], FIXED],
        [[-25.0, 25.0], [-30.0, 30.0], [-50.0, 40.0]],
        [FIXED, [0.0, 75.0], FIXED],
        [[-45.0, 25.0], [-15.0, 15.0], [0.0, 20.0]],
        [[0.0, 70.0], FIXED, FIXED],
        [[-45.0, 25.0], [-15.0, 15.0], [-20.0, 0.0]],
        [[0.0, 70.0], FIXED, FIXED],
    ];
    Figure { skeleton: Skeleton { joints }, body: Body { parts, blend: 0.03 }, ranges }
}

/// A stylised dog, 1.5 m from snout to tail tip, 0.95 m tall at the ears.
pub fn quadruped() -> Figure {
    let joint = |name, parent, rest| Joint { name, parent, rest };
    let joints = vec![
        joint("hips", None, v(-0.20, 0.58, 0.0)),
        joint("chest", Some(0), v(0.05, 0.60, 0.0)),
        joint("neck", Some(1), v(0.33, 0.66, 0.0)),
        joint("head", Some(2), v(0.46, 0.85, 0.0)),
        joint("front_left_shoulder", Some(1), v(0.26, 0.50, 0.10)),
        joint("front_left_knee", Some(4), v(0.27, 0.27, 0.10)),
        joint("front_right_shoulder", Some(1), v(0.26, 0.50, -0.10)),
        joint("front_right_knee", Some(6), v(0.27, 0.27, -0.10)),
        joint("hind_left_hip", Some(0), v(-0.30, 0.50, 0.10)),
        joint("hind_left_knee", Some(8), v(-0.26, 0.27, 0.10)),
        joint("hind_right_hip", Some(0), v(-0.30, 0.50, -0.10)),
        joint("hind_right_knee", Some(10), v(-0.26, 0.27, -0.10)),
        joint("tail", Some(0), v(-0.46, 0.63, 0.0)),
        joint("tail_tip", Some(12), v(-0.66, 0.70, 0.0)),
    ];
    let mut parts = vec![
        ellipsoid(0, v(-0.22, 0.58, 0.0), v(0.24, 0.14, 0.13)),
        ellipsoid(1, v(0.12, 0.60, 0.0), v(0.25, 0.16, 0.14)),
        capsule(2, v(0.28, 0.64, 0.0), v(0.46, 0.84, 0.0), 0.085, 0.06),
        ellipsoid(3, v(0.49, 0.87, 0.0), v(0.095, 0.08, 0.075)),
        capsule(3, v(0.54, 0.85, 0.0), v(0.67, 0.81, 0.0), 0.045, 0.032),
        capsule(12, v(-0.42, 0.62, 0.0), v(-0.66, 0.70, 0.0), 0.042, 0.032),
        capsule(13, v(-0.66, 0.70, 0.0), v(-0.82, 0.80, 0.0), 0.032, 0.022),
    ];
    for s in [1.0, -1.0] {
        parts.push(ellipsoid(3, v(0.45, 0.95, s * 0.05), v(0.035, 0.06, 0.028)));
        let (fs, fk, hh, hk) = if s > 0.0 { (4, 5, 8, 9) } else { (6, 7, 10, 11) };
        let z = s * 0.10;
        parts.push(capsule(fs, v(0.26, 0.56, z), v(0.27, 0.27, z), 0.055, 0.04));
        parts.push(capsule(fk, v(0.27, 0.27, z), v(0.27, 0.05, z), 0.038, 0.032));
        parts.push(ellipsoid(fk, v(0.30, 0.035, z), v(0.055, 0.035, 0.042)));
        parts.push(capsule(hh, v(-0.30, 0.56, z), v(-0.26, 0.27, z), 0.07, 0.045));
        parts.push(capsule(hk, v(-0.26, 0.27, z), v(-0.30, 0.05, z), 0.04, 0.032));
        parts.push(ellipsoid(hk, v(-0.27, 0.035, z), v(0.055, 0.035, 0.042)));
    }
    let ranges = vec![
        [FIXED, FIXED, FIXED],
        [[-8.0, 8.0], [-12.0, 12.0], [-10.0, 10.0]],
        [FIXED, [-35.0, 35.0], [-25.0, 30.0]],
        [FIXED, [-20.0, 20.0], [-25.0, 25.0]],
        [[-12.0, 0.0], FIXED, [-20.0, 25.0]],
        [FIXED, FIXED, [-45.0, 0.0]],
        [[0.0, 12.0], FIXED, [-20.0, 25.0]],
        [FIXED, FIXED, [-45.0, 0.0]],
        [[-12.0, 0.0], FIXED, [-25.0, 20.0]],
        [FIXED, FIXED, [-45.0, 0.0]],
        [[0.0, 12.0], FIXED, [-25.0, 20.0]],
        [FIXED, FIXED, [-45.0, 0.0]],
        [FIXED, [-40.0, 40.0], [-30.0, 35.0]],
        [FIXED, [-30.0, 30.0], [-30.0, 30.0]],
    ];
    Figure { skeleton: Skeleton { joints }, body: Body { parts, blend: 0.03 }, ranges }
}

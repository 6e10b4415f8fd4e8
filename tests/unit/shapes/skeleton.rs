//! Unit tests of `src/shapes/skeleton.rs`.

use neuromorph::math::Vec3;
use neuromorph::shapes::skeleton::*;

#[test]
fn chained_rotations_move_children_rigidly() {
    let sk = Skeleton {
        joints: vec![
            Joint { name: "root", parent: None, rest: Vec3::zeros() },
            Joint { name: "elbow", parent: Some(0), rest: Vec3::new(1.0, 0.0, 0.0) },
        ],
    };
    let quarter = euler_xyz(0.0, 0.0, std::f64::consts::FRAC_PI_2);
    let g = sk.world_transforms(&[quarter, quarter]);
    // Root turns the elbow to (0, 1, 0); the elbow's own turn sends the hand (2, 0, 0) to (-1, 1, 0).
    assert!((g[1].apply(&Vec3::new(1.0, 0.0, 0.0)) - Vec3::new(0.0, 1.0, 0.0)).norm() < 1e-12);
    assert!((g[1].apply(&Vec3::new(2.0, 0.0, 0.0)) - Vec3::new(-1.0, 1.0, 0.0)).norm() < 1e-12);
    let w = vec![vec![(0u32, 0.5), (1u32, 0.5)]];
    let p = skin(&[Vec3::new(2.0, 0.0, 0.0)], &w, &g);
    assert!((p[0] - Vec3::new(-0.5, 1.5, 0.0)).norm() < 1e-12);
}

//! Unit tests of `src/shapes/implicit.rs`.

use neuromorph::math::Vec3;
use neuromorph::shapes::implicit::*;

#[test]
fn primitives_are_signed_distances_on_simple_cases() {
    let s = Primitive::Ellipsoid { center: Vec3::zeros(), radii: Vec3::repeat(2.0) };
    assert!((s.sdf(&Vec3::new(3.0, 0.0, 0.0)) - 1.0).abs() < 1e-12);
    assert!((s.sdf(&Vec3::new(0.0, 1.0, 0.0)) + 1.0).abs() < 1e-12);
    let c = Primitive::Capsule { a: Vec3::zeros(), b: Vec3::new(0.0, 2.0, 0.0), ra: 0.5, rb: 0.5 };
    assert!((c.sdf(&Vec3::new(1.0, 1.0, 0.0)) - 0.5).abs() < 1e-12);
    assert!((c.sdf(&Vec3::new(0.0, 3.0, 0.0)) - 0.5).abs() < 1e-12);
    assert!((c.sdf(&Vec3::new(0.0, 1.0, 0.0)) + 0.5).abs() < 1e-12);
}

#[test]
fn smooth_union_is_below_min_only_near_the_seam_and_projection_lands_on_surface() {
    assert_eq!(smooth_min(0.0, 1.0, 0.5), 0.0);
    assert!(smooth_min(0.2, 0.2, 0.5) < 0.2);
    let body = Body {
        parts: vec![Part {
            primitive: Primitive::Ellipsoid { center: Vec3::zeros(), radii: Vec3::new(1.0, 2.0, 0.5) },
            joint: 0,
        }],
        blend: 0.1,
    };
    let q = body.project(&Vec3::new(0.3, 1.5, 0.7), 1e-5);
    let r = q.component_div(&Vec3::new(1.0, 2.0, 0.5)).norm();
    assert!((r - 1.0).abs() < 1e-8, "{r}");
}

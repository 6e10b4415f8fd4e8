//! Unit tests of `src/augment/pose.rs`.

use candle_core::Device;
use neuromorph::augment::{pose_metrics, AugmentShape};
use neuromorph::math::Vec3;
use neuromorph::shapes::{rest_mesh, FigureKind};

/// The sub-mesh metric is measured on the frame the displacement makes of the sub-mesh: zero (to
/// the formula's guards) for no motion, and the official value of a uniform ×2 scale (15/16 on every triangle) when the
/// displacement doubles the sub-mesh about the origin, whatever the lift does to the full mesh.
#[test]
fn sub_mesh_distortion_is_that_of_the_sub_mesh_frame() {
    let mesh = rest_mesh(FigureKind::Humanoid, 900).unwrap();
    let s = AugmentShape::new("h", &mesh, 300, None, &Device::Cpu).unwrap();
    let n = s.prepared.sub.n_vertices();
    let still = vec![Vec3::zeros(); n];
    let pose = s.lift(&still).unwrap();
    let m = pose_metrics(&s, &s, &pose, &still, 0.5);
    // The official formula's guards (+1e-6 on the determinant) leave ~3e-6 on an identity.
    assert!(m.conformal_distortion_sub.unwrap().abs() < 1e-5, "{m:?}");
    assert!(m.conformal_distortion.abs() < 1e-5, "{m:?}");
    assert!(m.chamfer_to_target.is_none() && m.chamfer_x1_to_y.is_none(), "Chamfer at t = 1 only");

    let doubled: Vec<Vec3> = s.prepared.sub.vertices().to_vec();
    let pose = s.lift(&doubled).unwrap();
    let m = pose_metrics(&s, &s, &pose, &doubled, 1.0);
    let sub = m.conformal_distortion_sub.unwrap();
    assert!((sub - 0.9375).abs() < 1e-6, "sub-mesh ×2: {sub}");
    assert!(m.chamfer_to_target.is_some());
    // One-sided X(1) → Y against a brute-force nearest vertex of the target (itself, undoubled).
    let v = s.normalize(pose.vertices());
    let target = s.prepared.full.vertices();
    let brute = v.iter().map(|p| target.iter().map(|q| (p - q).norm()).fold(f64::INFINITY, f64::min)).sum::<f64>()
        / v.len() as f64;
    let one = m.chamfer_x1_to_y.unwrap();
    assert!(brute > 0.0 && (one - brute).abs() < 1e-9 * brute.max(1.0), "one-sided {one} vs brute force {brute}");
    // The full pose is near ×2 too (its vertices ride on the doubled sub-mesh), not exactly.
    assert!((m.conformal_distortion - 0.9375).abs() < 0.3, "{m:?}");
}

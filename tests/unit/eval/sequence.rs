//! Unit tests of `src/eval/sequence.rs`.

use neuromorph::eval::sequence::*;
use neuromorph::math::Vec3;
use neuromorph::mesh::Mesh;

#[test]
fn rigid_frames_have_zero_distortion() {
    let m = Mesh::from_arrays(
        &[[0., 0., 0.], [1., 0., 0.], [0., 1., 0.], [0., 0., 1.]],
        &[[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    )
    .unwrap();
    let frames: Vec<Vec<Vec3>> =
        (0..4).map(|k| m.vertices().iter().map(|v| v + Vec3::new(k as f64, 0.0, 0.0)).collect()).collect();
    let s = InterpolationSequence { name: "t".into(), reference: m.clone(), frames, target: Some(m) };
    let r = evaluate_sequence(&s).unwrap();
    assert!(r.conformal_distortion.iter().all(|&d| d < 1e-4));
    assert!(r.volume_change.iter().all(|d| d.unwrap().abs() < 1e-12));
    assert_eq!(r.chamfer_to_target[0], 0.0);
    assert!(r.chamfer_to_target.windows(2).all(|w| w[1] > w[0]));
    assert_eq!(r.strip.iter().map(|s| s.0).collect::<Vec<_>>(), vec![0, 1, 2, 3]);
    assert!(evaluate_sequence(&InterpolationSequence { frames: vec![], ..s }).is_err());
}

//! Unit tests of `src/eval/interpolation.rs`.

use neuromorph::eval::error::EvalError;
use neuromorph::eval::interpolation::*;
use neuromorph::math::Vec3;
use neuromorph::mesh::Mesh;

fn tetra() -> Mesh {
    Mesh::from_arrays(
        &[[0.0, 0.0, 0.0], [0.3, 0.01, 0.0], [0.05, 0.25, 0.02], [0.02, 0.03, 0.28]],
        &[[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    )
    .unwrap()
}

#[test]
fn collapsed_triangle_clamps_and_mips_is_infinite() {
    let m = tetra();
    let mut flat = m.vertices().to_vec();
    flat[3] = flat[0];
    let d = conformal_distortion_per_triangle(&m, &flat).unwrap();
    assert!(d.iter().all(|v| (0.0..=10.0).contains(v)));
    let mips = mips_energy_per_triangle(&m, &flat).unwrap();
    assert!(mips[1].is_infinite());
}

#[test]
fn size_mismatch_is_an_error() {
    let m = tetra();
    assert!(matches!(
        conformal_distortion(&m, &m.vertices()[..3]),
        Err(EvalError::VertexCountMismatch { expected: 4, got: 3, .. })
    ));
    assert!(matches!(chamfer_one_sided(&[], m.vertices()), Err(EvalError::EmptyPointSet { .. })));
    let idx = vec![vec![0, 9]];
    let frames = [m.vertices().to_vec()];
    assert!(matches!(
        conformal_distortion_sequence(&m, &frames, &TriangleSampling::Indices(&idx)),
        Err(EvalError::SampleIndexOutOfRange { frame: 0, index: 9, n_faces: 4 })
    ));
}

#[test]
fn volume_of_unit_cube_corner_tetra() {
    let m = Mesh::from_arrays(
        &[[0., 0., 0.], [1., 0., 0.], [0., 1., 0.], [0., 0., 1.]],
        &[[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    )
    .unwrap();
    assert!((signed_volume(m.vertices(), m.faces()) - 1.0 / 6.0).abs() < 1e-15);
    let doubled: Vec<Vec3> = m.vertices().iter().map(|v| v * 2f64.cbrt()).collect();
    // V = 2 V₀: 2 + 1/2 − 2.
    assert!((volume_change(&m, &doubled).unwrap() - 0.5).abs() < 1e-12);
}

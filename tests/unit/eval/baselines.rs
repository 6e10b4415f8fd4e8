//! Unit tests of `src/eval/baselines.rs`.

use neuromorph::eval::baselines::*;
use neuromorph::eval::correspondence::PointMap;
use neuromorph::eval::error::EvalError;
use neuromorph::math::Vec3;
use neuromorph::mesh::Mesh;

fn tri(shift: f64, scale: f64) -> Mesh {
    let v = [[0., 0., 0.], [1., 0., 0.], [0., 1., 0.], [1., 1., 0.2]];
    Mesh::new(
        v.iter().map(|p| Vec3::new(p[0] * scale + shift, p[1] * scale, p[2] * scale)).collect(),
        vec![[0, 1, 2], [1, 3, 2]],
    )
    .unwrap()
}

#[test]
fn baselines() {
    // Translated and scaled copy: the normalisation undoes both, so NN is the identity.
    let (a, b) = (tri(0.0, 1.0), tri(5.0, 3.0));
    let ctx = PairContext { source: "a", target: "b", source_mesh: &a, target_mesh: &b };
    assert_eq!(NearestNeighbourMap.map(&ctx).unwrap(), PointMap::identity(4));
    assert_eq!(IdentityMap.map(&ctx).unwrap(), PointMap::identity(4));
    let r1 = RandomMap { seed: 3 }.map(&ctx).unwrap();
    assert_eq!(r1, RandomMap { seed: 3 }.map(&ctx).unwrap());
    assert_ne!(pair_seed(3, "a", "b"), pair_seed(3, "b", "a"));
    let small = Mesh::from_arrays(&[[0., 0., 0.], [1., 0., 0.], [0., 1., 0.]], &[[0, 1, 2]]).unwrap();
    let ctx2 = PairContext { source: "a", target: "s", source_mesh: &a, target_mesh: &small };
    assert!(matches!(IdentityMap.map(&ctx2), Err(EvalError::TopologyMismatch { n_source: 4, n_target: 3, .. })));
    assert!(RandomMap { seed: 1 }.map(&ctx2).unwrap().as_slice().iter().all(|&t| t < 3));
    let mem = InMemoryMaps::default();
    assert!(mem.map(&ctx).is_err());
}

//! Unit tests of `src/mesh/topology.rs`.

use neuromorph::mesh::topology::*;
use neuromorph::mesh::Mesh;

fn tetrahedron() -> Mesh {
    Mesh::from_arrays(
        &[[0., 0., 0.], [1., 0., 0.], [0., 1., 0.], [0., 0., 1.]],
        &[[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    )
    .unwrap()
}

#[test]
fn tetrahedron_is_closed_genus_zero() {
    let m = tetrahedron();
    let t = Topology::of(&m);
    assert_eq!(t.edges.len(), 6);
    assert!(t.is_closed());
    assert_eq!(t.genus(m.n_faces()), Some(0));
    assert_eq!(t.n_components, 1);
    assert_eq!(t.neighbors.of(0), &[1, 2, 3]);
    assert_eq!(t.neighbors.directed_edges().count(), 12);
}

#[test]
fn boundary_nonmanifold_unreferenced_degenerate() {
    // Three triangles sharing edge (0,1) (non-manifold), a stray vertex 5, a degenerate face.
    let m = Mesh::from_arrays(
        &[[0., 0., 0.], [1., 0., 0.], [0., 1., 0.], [0., -1., 0.], [0., 0., 1.], [9., 9., 9.]],
        &[[0, 1, 2], [1, 0, 3], [0, 1, 4], [2, 2, 4]],
    )
    .unwrap();
    let t = Topology::of(&m);
    assert_eq!(t.n_non_manifold_edges(), 1);
    assert_eq!(t.unreferenced, vec![5]);
    assert_eq!(t.index_degenerate_faces, vec![3]);
    assert_eq!(t.n_components, 1);
    assert!(!t.is_closed());
}

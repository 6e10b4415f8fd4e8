//! Unit tests of `src/pipeline/scan/stats.rs`.

use neuromorph::mesh::Mesh;
use neuromorph::pipeline::scan::stats::*;

#[test]
fn tetrahedron_and_broken_mesh() {
    let tet = Mesh::from_arrays(
        &[[0., 0., 0.], [1., 0., 0.], [0., 1., 0.], [0., 0., 1.]],
        &[[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    )
    .unwrap();
    let s = MeshStats::of(&tet);
    assert_eq!((s.vertices, s.faces, s.components, s.boundary_edges), (4, 4, 1, 0));
    assert_eq!(s.genus, Some(0));
    assert!((s.total_area - (1.5 + 0.5 * 3f64.sqrt())).abs() < 1e-12);
    assert_eq!(s.bbox_max, Some([1., 1., 1.]));

    // Open: one triangle, a collinear (zero-area) one, a repeated-index one, a stray vertex.
    let m = Mesh::from_arrays(
        &[[0., 0., 0.], [1., 0., 0.], [0., 1., 0.], [2., 0., 0.], [5., 5., 5.]],
        &[[0, 1, 2], [0, 1, 3], [2, 2, 1]],
    )
    .unwrap();
    let s = MeshStats::of(&m);
    assert_eq!(s.degenerate_faces, 2);
    assert_eq!(s.unreferenced_vertices, 1);
    assert_eq!(s.genus, None);
    assert!(s.boundary_edges > 0);
}

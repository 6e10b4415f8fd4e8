//! Unit tests of `src/model/graph.rs`.

use neuromorph::model::graph::*;

#[test]
fn tetrahedron_has_twelve_directed_edges_and_no_duplicates() {
    let faces = [[0, 1, 2], [0, 3, 1], [1, 3, 2], [2, 3, 0]];
    let g = MeshGraph::from_faces(4, &faces).unwrap();
    assert_eq!(g.n_edges(), 12);
    for i in 0..4 {
        let s = &g.neighbors[g.offsets[i] as usize..g.offsets[i + 1] as usize];
        assert_eq!(s.len(), 3);
        assert!(!s.contains(&(i as u32)));
    }
}

#[test]
fn isolated_vertex_and_replication() {
    let g = MeshGraph::from_faces(4, &[[0, 1, 2]]).unwrap();
    assert_eq!(g.offsets[3], g.offsets[4]);
    let r = g.replicate(2);
    assert_eq!(r.n, 8);
    assert_eq!(r.n_edges(), 12);
    let e: Vec<_> = r.directed_edges().filter(|&(_, i)| i >= 4).collect();
    assert!(e.iter().all(|&(j, i)| j >= 4 && i >= 4));
    assert_eq!(MeshGraph::union(&[&g, &g]), r);
    let c = Csr::new(&r);
    assert_eq!(c.src_edges.len(), 12);
    for v in 0..8 {
        for k in c.src_offsets[v]..c.src_offsets[v + 1] {
            assert_eq!(c.src[c.src_edges[k as usize] as usize] as usize, v);
        }
    }
}

#[test]
fn out_of_range_face_is_an_error() {
    assert!(MeshGraph::from_faces(2, &[[0, 1, 2]]).is_err());
}

/// A small graph for kernel tests: 5 vertices, vertex 4 isolated (no edges either way), vertex 3
/// without incoming edges.
pub fn kernel_test_graph() -> std::sync::Arc<Csr> {
    let edges = [(1, 0), (2, 0), (3, 0), (0, 1), (2, 1), (0, 2), (1, 2)];
    std::sync::Arc::new(Csr::new(&MeshGraph::from_directed_edges(5, &edges).unwrap()))
}

/// A ring of `n` vertices for tiled-kernel tests, each receiving edges from its 1..=3 successors
/// (the degree varies), so that tiles of destinations split it at several places; vertex 5 has no
/// incoming edges.
pub fn ring_test_graph(n: usize) -> std::sync::Arc<Csr> {
    let mut edges = Vec::new();
    for i in 0..n as u32 {
        if i == 5 {
            continue;
        }
        for k in 1..=(1 + i % 3) {
            edges.push(((i + k) % n as u32, i));
        }
    }
    std::sync::Arc::new(Csr::new(&MeshGraph::from_directed_edges(n, &edges).unwrap()))
}

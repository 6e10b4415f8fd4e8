//! Connectivity derived from the face list: unique edges with their face counts, vertex 1-rings
//! (CSR), boundary and non-manifold edges, connected components, unreferenced vertices and
//! index-degenerate faces. Positions are never read here (geometry lives in `crate::geometry`).

use crate::mesh::{Mesh, VertexId};

/// One undirected edge `(a, b)` with `a < b` and the number of faces that use it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Edge {
    /// Smaller endpoint.
    pub a: VertexId,
    /// Larger endpoint.
    pub b: VertexId,
    /// Faces containing the edge: 1 = boundary, 2 = manifold interior, > 2 = non-manifold.
    pub faces: u32,
}

/// Vertex 1-rings in compressed sparse rows: the neighbours of `i` are
/// `indices[offsets[i]..offsets[i + 1]]`, sorted, without duplicates and without `i` itself.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Neighbors {
    /// `n_vertices + 1` row starts.
    pub offsets: Vec<u32>,
    /// Concatenated neighbour lists.
    pub indices: Vec<VertexId>,
}

impl Neighbors {
    /// Neighbours of vertex `i`.
    pub fn of(&self, i: usize) -> &[VertexId] {
        &self.indices[self.offsets[i] as usize..self.offsets[i + 1] as usize]
    }
    /// Number of vertices (rows).
    pub fn n_vertices(&self) -> usize {
        self.offsets.len() - 1
    }
    /// Largest vertex degree.
    pub fn max_degree(&self) -> usize {
        self.offsets.windows(2).map(|w| (w[1] - w[0]) as usize).max().unwrap_or(0)
    }
    /// Directed edges `(source j, target i)` for every neighbour pair, each once: `2 × n_edges`
    /// messages (the deduplicated form of the official `edge_index`).
    pub fn directed_edges(&self) -> impl Iterator<Item = (VertexId, VertexId)> + '_ {
        (0..self.n_vertices()).flat_map(move |i| self.of(i).iter().map(move |&j| (j, i as VertexId)))
    }
}

/// All connectivity facts of a mesh, computed in one pass over the faces.
#[derive(Debug, Clone, PartialEq)]
pub struct Topology {
    /// Unique undirected edges, sorted by `(a, b)`.
    pub edges: Vec<Edge>,
    /// Vertex 1-rings.
    pub neighbors: Neighbors,
    /// Connected component of every vertex (face-connected; an unreferenced vertex gets its own).
    pub component_of: Vec<u32>,
    /// Number of face-connected components (unreferenced vertices not counted).
    pub n_components: usize,
    /// Vertices used by no face.
    pub unreferenced: Vec<VertexId>,
    /// Faces with a repeated vertex index.
    pub index_degenerate_faces: Vec<usize>,
}

impl Topology {
    /// Computes the topology of `mesh`.
    pub fn of(mesh: &Mesh) -> Self {
        let n = mesh.n_vertices();
        let faces = mesh.faces();
        let mut index_degenerate_faces = Vec::new();
        let mut half: Vec<(VertexId, VertexId)> = Vec::with_capacity(faces.len() * 3);
        for (f, t) in faces.iter().enumerate() {
            if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
                index_degenerate_faces.push(f);
                // (a, a, b) has one edge; count this face on it once, not twice.
                if t[0] != t[1] || t[1] != t[2] {
                    let (p, q) = if t[0] != t[1] { (t[0], t[1]) } else { (t[1], t[2]) };
                    half.push((p.min(q), p.max(q)));
                }
                continue;
            }
            for (p, q) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                half.push((p.min(q), p.max(q)));
            }
        }
        half.sort_unstable();
        let mut edges: Vec<Edge> = Vec::with_capacity(half.len() / 2 + 1);
        for (a, b) in half {
            match edges.last_mut() {
                Some(e) if e.a == a && e.b == b => e.faces += 1,
                _ => edges.push(Edge { a, b, faces: 1 }),
            }
        }

        // CSR 1-rings from the unique edges; rows are sorted afterwards so neighbour order is canonical.
        let mut degree = vec![0u32; n];
        for e in &edges {
            degree[e.a as usize] += 1;
            degree[e.b as usize] += 1;
        }
        let mut offsets = Vec::with_capacity(n + 1);
        offsets.push(0u32);
        for d in &degree {
            offsets.push(offsets.last().copied().unwrap_or(0) + d);
        }
        let mut fill = offsets[..n].to_vec();
        let mut indices = vec![0 as VertexId; *offsets.last().unwrap_or(&0) as usize];
        for e in &edges {
            indices[fill[e.a as usize] as usize] = e.b;
            fill[e.a as usize] += 1;
            indices[fill[e.b as usize] as usize] = e.a;
            fill[e.b as usize] += 1;
        }
        for i in 0..n {
            indices[offsets[i] as usize..offsets[i + 1] as usize].sort_unstable();
        }
        let neighbors = Neighbors { offsets, indices };

        let mut referenced = vec![false; n];
        let mut uf = UnionFind::new(n);
        for t in faces {
            for &k in t {
                referenced[k as usize] = true;
            }
            uf.union(t[0] as usize, t[1] as usize);
            uf.union(t[1] as usize, t[2] as usize);
        }
        let unreferenced: Vec<VertexId> = (0..n).filter(|&i| !referenced[i]).map(|i| i as VertexId).collect();
        let mut label = vec![u32::MAX; n];
        let mut component_of = vec![0u32; n];
        let mut next = 0u32;
        let mut n_components = 0;
        for i in 0..n {
            let r = uf.find(i);
            if label[r] == u32::MAX {
                label[r] = next;
                next += 1;
                if referenced[i] {
                    n_components += 1;
                }
            }
            component_of[i] = label[r];
        }
        Self { edges, neighbors, component_of, n_components, unreferenced, index_degenerate_faces }
    }

    /// Edges used by exactly one face.
    pub fn n_boundary_edges(&self) -> usize {
        self.edges.iter().filter(|e| e.faces == 1).count()
    }
    /// Edges used by more than two faces.
    pub fn n_non_manifold_edges(&self) -> usize {
        self.edges.iter().filter(|e| e.faces > 2).count()
    }
    /// True when every edge has one or two faces (boundary allowed).
    pub fn is_edge_manifold(&self) -> bool {
        self.n_non_manifold_edges() == 0
    }
    /// True when every edge has exactly two faces.
    pub fn is_closed(&self) -> bool {
        self.edges.iter().all(|e| e.faces == 2)
    }
    /// Euler characteristic V − E + F over referenced vertices.
    pub fn euler_characteristic(&self, n_faces: usize) -> i64 {
        (self.component_of.len() - self.unreferenced.len()) as i64 - self.edges.len() as i64 + n_faces as i64
    }
    /// Genus of a closed, connected, manifold mesh (`None` otherwise).
    pub fn genus(&self, n_faces: usize) -> Option<i64> {
        (self.n_components == 1 && self.is_closed()).then(|| (2 - self.euler_characteristic(n_faces)) / 2)
    }
}

/// Disjoint sets with path halving and union by size.
struct UnionFind {
    parent: Vec<usize>,
    size: Vec<u32>,
}

impl UnionFind {
    fn new(n: usize) -> Self {
        Self { parent: (0..n).collect(), size: vec![1; n] }
    }
    fn find(&mut self, mut i: usize) -> usize {
        while self.parent[i] != i {
            self.parent[i] = self.parent[self.parent[i]];
            i = self.parent[i];
        }
        i
    }
    fn union(&mut self, a: usize, b: usize) {
        let (mut ra, mut rb) = (self.find(a), self.find(b));
        if ra == rb {
            return;
        }
        if self.size[ra] < self.size[rb] {
            std::mem::swap(&mut ra, &mut rb);
        }
        self.parent[rb] = ra;
        self.size[ra] += self.size[rb];
    }
}

//! The triangle mesh: vertex positions plus triangles as vertex-index triples.
//!
//! Validation happens once in [`Mesh::new`]: every face index is in range and every coordinate is
//! finite. Degenerate faces (a repeated index, zero area) and unreferenced vertices are allowed,
//! because real data has them and the scan stage must report them rather than refuse the file.

use crate::math::Vec3;
use crate::mesh::MeshError;

/// Index of a vertex.
pub type VertexId = u32;
/// Index of a face.
pub type FaceId = u32;

/// A triangle mesh (positions in f64, faces as counter-clockwise vertex triples); the default
/// is the empty mesh.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Mesh {
    vertices: Vec<Vec3>,
    faces: Vec<[VertexId; 3]>,
}

impl Mesh {
    /// Builds a mesh, checking face indices and coordinates.
    pub fn new(vertices: Vec<Vec3>, faces: Vec<[VertexId; 3]>) -> Result<Self, MeshError> {
        let n = vertices.len();
        if n > u32::MAX as usize {
            return Err(MeshError::TooManyVertices { n_vertices: n });
        }
        for (i, v) in vertices.iter().enumerate() {
            if let Some(&value) = v.iter().find(|c| !c.is_finite()) {
                return Err(MeshError::NonFiniteCoordinate { vertex: i, value });
            }
        }
        for (f, tri) in faces.iter().enumerate() {
            if let Some(&index) = tri.iter().find(|&&k| k as usize >= n) {
                return Err(MeshError::FaceIndexOutOfRange { face: f, index: index as u64, n_vertices: n });
            }
        }
        Ok(Self { vertices, faces })
    }

    /// Builds a mesh from flat f32/f64-convertible arrays (convenience for tests and tensors).
    pub fn from_arrays(vertices: &[[f64; 3]], faces: &[[VertexId; 3]]) -> Result<Self, MeshError> {
        Self::new(vertices.iter().map(|v| Vec3::new(v[0], v[1], v[2])).collect(), faces.to_vec())
    }

    /// Vertex positions, `(n_vertices)`.
    pub fn vertices(&self) -> &[Vec3] {
        &self.vertices
    }
    /// Faces, `(n_faces)` triples of vertex indices.
    pub fn faces(&self) -> &[[VertexId; 3]] {
        &self.faces
    }
    /// Number of vertices.
    pub fn n_vertices(&self) -> usize {
        self.vertices.len()
    }
    /// Number of faces.
    pub fn n_faces(&self) -> usize {
        self.faces.len()
    }
    /// The three corner positions of face `f`.
    pub fn triangle(&self, f: usize) -> [Vec3; 3] {
        let [a, b, c] = self.faces[f];
        [self.vertices[a as usize], self.vertices[b as usize], self.vertices[c as usize]]
    }

    /// Replaces the positions keeping the connectivity (same vertex count; used by transforms and
    /// interpolation frames).
    pub fn with_vertices(&self, vertices: Vec<Vec3>) -> Result<Self, MeshError> {
        debug_assert_eq!(vertices.len(), self.vertices.len());
        Self::new(vertices, self.faces.clone())
    }

    /// Positions as f32 rows (the network's precision).
    pub fn vertices_f32(&self) -> Vec<[f32; 3]> {
        self.vertices.iter().map(|v| [v.x as f32, v.y as f32, v.z as f32]).collect()
    }

    /// Consumes the mesh into its parts.
    pub fn into_parts(self) -> (Vec<Vec3>, Vec<[VertexId; 3]>) {
        (self.vertices, self.faces)
    }

    /// The sub-mesh induced by the listed vertices (`keep[k]` = old index of new vertex k): faces
    /// whose three corners are all kept, renumbered. Used to lift and restrict vertex maps.
    pub fn restrict(&self, keep: &[VertexId]) -> Result<Self, MeshError> {
        let mut new_index = vec![u32::MAX; self.vertices.len()];
        for (k, &old) in keep.iter().enumerate() {
            new_index[old as usize] = k as u32;
        }
        let faces = self
            .faces
            .iter()
            .filter_map(|t| {
                let m = [new_index[t[0] as usize], new_index[t[1] as usize], new_index[t[2] as usize]];
                m.iter().all(|&k| k != u32::MAX).then_some(m)
            })
            .collect();
        Self::new(keep.iter().map(|&i| self.vertices[i as usize]).collect(), faces)
    }
}

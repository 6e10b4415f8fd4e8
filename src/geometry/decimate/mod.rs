//! Decimation to an exact vertex count by quadric-error edge collapse (Garland & Heckbert 1997)
//! with vertex-subset placement: every collapse moves an edge onto one of its endpoints, so each
//! output vertex *is* an input vertex and the vertex map (`samples`) is exact — what the official
//! preprocessing approximates with `reducepatch` plus nearest-vertex snapping (spec §1.2).
//!
//! Guarantees: the output has exactly `target_vertices` vertices (or [`DecimateError::Unreachable`]),
//! stays edge- and vertex-manifold, keeps the genus, the boundary loops and the number of
//! components (link condition before every collapse; components stop at a tetrahedron, open ones
//! at a triangle), flips no face (each surviving face turns by at most `max_face_rotation_deg`
//! per collapse, is never degenerate and faces the same side as the input normals at its corners),
//! and is a pure function of the input and the options (seed included).
//!
//! Costs: vertex quadrics are area-weighted sums of face-plane quadrics plus, for each boundary
//! edge, a plane through the edge perpendicular to its face weighted by `boundary_weight · |e|²`.
//! Collapse `u → v` costs `(Q_u + Q_v)(p_v)`. With `randomize = s > 0` each edge's cost is
//! multiplied by `exp(s · z)`, `z` uniform with unit variance and fixed by `(seed, edge)`, which
//! yields a different — still quadric-guided — collapse order per seed.

#[doc(hidden)]
pub mod quadric;
#[doc(hidden)]
pub mod rule;

use rand::RngCore;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::math::Vec3;
use crate::mesh::{Mesh, MeshError, Topology};

use super::edge_collapse::{collapse_to, WhenDry};
use super::edit_mesh::EditMesh;
use super::measures::{surface_area, triangle_cross};
use super::normals::{vertex_normals, NormalWeighting};
pub use quadric::Quadric;
use rule::{Params, QuadricRule};

/// Options of [`decimate`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DecimateOptions {
    /// Number of vertices of the output (counted over vertices used by faces).
    pub target_vertices: usize,
    /// Seed of the cost noise (ignored when `randomize == 0`).
    pub seed: u64,
    /// Strength `s ≥ 0` of the multiplicative cost noise `exp(s · z)`; 0 = pure greedy.
    pub randomize: f64,
    /// Weight of the boundary-preserving constraint planes, relative to face planes (≥ 0).
    pub boundary_weight: f64,
    /// Largest rotation of a surviving face's normal in one collapse, degrees in (0, 180].
    pub max_face_rotation_deg: f64,
}

impl Default for DecimateOptions {
    fn default() -> Self {
        Self { target_vertices: 2000, seed: 0, randomize: 0.0, boundary_weight: 10.0, max_face_rotation_deg: 90.0 }
    }
}

/// A decimated mesh with its vertex map.
#[derive(Debug, Clone, PartialEq)]
pub struct Decimation {
    /// The decimated mesh; `mesh.vertices()[k] == input.vertices()[samples[k]]` bit for bit.
    pub mesh: Mesh,
    /// `(n_out)` input index of each output vertex, ascending.
    pub samples: Vec<u32>,
}

/// Why a mesh cannot be decimated as asked.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum DecimateError {
    /// The mesh has no faces.
    #[error("cannot decimate a mesh without faces ({n_vertices} vertices)")]
    Empty {
        /// Number of vertices.
        n_vertices: usize,
    },
    /// A face repeats a vertex.
    #[error("face {face} repeats a vertex ({corners:?}); remove degenerate faces first")]
    DegenerateFace {
        /// 0-based face number.
        face: usize,
        /// The face's corner indices.
        corners: [u32; 3],
    },
    /// An edge has more than two faces.
    #[error("edge ({a}, {b}) has {faces} faces; decimation needs an edge-manifold mesh")]
    NonManifoldEdge {
        /// One end of the edge.
        a: u32,
        /// The other end.
        b: u32,
        /// Number of faces.
        faces: u32,
    },
    /// The faces around a vertex form more than one fan (a "bowtie").
    #[error("vertex {vertex} joins {fans} separate face fans; decimation needs a vertex-manifold mesh")]
    NonManifoldVertex {
        /// 0-based vertex number.
        vertex: u32,
        /// Number of fans.
        fans: usize,
    },
    /// An option is out of range.
    #[error("decimation option {name} = {value} is out of range ({expected})")]
    InvalidOption {
        /// The name.
        name: &'static str,
        /// The offending value.
        value: f64,
        /// What was expected.
        expected: &'static str,
    },
    /// Every remaining collapse would break topology or flip a face before the target was met.
    #[error("cannot reach {target} vertices: every further collapse is illegal at {reached} vertices")]
    Unreachable {
        /// The target count.
        target: usize,
        /// The count reached.
        reached: usize,
    },
    /// Building the output mesh failed (an internal invariant; reported rather than panicking).
    #[error(transparent)]
    Mesh(#[from] MeshError),
}

/// Decimates `mesh` to exactly `opts.target_vertices` referenced vertices.
///
/// Vertices used by no face are dropped first (they are not part of the surface) and the count
/// applies to the referenced ones. A target at or above the referenced count returns the mesh
/// unchanged with identity samples (after dropping unreferenced vertices, if any).
pub fn decimate(mesh: &Mesh, opts: &DecimateOptions) -> Result<Decimation, DecimateError> {
    check_options(opts)?;
    let topo = check_input(mesh)?;
    let n = mesh.n_vertices();
    let n_referenced = n - topo.unreferenced.len();
    if opts.target_vertices >= n_referenced {
        if topo.unreferenced.is_empty() {
            return Ok(Decimation { mesh: mesh.clone(), samples: (0..n as u32).collect() });
        }
        let mut referenced = vec![true; n];
        topo.unreferenced.iter().for_each(|&i| referenced[i as usize] = false);
        let samples: Vec<u32> = (0..n as u32).filter(|&i| referenced[i as usize]).collect();
        return Ok(Decimation { mesh: mesh.restrict(&samples)?, samples });
    }

    let mut alive = vec![true; n];
    topo.unreferenced.iter().for_each(|&i| alive[i as usize] = false);
    // Quadrics in coordinates centred on the referenced vertices, for precision far from the origin.
    let centre =
        mesh.vertices().iter().zip(&alive).filter(|(_, &a)| a).map(|(p, _)| *p).sum::<Vec3>() / n_referenced as f64;
    let pos: Vec<Vec3> = mesh.vertices().iter().map(|p| p - centre).collect();
    let quadric = vertex_quadrics(&pos, mesh.faces(), &topo, opts.boundary_weight);

    let n_labels = topo.component_of.iter().map(|&c| c as usize + 1).max().unwrap_or(0);
    let mut closed = vec![true; n_labels];
    for e in topo.edges.iter().filter(|e| e.faces == 1) {
        closed[topo.component_of[e.a as usize] as usize] = false;
    }
    let total_area = surface_area(&pos, mesh.faces());
    let mean_area = total_area / mesh.n_faces() as f64;
    let params = Params {
        min_rotation_cos: opts.max_face_rotation_deg.to_radians().cos(),
        randomize: opts.randomize,
        salt: ChaCha8Rng::seed_from_u64(opts.seed).next_u64(),
        cost_floor: 1e-6 * mean_area * mean_area,
    };
    let ref_normal = vertex_normals(mesh, NormalWeighting::Area);
    // Vertices no face uses start dead, as in `alive`.
    let mut edit = EditMesh::new(pos, mesh.faces().to_vec());
    let mut rule = QuadricRule::new(&edit, ref_normal, quadric, topo.component_of.clone(), &closed, params);
    collapse_to(&mut edit, &mut rule, opts.target_vertices, WhenDry::Refill)
        .map_err(|e| DecimateError::Unreachable { target: opts.target_vertices, reached: e.reached })?;
    let (samples, faces) = (edit.live_vertices(), edit.live_faces());
    let mut new_index = vec![u32::MAX; n];
    for (k, &s) in samples.iter().enumerate() {
        new_index[s as usize] = k as u32;
    }
    let faces = faces.iter().map(|t| t.map(|k| new_index[k as usize])).collect();
    let vertices = samples.iter().map(|&s| mesh.vertices()[s as usize]).collect();
    Ok(Decimation { mesh: Mesh::new(vertices, faces)?, samples })
}

fn check_options(opts: &DecimateOptions) -> Result<(), DecimateError> {
    if !(opts.randomize.is_finite() && opts.randomize >= 0.0) {
        return Err(DecimateError::InvalidOption {
            name: "randomize",
            value: opts.randomize,
            expected: "finite, >= 0",
        });
    }
    if !(opts.boundary_weight.is_finite() && opts.boundary_weight >= 0.0) {
        return Err(DecimateError::InvalidOption {
            name: "boundary_weight",
            value: opts.boundary_weight,
            expected: "finite, >= 0",
        });
    }
    if !(opts.max_face_rotation_deg > 0.0 && opts.max_face_rotation_deg <= 180.0) {
        return Err(DecimateError::InvalidOption {
            name: "max_face_rotation_deg",
            value: opts.max_face_rotation_deg,
            expected: "in (0, 180]",
        });
    }
    Ok(())
}

/// Checks that the mesh is a non-empty, index-clean, edge- and vertex-manifold triangle mesh.
fn check_input(mesh: &Mesh) -> Result<Topology, DecimateError> {
    if mesh.n_faces() == 0 {
        return Err(DecimateError::Empty { n_vertices: mesh.n_vertices() });
    }
    if let Some((face, t)) = mesh.faces().iter().enumerate().find(|(_, t)| t[0] == t[1] || t[1] == t[2] || t[0] == t[2])
    {
        return Err(DecimateError::DegenerateFace { face, corners: *t });
    }
    let topo = Topology::of(mesh);
    if let Some(e) = topo.edges.iter().find(|e| e.faces > 2) {
        return Err(DecimateError::NonManifoldEdge { a: e.a, b: e.b, faces: e.faces });
    }
    if let Some((vertex, fans)) = first_bowtie(mesh) {
        return Err(DecimateError::NonManifoldVertex { vertex, fans });
    }
    Ok(topo)
}

/// The first vertex whose faces split into several edge-connected fans, with the fan count.
fn first_bowtie(mesh: &Mesh) -> Option<(u32, usize)> {
    let n = mesh.n_vertices();
    let mut offsets = vec![0usize; n + 1];
    for t in mesh.faces() {
        t.iter().for_each(|&k| offsets[k as usize + 1] += 1);
    }
    for i in 0..n {
        offsets[i + 1] += offsets[i];
    }
    let mut fill = offsets.clone();
    let mut incident = vec![0u32; offsets[n]];
    for (f, t) in mesh.faces().iter().enumerate() {
        for &k in t {
            incident[fill[k as usize]] = f as u32;
            fill[k as usize] += 1;
        }
    }
    let mut parent: Vec<usize> = Vec::new();
    for x in 0..n {
        let fs = &incident[offsets[x]..offsets[x + 1]];
        if fs.len() < 2 {
            continue;
        }
        parent.clear();
        parent.extend(0..fs.len());
        for i in 0..fs.len() {
            let ti = mesh.faces()[fs[i] as usize];
            for (j, &fj) in fs.iter().enumerate().skip(i + 1) {
                let tj = mesh.faces()[fj as usize];
                let shares_edge = ti.iter().any(|&k| k as usize != x && tj.contains(&k));
                if shares_edge {
                    let (ri, rj) = (root(&mut parent, i), root(&mut parent, j));
                    parent[ri] = rj;
                }
            }
        }
        let fans = (0..fs.len()).filter(|&i| root(&mut parent, i) == i).count();
        if fans > 1 {
            return Some((x as u32, fans));
        }
    }
    None
}

fn root(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

/// Per-vertex quadrics: area-weighted face planes plus perpendicular planes on boundary edges.
fn vertex_quadrics(pos: &[Vec3], faces: &[[u32; 3]], topo: &Topology, boundary_weight: f64) -> Vec<Quadric> {
    let mut q = vec![Quadric::default(); pos.len()];
    let has_boundary = boundary_weight > 0.0 && topo.edges.iter().any(|e| e.faces == 1);
    for t in faces {
        let c = triangle_cross(&pos[t[0] as usize], &pos[t[1] as usize], &pos[t[2] as usize]);
        let len = c.norm();
        if len == 0.0 {
            continue;
        }
        let normal = c / len;
        let plane = Quadric::plane(normal, pos[t[0] as usize], 0.5 * len);
        t.iter().for_each(|&k| q[k as usize].add_assign(&plane));
        if !has_boundary {
            continue;
        }
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            let key = (a.min(b), a.max(b));
            let Ok(i) = topo.edges.binary_search_by(|e| (e.a, e.b).cmp(&key)) else { continue };
            if topo.edges[i].faces != 1 {
                continue;
            }
            let e = pos[b as usize] - pos[a as usize];
            let m = e.cross(&normal);
            let m_len = m.norm();
            if m_len == 0.0 {
                continue;
            }
            let constraint = Quadric::plane(m / m_len, pos[a as usize], boundary_weight * e.norm_squared());
            q[a as usize].add_assign(&constraint);
            q[b as usize].add_assign(&constraint);
        }
    }
    q
}

//! The quadric rule of the [edge-collapse engine](crate::geometry::edge_collapse): directed
//! collapses `u → v` priced by `(Q_u + Q_v)(p_v)` with seeded noise, kept current by per-vertex
//! versions, allowed by the link condition and the face-flip test; `v` keeps its input position,
//! so every surviving vertex is an input vertex.

use crate::geometry::edge_collapse::{Candidate, CollapseRule, Verdict};
use crate::geometry::edit_mesh::{EditMesh, RingMarks};
use crate::geometry::measures::triangle_cross;
use crate::math::Vec3;

use super::quadric::Quadric;

/// Smallest cosine between a new face normal and the sum of the input normals at its corners
/// (about 84°).
const MIN_REFERENCE_COS: f64 = 0.1;

/// Fixed parameters of one run.
pub(super) struct Params {
    /// Cosine of the largest rotation a surviving face's normal may undergo in one collapse.
    pub min_rotation_cos: f64,
    /// Strength of the multiplicative log-uniform cost noise (0 = pure greedy).
    pub randomize: f64,
    /// Per-run salt of the noise hash (drawn from the seed).
    pub salt: u64,
    /// Added to every cost so that exactly flat regions still get a seed-dependent order.
    pub cost_floor: f64,
}

/// What a queued collapse `from → to` remembers: the versions of both ends when it was queued.
#[derive(Debug, Clone, Copy)]
pub(super) struct Versions {
    from: u32,
    to: u32,
    /// True for the costlier direction, queued only after the cheaper one failed the flip test.
    fallback: bool,
}

/// The rule's state over the input's vertex numbering.
pub(super) struct QuadricRule {
    /// Unit area-weighted normals of the input surface at each vertex (orientation reference).
    ref_normal: Vec<Vec3>,
    version: Vec<u32>,
    quadric: Vec<Quadric>,
    component: Vec<u32>,
    component_size: Vec<u32>,
    component_min: Vec<u32>,
    marks_a: RingMarks,
    marks_b: RingMarks,
    ring_a: Vec<u32>,
    ring_b: Vec<u32>,
    params: Params,
}

impl QuadricRule {
    /// Sets up the state for `mesh`. `component[i]` labels the face-connected component of vertex
    /// `i`, `component_closed[c]` says whether component `c` has no boundary.
    pub fn new(
        mesh: &EditMesh,
        ref_normal: Vec<Vec3>,
        quadric: Vec<Quadric>,
        component: Vec<u32>,
        component_closed: &[bool],
        params: Params,
    ) -> Self {
        let n = mesh.n_vertices();
        let mut component_size = vec![0u32; component_closed.len()];
        for i in 0..n {
            if mesh.is_alive(i as u32) {
                component_size[component[i] as usize] += 1;
            }
        }
        // A closed component stops at a tetrahedron, an open one at a single triangle.
        let component_min = component_closed.iter().map(|&c| if c { 4 } else { 3 }).collect();
        Self {
            ref_normal,
            version: vec![0; n],
            quadric,
            component,
            component_size,
            component_min,
            marks_a: RingMarks::new(n),
            marks_b: RingMarks::new(n),
            ring_a: Vec::with_capacity(32),
            ring_b: Vec::with_capacity(32),
            params,
        }
    }

    /// Heap key of collapsing edge `(a, b)` onto its endpoint `keep`: `(Q_a + Q_b)(p_keep)`,
    /// floored and perturbed by the edge's noise.
    fn key(&self, mesh: &EditMesh, a: u32, b: u32, keep: u32) -> f64 {
        let q = self.quadric[a as usize].sum(&self.quadric[b as usize]);
        (q.eval(&mesh.pos[keep as usize]) + self.params.cost_floor) * self.noise(a, b)
    }

    fn noise(&self, a: u32, b: u32) -> f64 {
        if self.params.randomize > 0.0 {
            (self.params.randomize * edge_noise(self.params.salt, a, b)).exp()
        } else {
            1.0
        }
    }

    /// Link condition (with a virtual vertex joined to every boundary vertex, so boundary loops
    /// are neither merged nor closed) plus the per-component minimum size.
    fn topology_allows(&mut self, mesh: &EditMesh, u: u32, v: u32) -> bool {
        let c = self.component[u as usize] as usize;
        if self.component_size[c] <= self.component_min[c] {
            return false;
        }
        mesh.neighbors_into(u, &mut self.marks_a, &mut self.ring_a);
        mesh.neighbors_into(v, &mut self.marks_b, &mut self.ring_b);
        let common = self.ring_b.iter().filter(|&&w| self.marks_a.contains(w)).count();
        // In a manifold fan an interior vertex has as many neighbours as faces, a boundary one more.
        let u_boundary = self.ring_a.len() > mesh.faces_of(u).len();
        let v_boundary = self.ring_b.len() > mesh.faces_of(v).len();
        let edge_faces = mesh.faces_of(u).iter().filter(|&&f| mesh.faces[f as usize].contains(&v)).count();
        let expected = edge_faces + usize::from(edge_faces == 1);
        let got = common + usize::from(u_boundary && v_boundary);
        got == expected
    }

    /// Rejects the collapse when a face that survives it would turn by more than the allowed angle,
    /// become degenerate, or face away from the input surface at its corners.
    fn geometry_allows(&self, mesh: &EditMesh, u: u32, v: u32) -> bool {
        let pv = mesh.pos[v as usize];
        for &f in mesh.faces_of(u) {
            let t = mesh.faces[f as usize];
            if t.contains(&v) {
                continue;
            }
            let p = [mesh.pos[t[0] as usize], mesh.pos[t[1] as usize], mesh.pos[t[2] as usize]];
            let old = triangle_cross(&p[0], &p[1], &p[2]);
            let mut q = p;
            for k in 0..3 {
                if t[k] == u {
                    q[k] = pv;
                }
            }
            let e0 = q[1] - q[0];
            let e1 = q[2] - q[0];
            let new = triangle_cross(&q[0], &q[1], &q[2]);
            let new_len = new.norm();
            let scale = e0.norm_squared() + e1.norm_squared() + (q[2] - q[1]).norm_squared();
            // Written to also reject NaN lengths.
            if new_len.is_nan() || new_len <= 1e-10 * scale {
                return false;
            }
            if new.dot(&old) <= self.params.min_rotation_cos * new_len * old.norm() {
                return false;
            }
            let corner_normal: Vec3 =
                t.iter().map(|&k| if k == u { self.ref_normal[v as usize] } else { self.ref_normal[k as usize] }).sum();
            // A margin, not `> 0`: faces standing on edge to the surface (e.g. slivers along a
            // great circle of a sphere) otherwise pass or fail on rounding alone.
            if new.dot(&corner_normal) <= MIN_REFERENCE_COS * new_len * corner_normal.norm() {
                return false;
            }
        }
        true
    }
}

impl CollapseRule for QuadricRule {
    type Stamp = Versions;

    /// The edge in its cheaper direction (ties keep the lower index); the other direction is
    /// queued only if this one fails the flip test.
    fn candidate(&self, mesh: &EditMesh, a: u32, b: u32) -> Candidate<Versions> {
        let q = self.quadric[a as usize].sum(&self.quadric[b as usize]);
        let (to_b, to_a) = (q.eval(&mesh.pos[b as usize]), q.eval(&mesh.pos[a as usize]));
        let (from, to, cost) = if to_a < to_b || (to_a == to_b && a < b) { (b, a, to_a) } else { (a, b, to_b) };
        let key = (cost + self.params.cost_floor) * self.noise(a, b);
        let data = Versions { from: self.version[from as usize], to: self.version[to as usize], fallback: false };
        Candidate { key, tie: (from, to), data }
    }

    fn is_current(&self, _mesh: &EditMesh, c: &Candidate<Versions>) -> bool {
        let (from, to) = c.tie;
        self.version[from as usize] == c.data.from && self.version[to as usize] == c.data.to
    }

    fn judge(&mut self, mesh: &EditMesh, c: &Candidate<Versions>) -> Verdict<Versions> {
        let (u, v) = c.tie;
        if !self.topology_allows(mesh, u, v) {
            return Verdict::Refuse;
        }
        if !self.geometry_allows(mesh, u, v) {
            // The link condition is symmetric, the flip test is not: try the other endpoint.
            if c.data.fallback {
                return Verdict::Refuse;
            }
            let data = Versions { from: c.data.to, to: c.data.from, fallback: true };
            return Verdict::Requeue(Candidate { key: self.key(mesh, u, v, u), tie: (v, u), data });
        }
        Verdict::Collapse { keep: v, remove: u, at: mesh.pos[v as usize] }
    }

    fn collapsed(&mut self, keep: u32, remove: u32) {
        self.component_size[self.component[remove as usize] as usize] -= 1;
        let qu = self.quadric[remove as usize];
        self.quadric[keep as usize].add_assign(&qu);
        self.version[keep as usize] = self.version[keep as usize].wrapping_add(1);
    }
}

/// A value uniform in `[-√3, √3]` (unit variance) fixed by the salt and the unordered edge.
pub fn edge_noise(salt: u64, a: u32, b: u32) -> f64 {
    let (lo, hi) = (a.min(b) as u64, a.max(b) as u64);
    let h = splitmix64(salt ^ splitmix64((lo << 32) | hi));
    let unit = (h >> 11) as f64 / (1u64 << 53) as f64;
    (2.0 * unit - 1.0) * 3f64.sqrt()
}

/// SplitMix64 finaliser (Steele et al. 2014): a bijective 64-bit mixer.
fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

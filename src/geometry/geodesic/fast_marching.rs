//! Fast marching on triangle meshes (Kimmel & Sethian, "Computing geodesic paths on manifolds",
//! PNAS 95, 1998).
//!
//! Each face corner C with its opposite vertices A, B becomes an update *stencil*: when A and B
//! are both frozen, C gets the arrival time of the planar wavefront through A and B, accepted only
//! if the front reaches C from inside the triangle (upwind test) and not earlier than A or B
//! (causality); otherwise C falls back to the edge values `d_A + |CA|`, `d_B + |CB|`.
//! Those two tests are only sufficient when the angle at C is at most 90°. An obtuse corner is
//! split (their §4): triangles across the opposite edge are unfolded into C's plane until a
//! vertex V lands in the section of directions within 90° of both CA and CB; the corner then
//! uses the two acute virtual triangles (A, V) and (V, B). If no such vertex is found within
//! [`FastMarchingOptions::max_unfold_steps`] (boundary, non-manifold edge), the obtuse triangle
//! is used as it is, still guarded by the upwind and causality tests.
//!
//! In a multi-source march every distance carries the source it came from; a triangle whose two
//! known vertices were reached from different sources only passes edge values on, since a front
//! fitted through both would lie between the sources and undershoot the true minimum.

use super::dijkstra::EdgeGraph;
use super::Workspace;
use crate::math::Vec3;
use crate::mesh::{Mesh, Topology, VertexId};

/// Options of the fast-marching precomputation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FastMarchingOptions {
    /// Split obtuse corners by unfolding (Kimmel–Sethian §4). Turning it off is only useful to
    /// measure what the unfolding buys.
    pub unfold_obtuse: bool,
    /// Most triangles crossed while looking for the virtual vertex of one obtuse corner.
    pub max_unfold_steps: usize,
    /// How a triangle update models the arriving front.
    pub front: FrontModel,
}

/// The local model of the wavefront in one triangle update.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FrontModel {
    /// Kimmel–Sethian: a planar front through the two known vertices (|∇d| = 1 with d linear).
    /// First-order: a point source's curved front is flattened in every triangle, which costs
    /// ≈2% mean relative error on 500–2000-vertex FAUST_r meshes.
    Planar,
    /// A point source in the unfolded plane: the virtual source S with |SP| = d_P, |SQ| = d_Q on
    /// the far side of PQ, and d_C = |SC| if the segment SC crosses PQ (and d_C ≥ d_P, d_Q).
    /// Exact on planar meshes, so errors come from curvature only; falls back to the planar
    /// update when the circles do not meet or the segment misses the edge.
    #[default]
    PointSource,
}

impl Default for FastMarchingOptions {
    fn default() -> Self {
        Self { unfold_obtuse: true, max_unfold_steps: 16, front: FrontModel::default() }
    }
}

/// What the precomputation found in the mesh.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FastMarchingStats {
    /// Face corners turned into stencils (a split obtuse corner counts once).
    pub corners: usize,
    /// Corners skipped because their face is degenerate (repeated index, zero-length edge, zero angle).
    pub degenerate_corners: usize,
    /// Corners with an angle above 90°.
    pub obtuse_corners: usize,
    /// Obtuse corners split through an unfolded virtual vertex.
    pub obtuse_unfolded: usize,
}

/// One oriented triangle update of a centre vertex C from a first point P (the vertex just
/// frozen) and a second point Q, laid out in C's plane as P = a·(1, 0), Q = b·(cos θ, sin θ).
/// Kept small (56 bytes): a march streams through every stencil once.
#[derive(Debug, Clone, Copy)]
pub struct Stencil {
    /// Vertex updated.
    c: VertexId,
    /// Second point (a mesh vertex, possibly the unfolded virtual vertex).
    other: VertexId,
    /// |CP|.
    a: f64,
    /// |CQ|.
    b: f64,
    cos: f64,
    sin: f64,
    /// |PQ| and its inverse.
    l: f64,
    inv_l: f64,
}

impl Stencil {
    pub fn new(c: VertexId, other: VertexId, a: f64, b: f64, cos: f64, sin: f64) -> Self {
        let l = ((b * cos - a).powi(2) + (b * sin).powi(2)).sqrt();
        Self { c, other, a, b, cos, sin, l, inv_l: 1.0 / l }
    }

    /// Arrival time at C from a virtual point source seen through edge PQ, or `None` if no
    /// consistent source exists (see [`FrontModel::PointSource`]).
    #[inline]
    pub fn solve_point_source(&self, dp: f64, dq: f64) -> Option<f64> {
        // Unit direction P → Q, and the normal of PQ pointing away from C (C, P, Q are
        // counter-clockwise in this frame, so it is e turned by −90°).
        let e = [(self.b * self.cos - self.a) * self.inv_l, self.b * self.sin * self.inv_l];
        let x = 0.5 * (dp * dp - dq * dq) * self.inv_l + 0.5 * self.l;
        let y2 = dp * dp - x * x;
        if y2 < 0.0 {
            return None;
        }
        let y = y2.sqrt();
        let s = [self.a + x * e[0] + y * e[1], x * e[1] - y * e[0]];
        let dc = (s[0] * s[0] + s[1] * s[1]).sqrt();
        (s[1] >= 0.0 && s[0] * self.sin - s[1] * self.cos >= 0.0 && dc >= dp && dc >= dq).then_some(dc)
    }

    /// Arrival time at C given the distances at P (`dp`) and Q (`dq`), planar front.
    ///
    /// The front is d(x) = d_C − w·x with unit w pointing upwind. With d_C = dp + t and
    /// u = dq − dp, w·P = t and w·Q = t − u give w = (t/a, α·t − u/(b sin θ)) with
    /// α = (1/b − cos θ/a)/sin θ; |w| = 1 is a quadratic in t whose larger root is the front
    /// arriving last, i.e. the physical one.
    #[inline]
    pub fn solve_planar(&self, dp: f64, dq: f64) -> f64 {
        let (a, b, cos, sin) = (self.a, self.b, self.cos, self.sin);
        let alpha = (1.0 / b - cos / a) / sin;
        let qa = 1.0 / (a * a) + alpha * alpha;
        let u = dq - dp;
        let k = u / (b * sin);
        let qb = -2.0 * alpha * k;
        let qc = k * k - 1.0;
        let disc = qb * qb - 4.0 * qa * qc;
        if disc >= 0.0 {
            let t = (-qb + disc.sqrt()) / (2.0 * qa);
            let (w1, w2) = (t / a, alpha * t - k);
            // Causality (not earlier than P or Q) and upwind (w inside the cone spanned by P, Q).
            if t >= 0.0 && t >= u && w2 >= 0.0 && w1 * sin - w2 * cos >= 0.0 {
                return dp + t;
            }
        }
        (dp + a).min(dq + b)
    }

    #[inline]
    fn solve(&self, dp: f64, dq: f64, front: FrontModel) -> f64 {
        match front {
            FrontModel::Planar => self.solve_planar(dp, dq),
            FrontModel::PointSource => self.solve_point_source(dp, dq).unwrap_or_else(|| self.solve_planar(dp, dq)),
        }
    }
}

/// Fast-marching solver for one mesh: the stencils are built once, each march is a heap sweep.
#[derive(Debug, Clone)]
pub struct FastMarching {
    graph: EdgeGraph,
    /// Stencils grouped by their first point: those of vertex X are
    /// `stencils[offsets[X]..offsets[X + 1]]`, tried when X is frozen.
    offsets: Vec<u32>,
    stencils: Vec<Stencil>,
    front: FrontModel,
    stats: FastMarchingStats,
}

/// For every face and every edge k (from corner k to corner k+1), the face across it, or
/// `u32::MAX` on a boundary or non-manifold edge (where unfolding stops).
fn face_neighbors(faces: &[[VertexId; 3]]) -> Vec<[u32; 3]> {
    let mut half: Vec<(u64, u32)> = Vec::with_capacity(faces.len() * 3);
    for (f, t) in faces.iter().enumerate() {
        for k in 0..3 {
            let (p, q) = (t[k], t[(k + 1) % 3]);
            if p != q {
                half.push((((p.min(q) as u64) << 32) | p.max(q) as u64, (3 * f + k) as u32));
            }
        }
    }
    half.sort_unstable();
    let mut adj = vec![[u32::MAX; 3]; faces.len()];
    let mut i = 0;
    while i < half.len() {
        let mut j = i + 1;
        while j < half.len() && half[j].0 == half[i].0 {
            j += 1;
        }
        if j - i == 2 {
            let (a, b) = (half[i].1 as usize, half[i + 1].1 as usize);
            adj[a / 3][a % 3] = (b / 3) as u32;
            adj[b / 3][b % 3] = (a / 3) as u32;
        }
        i = j;
    }
    adj
}

impl FastMarching {
    /// Precomputes with the default options (obtuse corners unfolded).
    pub fn new(mesh: &Mesh) -> Self {
        Self::with_options(mesh, FastMarchingOptions::default())
    }

    /// Precomputes edge lengths, corner stencils and the virtual vertices of obtuse corners.
    pub fn with_options(mesh: &Mesh, options: FastMarchingOptions) -> Self {
        let n = mesh.n_vertices();
        let graph = EdgeGraph::of(mesh, &Topology::of(mesh));
        let pos = mesh.vertices();
        let faces = mesh.faces();
        let adjacency = if options.unfold_obtuse { face_neighbors(faces) } else { Vec::new() };
        let unfolder = Unfolder { pos, faces, adjacency: &adjacency, max_steps: options.max_unfold_steps };

        // (centre, P, Q, |CP|, |CQ|, cos, sin) of every triangle update, unoriented.
        let mut updates: Vec<(VertexId, VertexId, VertexId, f64, f64, f64, f64)> = Vec::with_capacity(faces.len() * 3);
        let mut stats = FastMarchingStats::default();
        for (f, t) in faces.iter().enumerate() {
            for k in 0..3 {
                let (c, p, q) = (t[k], t[(k + 1) % 3], t[(k + 2) % 3]);
                if c == p || p == q || q == c {
                    stats.degenerate_corners += 1;
                    continue;
                }
                let (e1, e2) = (pos[p as usize] - pos[c as usize], pos[q as usize] - pos[c as usize]);
                let (a, b) = (e1.norm(), e2.norm());
                if a <= 0.0 || b <= 0.0 {
                    stats.degenerate_corners += 1;
                    continue;
                }
                let cos = (e1.dot(&e2) / (a * b)).clamp(-1.0, 1.0);
                let sin = e1.cross(&e2).norm() / (a * b);
                if sin <= 1e-12 {
                    stats.degenerate_corners += 1;
                    continue;
                }
                stats.corners += 1;
                if cos >= 0.0 {
                    updates.push((c, p, q, a, b, cos, sin));
                    continue;
                }
                stats.obtuse_corners += 1;
                let virtual_vertex = if options.unfold_obtuse {
                    unfolder.find_virtual_vertex(f as u32, c, p, q, [a, 0.0], [b * cos, b * sin])
                } else {
                    None
                };
                match virtual_vertex {
                    Some((v, r)) => {
                        stats.obtuse_unfolded += 1;
                        let bv = (r[0] * r[0] + r[1] * r[1]).sqrt();
                        let (rx, ry) = (r[0] / bv, r[1] / bv);
                        // Angle P–C–V from P's direction (1, 0); angle V–C–Q from V's direction.
                        updates.push((c, p, v, a, bv, rx, ry));
                        updates.push((c, v, q, bv, b, rx * cos + ry * sin, rx * sin - ry * cos));
                    }
                    None => updates.push((c, p, q, a, b, cos, sin)),
                }
            }
        }

        // Orient each update both ways and group by first point (CSR).
        let mut count = vec![0u32; n + 1];
        for &(_, p, q, ..) in &updates {
            count[p as usize + 1] += 1;
            count[q as usize + 1] += 1;
        }
        for i in 0..n {
            count[i + 1] += count[i];
        }
        let offsets = count.clone();
        let mut fill = count;
        let placeholder = Stencil::new(0, 0, 1.0, 1.0, 0.0, 1.0);
        let mut stencils = vec![placeholder; 2 * updates.len()];
        for &(c, p, q, a, b, cos, sin) in &updates {
            stencils[fill[p as usize] as usize] = Stencil::new(c, q, a, b, cos, sin);
            fill[p as usize] += 1;
            stencils[fill[q as usize] as usize] = Stencil::new(c, p, b, a, cos, sin);
            fill[q as usize] += 1;
        }
        Self { graph, offsets, stencils, front: options.front, stats }
    }

    /// Number of vertices.
    pub fn n_vertices(&self) -> usize {
        self.graph.n_vertices()
    }

    /// What the precomputation found (obtuse corners, degenerate faces).
    pub fn stats(&self) -> FastMarchingStats {
        self.stats
    }

    pub(crate) fn march(&self, sources: &[VertexId], ws: &mut Workspace) {
        ws.start(self.n_vertices(), sources);
        while let Some((v, d)) = ws.pop_next() {
            self.graph.relax_neighbors(v, d, ws);
            for st in &self.stencils[self.offsets[v] as usize..self.offsets[v + 1] as usize] {
                let (c, q) = (st.c as usize, st.other as usize);
                if ws.frozen[c] || !ws.frozen[q] {
                    continue;
                }
                // Where the fronts of two sources meet, a triangle update through both would
                // invent a front between them and undershoot: there C takes its edge values only.
                let cand = if ws.origin[q] == ws.origin[v] {
                    st.solve(d, ws.dist[q], self.front)
                } else {
                    (d + st.a).min(ws.dist[q] + st.b)
                };
                ws.relax(c, cand, ws.origin[v]);
            }
        }
    }
}

/// Walks a strip of triangles unfolded into the plane of an obtuse corner.
struct Unfolder<'a> {
    pos: &'a [Vec3],
    faces: &'a [[VertexId; 3]],
    adjacency: &'a [[u32; 3]],
    max_steps: usize,
}

impl Unfolder<'_> {
    /// For the obtuse corner C of face `f0` with opposite edge (P, Q) at planar positions `p2`,
    /// `q2` (C at the origin, P on the +x axis), the first vertex of the unfolded strip whose
    /// direction lies within 90° of both CP and CQ, with its planar position.
    fn find_virtual_vertex(
        &self,
        f0: u32,
        c: VertexId,
        p: VertexId,
        q: VertexId,
        p2: [f64; 2],
        q2: [f64; 2],
    ) -> Option<(VertexId, [f64; 2])> {
        let qn = (q2[0] * q2[0] + q2[1] * q2[1]).sqrt();
        let (cos, sin) = (q2[0] / qn, q2[1] / qn);
        // The acute section: directions between angle θ − 90° (lower) and 90° (upper).
        let lower = [sin, -cos];
        let upper = [0.0, 1.0];
        let (mut ep, mut eq, mut p2, mut q2, mut face) = (p, q, p2, q2, f0);
        for _ in 0..self.max_steps {
            let tf = self.faces[face as usize];
            let k = (0..3).find(|&k| {
                let (u, w) = (tf[k], tf[(k + 1) % 3]);
                (u == ep && w == eq) || (u == eq && w == ep)
            })?;
            let g = self.adjacency[face as usize][k];
            if g == u32::MAX {
                return None;
            }
            let t = self.faces[g as usize];
            let r = *t.iter().find(|&&k| k != ep && k != eq)?;
            if r == c || t.iter().filter(|&&k| k == ep || k == eq).count() != 2 {
                return None;
            }
            let pr = (self.pos[r as usize] - self.pos[ep as usize]).norm();
            let qr = (self.pos[r as usize] - self.pos[eq as usize]).norm();
            let r2 = unfold_point(p2, q2, pr, qr)?;
            let above_lower = cross(lower, r2) >= 0.0;
            let below_upper = cross(r2, upper) >= 0.0;
            match (above_lower, below_upper) {
                (true, true) => return Some((r, r2)),
                (false, false) => return None,
                // R lies on P's side of the section: the section now crosses edge (R, Q).
                (false, true) => (ep, p2) = (r, r2),
                (true, false) => (eq, q2) = (r, r2),
            }
            face = g;
        }
        None
    }
}

pub fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

/// The point at distances `pr` from `p` and `qr` from `q` on the side of line PQ away from the
/// origin (the triangle across edge PQ, unfolded). `None` for a degenerate edge or a line through
/// the origin.
pub fn unfold_point(p: [f64; 2], q: [f64; 2], pr: f64, qr: f64) -> Option<[f64; 2]> {
    let e = [q[0] - p[0], q[1] - p[1]];
    let d = (e[0] * e[0] + e[1] * e[1]).sqrt();
    if d <= 0.0 {
        return None;
    }
    let e = [e[0] / d, e[1] / d];
    let mut nrm = [-e[1], e[0]];
    let side = nrm[0] * p[0] + nrm[1] * p[1];
    if side.abs() <= 1e-15 * d {
        return None;
    }
    if side < 0.0 {
        nrm = [-nrm[0], -nrm[1]];
    }
    let x = (pr * pr - qr * qr + d * d) / (2.0 * d);
    let y = (pr * pr - x * x).max(0.0).sqrt();
    Some([p[0] + x * e[0] + y * nrm[0], p[1] + x * e[1] + y * nrm[1]])
}

//! Shortest-edge collapse onto a surface: an edge collapses into its lower-index end placed at the
//! projection of its midpoint, if that keeps a closed mesh manifold, folds no face and does not
//! make the neighbourhood's thinnest face thinner (unless everything stays above 10°).

use crate::geometry::edit_mesh::EditMesh;
use crate::geometry::measures::{triangle_cross, triangle_min_angle};
use crate::math::Vec3;

use super::{collapse_to, Candidate, CollapseRule, Verdict, WhenDry};

/// The rule; `project` maps a point onto the surface being meshed, and no edge at a collapsed
/// vertex may grow beyond `max_edge`.
pub struct ShortestEdge<P> {
    pub project: P,
    pub max_edge: f64,
}

fn length(mesh: &EditMesh, a: u32, b: u32) -> f64 {
    (mesh.pos[a as usize] - mesh.pos[b as usize]).norm()
}

impl<P: Fn(&Vec3) -> Vec3> ShortestEdge<P> {
    /// Where edge `(a, b)` would collapse to: its projected midpoint.
    pub(crate) fn placement(&self, mesh: &EditMesh, a: u32, b: u32) -> Vec3 {
        (self.project)(&((mesh.pos[a as usize] + mesh.pos[b as usize]) * 0.5))
    }

    /// Collapses edge `(a, b)` into `a` placed at `target` if [`allows`](Self::allows) it;
    /// returns whether it happened.
    pub(crate) fn try_collapse(&self, mesh: &mut EditMesh, a: u32, b: u32, target: Vec3) -> bool {
        if !self.allows(mesh, a, b, target) {
            return false;
        }
        mesh.collapse_edge(a, b, target);
        true
    }

    /// Collapses the shortest edge of every face thinner than `min_deg` (where [`allows`](Self::allows)
    /// agrees), in face order; returns the number of collapses. Meant for after decimation, so it
    /// may go a few vertices below the target.
    pub(crate) fn collapse_thin(&self, mesh: &mut EditMesh, min_deg: f64) -> usize {
        let mut done = 0;
        for f in 0..mesh.faces.len() {
            if !mesh.is_face_alive(f) {
                continue;
            }
            let t = mesh.faces[f];
            let p: [Vec3; 3] = std::array::from_fn(|c| mesh.pos[t[c] as usize]);
            if triangle_min_angle(&p[0], &p[1], &p[2]) >= min_deg.to_radians() {
                continue;
            }
            let k = (0..3)
                .min_by(|&i, &j| (p[i] - p[(i + 1) % 3]).norm().total_cmp(&(p[j] - p[(j + 1) % 3]).norm()))
                .unwrap_or(0);
            let (a, b) = (t[k], t[(k + 1) % 3]);
            let target = (self.project)(&((p[k] + p[(k + 1) % 3]) * 0.5));
            if self.try_collapse(mesh, a.min(b), a.max(b), target) {
                done += 1;
            }
        }
        done
    }

    /// Whether collapsing edge `(a, b)` into `a` placed at `target` keeps the mesh manifold and no
    /// surviving face folds over or gets too thin.
    pub(crate) fn allows(&self, mesh: &EditMesh, a: u32, b: u32, target: Vec3) -> bool {
        let ef = mesh.edge_faces(a, b);
        if ef.len() != 2 {
            return false;
        }
        let opp = [mesh.third(ef[0], a, b), mesh.third(ef[1], a, b)];
        if opp[0] == opp[1] {
            return false;
        }
        let na = mesh.neighbors(a);
        let nb = mesh.neighbors(b);
        let common: Vec<u32> = na.iter().copied().filter(|k| nb.binary_search(k).is_ok()).collect();
        // Link condition: the only shared neighbours are the two opposite vertices.
        if common.len() != 2 || !common.contains(&opp[0]) || !common.contains(&opp[1]) {
            return false;
        }
        if opp.iter().any(|&o| mesh.faces_of(o).len() <= 3) {
            return false;
        }
        if na.len() + nb.len() - 4 > 14 {
            return false;
        }
        for &k in na.iter().chain(nb.iter()) {
            if k != a && k != b && (mesh.pos[k as usize] - target).norm() > self.max_edge {
                return false;
            }
        }
        // Quality rule over the whole neighbourhood: the collapse may not make the thinnest face
        // around the edge thinner than before, unless everything stays above 10°.
        let mut old_min = f64::INFINITY;
        let mut new_min = f64::INFINITY;
        for &v in &[a, b] {
            for &f in mesh.faces_of(v) {
                let t = mesh.faces[f as usize];
                let p: [Vec3; 3] = std::array::from_fn(|c| mesh.pos[t[c] as usize]);
                old_min = old_min.min(triangle_min_angle(&p[0], &p[1], &p[2]));
                if ef.contains(&f) {
                    continue;
                }
                let q: [Vec3; 3] =
                    std::array::from_fn(|c| if t[c] == a || t[c] == b { target } else { mesh.pos[t[c] as usize] });
                let n0 = triangle_cross(&p[0], &p[1], &p[2]);
                let n1 = triangle_cross(&q[0], &q[1], &q[2]);
                let (l0, l1) = (n0.norm(), n1.norm());
                if l1 == 0.0 || (l0 > 0.0 && n0.dot(&n1) < 0.2 * l0 * l1) {
                    return false;
                }
                new_min = new_min.min(triangle_min_angle(&q[0], &q[1], &q[2]));
            }
        }
        !(new_min < 10f64.to_radians() && new_min < old_min)
    }
}

impl<P: Fn(&Vec3) -> Vec3 + Sync> ShortestEdge<P> {
    /// Collapses shortest edges first until `target` vertices remain (or no edge can go). A round
    /// ends when the queue runs dry; Delaunay flips and a relaxation step then make refused
    /// collapses acceptable again (they repair the thin faces the quality rule protects), and the
    /// next round retries every edge. Stops when rounds stall.
    pub fn decimate(&mut self, mesh: &mut EditMesh, target: usize) {
        let mut stalled = 0;
        loop {
            let before = mesh.n_alive();
            // Running dry is this loop's business, not an error.
            let _ = collapse_to(mesh, self, target, WhenDry::Stop);
            if mesh.n_alive() <= target {
                break;
            }
            let mut flips = 0;
            for _ in 0..3 {
                let f = mesh.flip_pass();
                flips += f;
                if f == 0 {
                    break;
                }
            }
            mesh.relax(0.5, &self.project);
            if mesh.n_alive() == before && flips == 0 {
                break;
            }
            stalled = if mesh.n_alive() == before { stalled + 1 } else { 0 };
            if stalled >= 3 {
                break;
            }
        }
    }
}

impl<P: Fn(&Vec3) -> Vec3> CollapseRule for ShortestEdge<P> {
    type Stamp = ();

    /// Cost: the edge's length; ends ascending.
    fn candidate(&self, mesh: &EditMesh, a: u32, b: u32) -> Candidate<()> {
        let (lo, hi) = (a.min(b), a.max(b));
        Candidate { key: length(mesh, lo, hi), tie: (lo, hi), data: () }
    }

    /// Current while the edge still has the length it was queued with (neither end moved).
    fn is_current(&self, mesh: &EditMesh, c: &Candidate<()>) -> bool {
        length(mesh, c.tie.0, c.tie.1).to_bits() == c.key.to_bits()
    }

    fn judge(&mut self, mesh: &EditMesh, c: &Candidate<()>) -> Verdict<()> {
        let (a, b) = c.tie;
        let at = self.placement(mesh, a, b);
        if self.allows(mesh, a, b, at) {
            Verdict::Collapse { keep: a, remove: b, at }
        } else {
            Verdict::Refuse
        }
    }

    fn collapsed(&mut self, _keep: u32, _remove: u32) {}
}

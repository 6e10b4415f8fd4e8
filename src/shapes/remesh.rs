//! Turns the fine marching-tetrahedra output into a well-shaped mesh of a target vertex count while
//! keeping it closed and manifold: greedy shortest-edge collapses (link condition, no fold-overs),
//! Delaunay edge flips, and tangential relaxation with reprojection onto the implicit surface.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use rayon::prelude::*;

use crate::math::Vec3;

use super::implicit::Body;

/// Mutable triangle mesh with vertex → face incidence, for local edits.
pub(crate) struct EditMesh {
    pub pos: Vec<Vec3>,
    pub faces: Vec<[u32; 3]>,
    face_alive: Vec<bool>,
    vertex_faces: Vec<Vec<u32>>,
    vertex_alive: Vec<bool>,
    n_alive: usize,
}

fn tri_normal(a: &Vec3, b: &Vec3, c: &Vec3) -> Vec3 {
    (b - a).cross(&(c - a))
}

/// Smallest interior angle of a triangle, radians (0 for a degenerate one).
pub(crate) fn min_angle(a: &Vec3, b: &Vec3, c: &Vec3) -> f64 {
    let ang = |p: &Vec3, q: &Vec3, r: &Vec3| {
        let (u, v) = (q - p, r - p);
        let (lu, lv) = (u.norm(), v.norm());
        if lu == 0.0 || lv == 0.0 {
            0.0
        } else {
            (u.dot(&v) / (lu * lv)).clamp(-1.0, 1.0).acos()
        }
    };
    ang(a, b, c).min(ang(b, c, a)).min(ang(c, a, b))
}

impl EditMesh {
    pub fn new(pos: Vec<Vec3>, faces: Vec<[u32; 3]>) -> Self {
        let mut vertex_faces = vec![Vec::new(); pos.len()];
        for (f, t) in faces.iter().enumerate() {
            for &k in t {
                vertex_faces[k as usize].push(f as u32);
            }
        }
        let vertex_alive: Vec<bool> = vertex_faces.iter().map(|l| !l.is_empty()).collect();
        let n_alive = vertex_alive.iter().filter(|&&a| a).count();
        Self { face_alive: vec![true; faces.len()], pos, faces, vertex_faces, vertex_alive, n_alive }
    }

    fn neighbors(&self, v: u32) -> Vec<u32> {
        let mut out: Vec<u32> =
            self.vertex_faces[v as usize].iter().flat_map(|&f| self.faces[f as usize]).filter(|&k| k != v).collect();
        out.sort_unstable();
        out.dedup();
        out
    }

    /// Faces containing both `a` and `b`.
    fn edge_faces(&self, a: u32, b: u32) -> Vec<u32> {
        self.vertex_faces[a as usize].iter().copied().filter(|&f| self.faces[f as usize].contains(&b)).collect()
    }

    fn third(&self, f: u32, a: u32, b: u32) -> u32 {
        self.faces[f as usize].iter().copied().find(|&k| k != a && k != b).unwrap_or(a)
    }

    /// Collapses edge `(a, b)` into `a` placed at `target` if that keeps the mesh manifold and no
    /// surviving face folds over or gets too thin; returns whether it happened.
    fn try_collapse(&mut self, a: u32, b: u32, target: Vec3, max_edge: f64) -> bool {
        let ef = self.edge_faces(a, b);
        if ef.len() != 2 {
            return false;
        }
        let opp = [self.third(ef[0], a, b), self.third(ef[1], a, b)];
        if opp[0] == opp[1] {
            return false;
        }
        let na = self.neighbors(a);
        let nb = self.neighbors(b);
        let common: Vec<u32> = na.iter().copied().filter(|k| nb.binary_search(k).is_ok()).collect();
        // Link condition: the only shared neighbours are the two opposite vertices.
        if common.len() != 2 || !common.contains(&opp[0]) || !common.contains(&opp[1]) {
            return false;
        }
        if opp.iter().any(|&o| self.vertex_faces[o as usize].len() <= 3) {
            return false;
        }
        if na.len() + nb.len() - 4 > 14 {
            return false;
        }
        for &k in na.iter().chain(nb.iter()) {
            if k != a && k != b && (self.pos[k as usize] - target).norm() > max_edge {
                return false;
            }
        }
        // Quality rule over the whole neighbourhood: the collapse may not make the thinnest face
        // around the edge thinner than before, unless everything stays above 10°.
        let mut old_min = f64::INFINITY;
        let mut new_min = f64::INFINITY;
        for &v in &[a, b] {
            for &f in &self.vertex_faces[v as usize] {
                let t = self.faces[f as usize];
                let p: [Vec3; 3] = std::array::from_fn(|c| self.pos[t[c] as usize]);
                old_min = old_min.min(min_angle(&p[0], &p[1], &p[2]));
                if ef.contains(&f) {
                    continue;
                }
                let q: [Vec3; 3] =
                    std::array::from_fn(|c| if t[c] == a || t[c] == b { target } else { self.pos[t[c] as usize] });
                let n0 = tri_normal(&p[0], &p[1], &p[2]);
                let n1 = tri_normal(&q[0], &q[1], &q[2]);
                let (l0, l1) = (n0.norm(), n1.norm());
                if l1 == 0.0 || (l0 > 0.0 && n0.dot(&n1) < 0.2 * l0 * l1) {
                    return false;
                }
                new_min = new_min.min(min_angle(&q[0], &q[1], &q[2]));
            }
        }
        if new_min < 10f64.to_radians() && new_min < old_min {
            return false;
        }
        for &f in &ef {
            self.face_alive[f as usize] = false;
        }
        let moved: Vec<u32> = std::mem::take(&mut self.vertex_faces[b as usize]);
        for f in moved {
            if !self.face_alive[f as usize] {
                continue;
            }
            for k in self.faces[f as usize].iter_mut() {
                if *k == b {
                    *k = a;
                }
            }
            self.vertex_faces[a as usize].push(f);
        }
        for &o in &opp {
            self.vertex_faces[o as usize].retain(|f| !ef.contains(f));
        }
        self.vertex_faces[a as usize].retain(|f| !ef.contains(f));
        self.vertex_alive[b as usize] = false;
        self.n_alive -= 1;
        self.pos[a as usize] = target;
        true
    }

    /// Collapses shortest edges first until `target` vertices remain (or no edge can go).
    /// New vertices are projected onto `body`'s surface; no edge grows beyond `max_edge`. An edge
    /// refused once is retried in the next round, after its neighbourhood has changed.
    pub fn decimate(&mut self, target: usize, body: &Body, max_edge: f64, grad_step: f64) {
        let key = |l: f64| l.to_bits();
        let mut stalled = 0;
        loop {
            let before = self.n_alive;
            let mut heap: BinaryHeap<Reverse<(u64, u32, u32)>> = BinaryHeap::new();
            for (f, t) in self.faces.iter().enumerate() {
                if !self.face_alive[f] {
                    continue;
                }
                for (p, q) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                    if p < q {
                        heap.push(Reverse((key((self.pos[p as usize] - self.pos[q as usize]).norm()), p, q)));
                    }
                }
            }
            while self.n_alive > target {
                let Some(Reverse((len, a, b))) = heap.pop() else { break };
                if !self.vertex_alive[a as usize] || !self.vertex_alive[b as usize] {
                    continue;
                }
                if key((self.pos[a as usize] - self.pos[b as usize]).norm()) != len {
                    continue;
                }
                let mid = (self.pos[a as usize] + self.pos[b as usize]) * 0.5;
                let target_pos = body.project(&mid, grad_step);
                if self.try_collapse(a, b, target_pos, max_edge) {
                    for n in self.neighbors(a) {
                        let l = key((self.pos[a as usize] - self.pos[n as usize]).norm());
                        heap.push(Reverse((l, a.min(n), a.max(n))));
                    }
                }
            }
            if self.n_alive <= target {
                break;
            }
            // Flips and relaxation make refused collapses acceptable again (they repair the thin
            // faces that the quality rule protects); stop when collapses stall.
            let mut flips = 0;
            for _ in 0..3 {
                let f = self.flip_pass();
                flips += f;
                if f == 0 {
                    break;
                }
            }
            self.relax(body, 0.5, grad_step);
            if self.n_alive == before && flips == 0 {
                break;
            }
            stalled = if self.n_alive == before { stalled + 1 } else { 0 };
            if stalled >= 3 {
                break;
            }
        }
    }

    /// Collapses the shortest edge of every face thinner than `min_deg` (where the usual checks
    /// allow it); returns the number of collapses. Used after decimation, so it may go a few
    /// vertices below the target.
    pub fn collapse_thin(&mut self, min_deg: f64, body: &Body, max_edge: f64, grad_step: f64) -> usize {
        let mut done = 0;
        for f in 0..self.faces.len() {
            if !self.face_alive[f] {
                continue;
            }
            let t = self.faces[f];
            let p: [Vec3; 3] = std::array::from_fn(|c| self.pos[t[c] as usize]);
            if min_angle(&p[0], &p[1], &p[2]) >= min_deg.to_radians() {
                continue;
            }
            let k = (0..3)
                .min_by(|&i, &j| (p[i] - p[(i + 1) % 3]).norm().total_cmp(&(p[j] - p[(j + 1) % 3]).norm()))
                .unwrap_or(0);
            let (a, b) = (t[k], t[(k + 1) % 3]);
            let target = body.project(&((p[k] + p[(k + 1) % 3]) * 0.5), grad_step);
            if self.try_collapse(a.min(b), a.max(b), target, max_edge) {
                done += 1;
            }
        }
        done
    }

    /// One pass of Delaunay flips over all edges; returns the number of flips.
    pub fn flip_pass(&mut self) -> usize {
        let mut flips = 0;
        for f1 in 0..self.faces.len() as u32 {
            if !self.face_alive[f1 as usize] {
                continue;
            }
            for e in 0..3 {
                let t = self.faces[f1 as usize];
                let (a, b, c) = (t[e], t[(e + 1) % 3], t[(e + 2) % 3]);
                if a > b {
                    continue;
                }
                let ef = self.edge_faces(a, b);
                if ef.len() != 2 {
                    continue;
                }
                let f2 = if ef[0] == f1 { ef[1] } else { ef[0] };
                let d = self.third(f2, a, b);
                if self.vertex_faces[a as usize].len() <= 3 || self.vertex_faces[b as usize].len() <= 3 {
                    continue;
                }
                if self.neighbors(c).binary_search(&d).is_ok() {
                    continue;
                }
                let (pa, pb, pc, pd) =
                    (self.pos[a as usize], self.pos[b as usize], self.pos[c as usize], self.pos[d as usize]);
                let angle = |p: &Vec3, q: &Vec3, r: &Vec3| (q - p).angle(&(r - p));
                if angle(&pc, &pa, &pb) + angle(&pd, &pa, &pb) <= std::f64::consts::PI + 1e-9 {
                    continue;
                }
                let n_old = tri_normal(&pa, &pb, &pc) + tri_normal(&pb, &pa, &pd);
                let n1 = tri_normal(&pa, &pd, &pc);
                let n2 = tri_normal(&pd, &pb, &pc);
                // Only nearly flat quads: a flip across a ridge would change the shape.
                let (l1, l2, lo) = (n1.norm(), n2.norm(), n_old.norm());
                if l1 == 0.0
                    || l2 == 0.0
                    || n1.dot(&n2) < 0.8 * l1 * l2
                    || n1.dot(&n_old) <= 0.0
                    || n2.dot(&n_old) <= 0.0
                {
                    continue;
                }
                let _ = lo;
                self.faces[f1 as usize] = [a, d, c];
                self.faces[f2 as usize] = [d, b, c];
                self.vertex_faces[a as usize].retain(|&f| f != f2);
                self.vertex_faces[b as usize].retain(|&f| f != f1);
                self.vertex_faces[c as usize].push(f2);
                self.vertex_faces[d as usize].push(f1);
                flips += 1;
                break;
            }
        }
        flips
    }

    /// One Jacobi step of tangential relaxation toward the 1-ring centroid, then reprojection.
    /// A vertex whose move would fold an incident face, or make an already thin one thinner, keeps
    /// its position.
    pub fn relax(&mut self, body: &Body, lambda: f64, grad_step: f64) {
        let proposals: Vec<Option<Vec3>> = (0..self.pos.len())
            .into_par_iter()
            .map(|v| {
                if !self.vertex_alive[v] {
                    return None;
                }
                let nb = self.neighbors(v as u32);
                let c = nb.iter().map(|&k| self.pos[k as usize]).sum::<Vec3>() / nb.len() as f64;
                let mut n = Vec3::zeros();
                for &f in &self.vertex_faces[v] {
                    let t = self.faces[f as usize];
                    n += tri_normal(&self.pos[t[0] as usize], &self.pos[t[1] as usize], &self.pos[t[2] as usize]);
                }
                let n = n.try_normalize(1e-300)?;
                let d = c - self.pos[v];
                let p = self.pos[v] + (d - n * n.dot(&d)) * lambda;
                Some(body.project(&p, grad_step))
            })
            .collect();
        let old = self.pos.clone();
        for (v, p) in proposals.into_iter().enumerate() {
            if let Some(p) = p {
                self.pos[v] = p;
            }
        }
        // Undo moves that fold a face (checked against the previous positions).
        for _ in 0..3 {
            let mut reverted = false;
            for (f, t) in self.faces.iter().enumerate() {
                if !self.face_alive[f] {
                    continue;
                }
                let o: [Vec3; 3] = std::array::from_fn(|c| old[t[c] as usize]);
                let n0 = tri_normal(&o[0], &o[1], &o[2]);
                let p: [Vec3; 3] = std::array::from_fn(|c| self.pos[t[c] as usize]);
                let n1 = tri_normal(&p[0], &p[1], &p[2]);
                let thin = min_angle(&p[0], &p[1], &p[2]);
                if n0.dot(&n1) <= 0.0 || (thin < 2f64.to_radians() && thin < min_angle(&o[0], &o[1], &o[2])) {
                    for &k in t {
                        if self.pos[k as usize] != old[k as usize] {
                            self.pos[k as usize] = old[k as usize];
                            reverted = true;
                        }
                    }
                }
            }
            if !reverted {
                break;
            }
        }
    }

    /// Compacts alive vertices and faces into plain arrays (order preserved).
    pub fn into_arrays(self) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let mut index = vec![u32::MAX; self.pos.len()];
        let mut pos = Vec::with_capacity(self.n_alive);
        for (v, p) in self.pos.iter().enumerate() {
            if self.vertex_alive[v] {
                index[v] = pos.len() as u32;
                pos.push(*p);
            }
        }
        let faces = self
            .faces
            .iter()
            .enumerate()
            .filter(|(f, _)| self.face_alive[*f])
            .map(|(_, t)| [index[t[0] as usize], index[t[1] as usize], index[t[2] as usize]])
            .collect();
        (pos, faces)
    }
}

/// Keeps only the largest face-connected component (stray bubbles of a coarse grid).
pub(crate) fn keep_largest_component(pos: Vec<Vec3>, faces: Vec<[u32; 3]>) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mesh = match crate::mesh::Mesh::new(pos.clone(), faces.clone()) {
        Ok(m) => m,
        Err(_) => return (pos, faces),
    };
    let topo = crate::mesh::Topology::of(&mesh);
    if topo.n_components <= 1 {
        return (pos, faces);
    }
    let mut count = vec![0usize; pos.len()];
    for t in &faces {
        count[topo.component_of[t[0] as usize] as usize] += 1;
    }
    let best = (0..count.len()).max_by_key(|&c| (count[c], Reverse(c))).unwrap_or(0) as u32;
    let kept: Vec<[u32; 3]> = faces.into_iter().filter(|t| topo.component_of[t[0] as usize] == best).collect();
    let mut em = EditMesh::new(pos, kept);
    em.vertex_alive.iter_mut().enumerate().for_each(|(v, a)| *a = *a && topo.component_of[v] == best);
    em.into_arrays()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{Mesh, Topology};
    use crate::shapes::implicit::{Part, Primitive};
    use crate::shapes::tetra::polygonize;

    #[test]
    fn decimated_sphere_hits_the_target_stays_on_the_surface_and_is_well_shaped() {
        let body = Body {
            parts: vec![Part {
                primitive: Primitive::Ellipsoid { center: Vec3::zeros(), radii: Vec3::repeat(1.0) },
                joint: 0,
            }],
            blend: 0.0,
        };
        let fine = polygonize(|p| body.value(p), Vec3::repeat(-1.2), Vec3::repeat(1.2), 0.06);
        let n_fine = fine.vertices.len();
        assert!(n_fine > 3000, "{n_fine}");
        let mut em = EditMesh::new(fine.vertices, fine.faces);
        em.decimate(600, &body, 0.5, 1e-5);
        for _ in 0..5 {
            em.flip_pass();
            em.relax(&body, 0.5, 1e-5);
        }
        let (pos, faces) = em.into_arrays();
        assert_eq!(pos.len(), 600);
        let mesh = Mesh::new(pos, faces).unwrap();
        let topo = Topology::of(&mesh);
        assert!(topo.is_closed());
        assert_eq!(topo.genus(mesh.n_faces()), Some(0));
        assert!(mesh.vertices().iter().all(|p| (p.norm() - 1.0).abs() < 1e-6));
        let worst = (0..mesh.n_faces()).map(|f| {
            let [a, b, c] = mesh.triangle(f);
            min_angle(&a, &b, &c)
        });
        let worst = worst.fold(f64::INFINITY, f64::min).to_degrees();
        assert!(worst > 20.0, "smallest angle {worst}");
    }
}

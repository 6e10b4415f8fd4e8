//! A mutable triangle mesh with vertex → face incidence for local edits: edge collapses (what the
//! [`edge_collapse`](super::edge_collapse) engine drives), Delaunay edge flips, tangential
//! relaxation, and compaction back into plain arrays.
//!
//! Vertices and faces keep their input numbering while edited; dead ones are flagged, not removed.

use std::cmp::Reverse;

use rayon::prelude::*;

use crate::math::Vec3;
use crate::mesh::{Mesh, Topology};

use super::measures::{triangle_cross, triangle_min_angle};

/// Mutable triangle mesh with vertex → face incidence.
pub struct EditMesh {
    pub(crate) pos: Vec<Vec3>,
    pub(crate) faces: Vec<[u32; 3]>,
    face_alive: Vec<bool>,
    /// The faces at each vertex; the order is part of the result (relaxation sums over it).
    vertex_faces: Vec<Vec<u32>>,
    vertex_alive: Vec<bool>,
    n_alive: usize,
}

/// Marks for deduplicating a vertex ring without allocating: a vertex is in the current ring when
/// its mark equals the current stamp.
pub struct RingMarks {
    mark: Vec<u32>,
    stamp: u32,
}

impl RingMarks {
    pub(crate) fn new(n: usize) -> Self {
        Self { mark: vec![0; n], stamp: 0 }
    }

    fn next_stamp(&mut self) -> u32 {
        if self.stamp == u32::MAX {
            self.mark.iter_mut().for_each(|m| *m = 0);
            self.stamp = 0;
        }
        self.stamp += 1;
        self.stamp
    }

    /// Whether `k` is in the ring filled last.
    pub(crate) fn contains(&self, k: u32) -> bool {
        self.mark[k as usize] == self.stamp
    }
}

impl EditMesh {
    /// The mesh of `faces` over `pos`; vertices no face uses are dead from the start.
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

    /// Number of vertices, dead ones included.
    pub(crate) fn n_vertices(&self) -> usize {
        self.pos.len()
    }

    /// Number of live vertices.
    pub(crate) fn n_alive(&self) -> usize {
        self.n_alive
    }

    pub(crate) fn is_alive(&self, v: u32) -> bool {
        self.vertex_alive[v as usize]
    }

    pub(crate) fn is_face_alive(&self, f: usize) -> bool {
        self.face_alive[f]
    }

    /// The live faces at `v`.
    pub(crate) fn faces_of(&self, v: u32) -> &[u32] {
        &self.vertex_faces[v as usize]
    }

    /// Unique neighbours of `v`, ascending.
    pub(crate) fn neighbors(&self, v: u32) -> Vec<u32> {
        let mut out: Vec<u32> =
            self.vertex_faces[v as usize].iter().flat_map(|&f| self.faces[f as usize]).filter(|&k| k != v).collect();
        out.sort_unstable();
        out.dedup();
        out
    }

    /// Unique neighbours of `v` in face order into `out`, recorded in `marks` (no allocation).
    pub(crate) fn neighbors_into(&self, v: u32, marks: &mut RingMarks, out: &mut Vec<u32>) {
        out.clear();
        let stamp = marks.next_stamp();
        for &f in &self.vertex_faces[v as usize] {
            for &k in &self.faces[f as usize] {
                if k != v && marks.mark[k as usize] != stamp {
                    marks.mark[k as usize] = stamp;
                    out.push(k);
                }
            }
        }
    }

    /// Faces containing both `a` and `b`, in the order of `a`'s faces.
    pub(crate) fn edge_faces(&self, a: u32, b: u32) -> Vec<u32> {
        self.vertex_faces[a as usize].iter().copied().filter(|&f| self.faces[f as usize].contains(&b)).collect()
    }

    /// The corner of face `f` that is neither `a` nor `b`.
    pub(crate) fn third(&self, f: u32, a: u32, b: u32) -> u32 {
        self.faces[f as usize].iter().copied().find(|&k| k != a && k != b).unwrap_or(a)
    }

    /// Collapses edge `(keep, remove)`: its faces die, `remove`'s other faces move to `keep`, and
    /// `keep` is placed at `at`. The caller has checked that the collapse is legal.
    pub(crate) fn collapse_edge(&mut self, keep: u32, remove: u32, at: Vec3) {
        let ef = self.edge_faces(keep, remove);
        for &f in &ef {
            self.face_alive[f as usize] = false;
        }
        let moved: Vec<u32> = std::mem::take(&mut self.vertex_faces[remove as usize]);
        for f in moved {
            if !self.face_alive[f as usize] {
                continue;
            }
            for k in self.faces[f as usize].iter_mut() {
                if *k == remove {
                    *k = keep;
                }
            }
            self.vertex_faces[keep as usize].push(f);
        }
        for &f in &ef {
            let o = self.third(f, keep, remove);
            self.vertex_faces[o as usize].retain(|g| !ef.contains(g));
        }
        self.vertex_faces[keep as usize].retain(|f| !ef.contains(f));
        self.vertex_alive[remove as usize] = false;
        self.n_alive -= 1;
        self.pos[keep as usize] = at;
    }

    /// One pass of Delaunay flips over all edges of nearly flat quads; returns the number of flips.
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
                let n_old = triangle_cross(&pa, &pb, &pc) + triangle_cross(&pb, &pa, &pd);
                let n1 = triangle_cross(&pa, &pd, &pc);
                let n2 = triangle_cross(&pd, &pb, &pc);
                // Only nearly flat quads: a flip across a ridge would change the shape.
                let (l1, l2) = (n1.norm(), n2.norm());
                if l1 == 0.0
                    || l2 == 0.0
                    || n1.dot(&n2) < 0.8 * l1 * l2
                    || n1.dot(&n_old) <= 0.0
                    || n2.dot(&n_old) <= 0.0
                {
                    continue;
                }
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

    /// One Jacobi step of tangential relaxation toward the 1-ring centroid, then `project`.
    /// A vertex whose move would fold an incident face, or make an already thin one thinner, keeps
    /// its position.
    pub fn relax(&mut self, lambda: f64, project: impl Fn(&Vec3) -> Vec3 + Sync) {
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
                    n += triangle_cross(&self.pos[t[0] as usize], &self.pos[t[1] as usize], &self.pos[t[2] as usize]);
                }
                let n = n.try_normalize(1e-300)?;
                let d = c - self.pos[v];
                let p = self.pos[v] + (d - n * n.dot(&d)) * lambda;
                Some(project(&p))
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
                let n0 = triangle_cross(&o[0], &o[1], &o[2]);
                let p: [Vec3; 3] = std::array::from_fn(|c| self.pos[t[c] as usize]);
                let n1 = triangle_cross(&p[0], &p[1], &p[2]);
                let thin = triangle_min_angle(&p[0], &p[1], &p[2]);
                if n0.dot(&n1) <= 0.0 || (thin < 2f64.to_radians() && thin < triangle_min_angle(&o[0], &o[1], &o[2])) {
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

    /// The live vertices, ascending input indices.
    pub(crate) fn live_vertices(&self) -> Vec<u32> {
        (0..self.vertex_alive.len()).filter(|&i| self.vertex_alive[i]).map(|i| i as u32).collect()
    }

    /// The live faces in input order, in input numbering.
    pub(crate) fn live_faces(&self) -> Vec<[u32; 3]> {
        self.faces.iter().zip(&self.face_alive).filter(|(_, &a)| a).map(|(t, _)| *t).collect()
    }

    /// Compacts live vertices and faces into plain arrays (order preserved).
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

/// Keeps only the largest face-connected component (ties: the lowest label), compacted.
pub fn keep_largest_component(pos: Vec<Vec3>, faces: Vec<[u32; 3]>) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mesh = match Mesh::new(pos.clone(), faces.clone()) {
        Ok(m) => m,
        Err(_) => return (pos, faces),
    };
    let topo = Topology::of(&mesh);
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

//! The edge-collapse engine: per-vertex face lists updated in place, a min-heap of directed
//! collapses with lazy deletion (entries carry the versions of both endpoints), the link condition
//! and the face-flip test.
//!
//! A collapse `u → v` deletes `u` and the (one or two) faces on the edge, and rewires `u`'s other
//! faces to `v`. `v` keeps its input position, so every surviving vertex is an input vertex.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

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

/// One candidate collapse `from → to`, valid while both endpoints carry the stored versions.
#[derive(Debug, Clone, Copy)]
struct Entry {
    key: f64,
    from: u32,
    to: u32,
    ver_from: u32,
    ver_to: u32,
    /// True for the costlier direction, queued only after the cheaper one failed the geometry test.
    fallback: bool,
}

impl PartialEq for Entry {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Entry {}
impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Entry {
    /// Reversed so that `BinaryHeap` (a max-heap) pops the cheapest entry; ties by index keep the
    /// order independent of heap internals.
    fn cmp(&self, other: &Self) -> Ordering {
        other.key.total_cmp(&self.key).then_with(|| other.from.cmp(&self.from)).then_with(|| other.to.cmp(&self.to))
    }
}

/// Mutable decimation state over the input's vertex numbering.
pub(super) struct Collapser {
    pos: Vec<Vec3>,
    /// Unit area-weighted normals of the input surface at each vertex (orientation reference).
    ref_normal: Vec<Vec3>,
    faces: Vec<[u32; 3]>,
    face_alive: Vec<bool>,
    vertex_faces: Vec<Vec<u32>>,
    alive: Vec<bool>,
    version: Vec<u32>,
    quadric: Vec<Quadric>,
    component: Vec<u32>,
    component_size: Vec<u32>,
    component_min: Vec<u32>,
    n_alive: usize,
    heap: BinaryHeap<Entry>,
    mark_a: Vec<u32>,
    mark_b: Vec<u32>,
    stamp: u32,
    ring_a: Vec<u32>,
    ring_b: Vec<u32>,
    params: Params,
}

/// How the run ended when the target was not met.
pub(super) struct Exhausted {
    pub reached: usize,
}

impl Collapser {
    /// Sets up the state. `alive[i]` is false for vertices no face uses; `component[i]` labels the
    /// face-connected component, `component_closed[c]` says whether it has no boundary.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        pos: Vec<Vec3>,
        ref_normal: Vec<Vec3>,
        faces: Vec<[u32; 3]>,
        alive: Vec<bool>,
        quadric: Vec<Quadric>,
        component: Vec<u32>,
        component_closed: &[bool],
        params: Params,
    ) -> Self {
        let n = pos.len();
        let mut degree = vec![0u32; n];
        for t in &faces {
            for &k in t {
                degree[k as usize] += 1;
            }
        }
        let mut vertex_faces: Vec<Vec<u32>> = degree.iter().map(|&d| Vec::with_capacity(d as usize + 4)).collect();
        for (f, t) in faces.iter().enumerate() {
            for &k in t {
                vertex_faces[k as usize].push(f as u32);
            }
        }
        let mut component_size = vec![0u32; component_closed.len()];
        for i in 0..n {
            if alive[i] {
                component_size[component[i] as usize] += 1;
            }
        }
        // A closed component stops at a tetrahedron, an open one at a single triangle.
        let component_min = component_closed.iter().map(|&c| if c { 4 } else { 3 }).collect();
        let n_alive = alive.iter().filter(|&&a| a).count();
        let n_faces = faces.len();
        Self {
            pos,
            ref_normal,
            faces,
            face_alive: vec![true; n_faces],
            vertex_faces,
            alive,
            version: vec![0; n],
            quadric,
            component,
            component_size,
            component_min,
            n_alive,
            heap: BinaryHeap::with_capacity(6 * n),
            mark_a: vec![0; n],
            mark_b: vec![0; n],
            stamp: 0,
            ring_a: Vec::with_capacity(32),
            ring_b: Vec::with_capacity(32),
            params,
        }
    }

    /// Collapses until `target` vertices remain. When every remaining candidate is illegal the
    /// heap is rebuilt once (an edge rejected earlier may have become legal after its neighbours
    /// changed); a rebuilt heap that yields no collapse ends the run.
    pub fn run(&mut self, target: usize) -> Result<(), Exhausted> {
        self.fill();
        let mut progress = false;
        while self.n_alive > target {
            let Some(e) = self.heap.pop() else {
                if !progress {
                    return Err(Exhausted { reached: self.n_alive });
                }
                progress = false;
                self.fill();
                continue;
            };
            let (u, v) = (e.from as usize, e.to as usize);
            if !self.alive[u] || !self.alive[v] || self.version[u] != e.ver_from || self.version[v] != e.ver_to {
                continue;
            }
            if !self.topology_allows(u, v) {
                continue;
            }
            if !self.geometry_allows(u, v) {
                // The link condition is symmetric, the flip test is not: try the other endpoint.
                if !e.fallback {
                    let key = self.key(u, v, u);
                    self.heap.push(Entry {
                        key,
                        from: e.to,
                        to: e.from,
                        ver_from: e.ver_to,
                        ver_to: e.ver_from,
                        fallback: true,
                    });
                }
                continue;
            }
            self.collapse(u, v);
            progress = true;
        }
        Ok(())
    }

    /// Surviving vertices (ascending input indices) and faces in input order, still in input numbering.
    pub fn into_result(self) -> (Vec<u32>, Vec<[u32; 3]>) {
        let samples = (0..self.alive.len()).filter(|&i| self.alive[i]).map(|i| i as u32).collect();
        let faces = self.faces.iter().zip(&self.face_alive).filter(|(_, &a)| a).map(|(t, _)| *t).collect();
        (samples, faces)
    }

    fn fill(&mut self) {
        self.heap.clear();
        for a in 0..self.alive.len() {
            if !self.alive[a] {
                continue;
            }
            let mut ring = std::mem::take(&mut self.ring_a);
            let s = self.next_stamp();
            neighbors_into(&self.vertex_faces[a], &self.faces, a as u32, &mut self.mark_a, s, &mut ring);
            for &b in &ring {
                if (b as usize) > a {
                    self.push_edge(a, b as usize);
                }
            }
            self.ring_a = ring;
        }
    }

    /// Heap key of collapsing edge `(a, b)` onto its endpoint `keep`: `(Q_a + Q_b)(p_keep)`,
    /// floored and perturbed by the edge's noise.
    fn key(&self, a: usize, b: usize, keep: usize) -> f64 {
        let q = self.quadric[a].sum(&self.quadric[b]);
        (q.eval(&self.pos[keep]) + self.params.cost_floor) * self.noise(a, b)
    }

    fn noise(&self, a: usize, b: usize) -> f64 {
        if self.params.randomize > 0.0 {
            (self.params.randomize * edge_noise(self.params.salt, a as u32, b as u32)).exp()
        } else {
            1.0
        }
    }

    /// Queues edge `(a, b)` in its cheaper direction (ties keep the lower index); the other
    /// direction is queued only if this one fails the flip test.
    fn push_edge(&mut self, a: usize, b: usize) {
        let q = self.quadric[a].sum(&self.quadric[b]);
        let (to_b, to_a) = (q.eval(&self.pos[b]), q.eval(&self.pos[a]));
        let (from, to, cost) = if to_a < to_b || (to_a == to_b && a < b) { (b, a, to_a) } else { (a, b, to_b) };
        let key = (cost + self.params.cost_floor) * self.noise(a, b);
        self.heap.push(Entry {
            key,
            from: from as u32,
            to: to as u32,
            ver_from: self.version[from],
            ver_to: self.version[to],
            fallback: false,
        });
    }

    fn next_stamp(&mut self) -> u32 {
        if self.stamp == u32::MAX {
            self.mark_a.iter_mut().for_each(|m| *m = 0);
            self.mark_b.iter_mut().for_each(|m| *m = 0);
            self.stamp = 0;
        }
        self.stamp += 1;
        self.stamp
    }

    /// Link condition (with a virtual vertex joined to every boundary vertex, so boundary loops
    /// are neither merged nor closed) plus the per-component minimum size.
    fn topology_allows(&mut self, u: usize, v: usize) -> bool {
        let c = self.component[u] as usize;
        if self.component_size[c] <= self.component_min[c] {
            return false;
        }
        let mut ring_a = std::mem::take(&mut self.ring_a);
        let mut ring_b = std::mem::take(&mut self.ring_b);
        let sa = self.next_stamp();
        neighbors_into(&self.vertex_faces[u], &self.faces, u as u32, &mut self.mark_a, sa, &mut ring_a);
        let sb = self.next_stamp();
        neighbors_into(&self.vertex_faces[v], &self.faces, v as u32, &mut self.mark_b, sb, &mut ring_b);
        let common = ring_b.iter().filter(|&&w| self.mark_a[w as usize] == sa).count();
        // In a manifold fan an interior vertex has as many neighbours as faces, a boundary one more.
        let u_boundary = ring_a.len() > self.vertex_faces[u].len();
        let v_boundary = ring_b.len() > self.vertex_faces[v].len();
        self.ring_a = ring_a;
        self.ring_b = ring_b;
        let edge_faces = self.vertex_faces[u].iter().filter(|&&f| self.faces[f as usize].contains(&(v as u32))).count();
        let expected = edge_faces + usize::from(edge_faces == 1);
        let got = common + usize::from(u_boundary && v_boundary);
        got == expected
    }

    /// Rejects the collapse when a face that survives it would turn by more than the allowed angle,
    /// become degenerate, or face away from the input surface at its corners.
    fn geometry_allows(&self, u: usize, v: usize) -> bool {
        let (uu, vv) = (u as u32, v as u32);
        let pv = self.pos[v];
        for &f in &self.vertex_faces[u] {
            let t = self.faces[f as usize];
            if t.contains(&vv) {
                continue;
            }
            let p = [self.pos[t[0] as usize], self.pos[t[1] as usize], self.pos[t[2] as usize]];
            let old = (p[1] - p[0]).cross(&(p[2] - p[0]));
            let mut q = p;
            for k in 0..3 {
                if t[k] == uu {
                    q[k] = pv;
                }
            }
            let e0 = q[1] - q[0];
            let e1 = q[2] - q[0];
            let new = e0.cross(&e1);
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
                t.iter().map(|&k| if k == uu { self.ref_normal[v] } else { self.ref_normal[k as usize] }).sum();
            // A margin, not `> 0`: faces standing on edge to the surface (e.g. slivers along a
            // great circle of a sphere) otherwise pass or fail on rounding alone.
            if new.dot(&corner_normal) <= MIN_REFERENCE_COS * new_len * corner_normal.norm() {
                return false;
            }
        }
        true
    }

    fn collapse(&mut self, u: usize, v: usize) {
        let (uu, vv) = (u as u32, v as u32);
        let mut u_faces = std::mem::take(&mut self.vertex_faces[u]);
        for &f in &u_faces {
            let t = &mut self.faces[f as usize];
            if t.contains(&vv) {
                self.face_alive[f as usize] = false;
                let t = *t;
                for &c in &t {
                    if c != uu {
                        let list = &mut self.vertex_faces[c as usize];
                        if let Some(pos) = list.iter().position(|&g| g == f) {
                            list.swap_remove(pos);
                        }
                    }
                }
            } else {
                for k in t.iter_mut() {
                    if *k == uu {
                        *k = vv;
                    }
                }
                self.vertex_faces[v].push(f);
            }
        }
        u_faces.clear();
        self.vertex_faces[u] = u_faces;
        self.alive[u] = false;
        self.n_alive -= 1;
        self.component_size[self.component[u] as usize] -= 1;
        let qu = self.quadric[u];
        self.quadric[v].add_assign(&qu);
        self.version[v] = self.version[v].wrapping_add(1);

        let mut ring = std::mem::take(&mut self.ring_a);
        let s = self.next_stamp();
        neighbors_into(&self.vertex_faces[v], &self.faces, vv, &mut self.mark_a, s, &mut ring);
        for &w in &ring {
            self.push_edge(v, w as usize);
        }
        self.ring_a = ring;
    }
}

/// Unique neighbours of `x` (the other corners of its faces), using `mark`/`stamp` to deduplicate.
fn neighbors_into(vertex_faces: &[u32], faces: &[[u32; 3]], x: u32, mark: &mut [u32], stamp: u32, out: &mut Vec<u32>) {
    out.clear();
    for &f in vertex_faces {
        for &k in &faces[f as usize] {
            if k != x && mark[k as usize] != stamp {
                mark[k as usize] = stamp;
                out.push(k);
            }
        }
    }
}

/// A value uniform in `[-√3, √3]` (unit variance) fixed by the salt and the unordered edge.
fn edge_noise(salt: u64, a: u32, b: u32) -> f64 {
    let (lo, hi) = (a.min(b) as u64, a.max(b) as u64);
    let h = splitmix64(salt ^ splitmix64((lo << 32) | hi));
    let unit = (h >> 11) as f64 / (1u64 << 53) as f64;
    (2.0 * unit - 1.0) * 3f64.sqrt()
}

/// SplitMix64 finaliser (Steele et al. 2014): a bijective 64-bit mixer.
pub(super) fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heap_pops_cheapest_then_lowest_index() {
        let e = |key, from, to| Entry { key, from, to, ver_from: 0, ver_to: 0, fallback: false };
        let mut h = BinaryHeap::new();
        for x in [e(3.0, 0, 1), e(1.0, 5, 6), e(1.0, 2, 9), e(0.5, 7, 8)] {
            h.push(x);
        }
        let order: Vec<(u32, u32)> = std::iter::from_fn(|| h.pop()).map(|x| (x.from, x.to)).collect();
        assert_eq!(order, vec![(7, 8), (2, 9), (5, 6), (0, 1)]);
    }

    #[test]
    fn edge_noise_is_symmetric_salted_and_unit_variance() {
        assert_eq!(edge_noise(1, 3, 9), edge_noise(1, 9, 3));
        assert_ne!(edge_noise(1, 3, 9), edge_noise(2, 3, 9));
        let z: Vec<f64> = (0..20000u32).map(|i| edge_noise(42, i, i + 1)).collect();
        let mean = z.iter().sum::<f64>() / z.len() as f64;
        let var = z.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / z.len() as f64;
        assert!(mean.abs() < 0.03, "mean {mean}");
        assert!((var - 1.0).abs() < 0.03, "variance {var}");
        assert!(z.iter().all(|x| x.abs() <= 3f64.sqrt()));
    }
}

//! The dense all-pairs geodesic matrix.

/// Entries above this are replaced on load by the official data loader (spec §1.4).
pub const LOADER_CLAMP_LIMIT: f32 = 1e2;
/// What the official loader puts in their place (≈ twice a normalised human's diameter).
pub const LOADER_CLAMP_VALUE: f32 = 2.0;

/// A dense `(n, n)` matrix of geodesic distances, row-major f32 (the official files store
/// `single`). `+inf` marks pairs in different components.
#[derive(Debug, Clone, PartialEq)]
pub struct DistanceMatrix {
    /// Number of vertices (rows = columns).
    pub n: usize,
    /// `n * n` entries, row-major: entry `(i, j)` at `i * n + j`.
    pub data: Vec<f32>,
}

impl DistanceMatrix {
    /// Entry `(i, j)`. Panics if out of range (an internal indexing error, like slice indexing).
    #[inline]
    pub fn get(&self, i: usize, j: usize) -> f32 {
        self.data[i * self.n + j]
    }

    /// Row `i`, `(n)`.
    pub fn row(&self, i: usize) -> &[f32] {
        &self.data[i * self.n..(i + 1) * self.n]
    }

    /// The official loader rule: entries `> 1e2` (infinities of disconnected pairs) become 2.
    pub fn clamped(&self) -> Self {
        let data = self.data.iter().map(|&d| if d > LOADER_CLAMP_LIMIT { LOADER_CLAMP_VALUE } else { d }).collect();
        Self { n: self.n, data }
    }

    /// The matrix restricted to the listed vertices, `D[idx][:, idx]` (`idx.len()` square): how a
    /// remeshed shape gets its geodesics from the full sub-mesh matrix (spec §1.5). Returns `None`
    /// if an index is out of range.
    pub fn restrict(&self, idx: &[u32]) -> Option<Self> {
        if idx.iter().any(|&i| i as usize >= self.n) {
            return None;
        }
        let m = idx.len();
        let mut data = Vec::with_capacity(m * m);
        for &i in idx {
            let row = self.row(i as usize);
            data.extend(idx.iter().map(|&j| row[j as usize]));
        }
        Some(Self { n: m, data })
    }

    /// Largest finite entry (0 for an empty matrix or one with no finite entry).
    pub fn max_finite(&self) -> f32 {
        self.data.iter().copied().filter(|d| d.is_finite()).fold(0.0, f32::max)
    }

    /// D ← ½(D + Dᵀ) (averaged in f64), diagonal set to 0.
    pub fn symmetrize(&mut self) {
        let n = self.n;
        for i in 0..n {
            self.data[i * n + i] = 0.0;
            for j in i + 1..n {
                let (a, b) = (self.data[i * n + j], self.data[j * n + i]);
                let m = if a.is_infinite() || b.is_infinite() {
                    f32::INFINITY
                } else {
                    (0.5 * (a as f64 + b as f64)) as f32
                };
                self.data[i * n + j] = m;
                self.data[j * n + i] = m;
            }
        }
    }
}

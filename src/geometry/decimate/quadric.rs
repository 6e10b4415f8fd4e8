//! Symmetric 4×4 error quadrics (Garland & Heckbert 1997) stored as their 10 upper-triangle entries.

use crate::math::Vec3;

/// The quadric `Q = Σ w · [n; d][n; d]ᵀ` of weighted planes `n·x + d = 0`; `Q(p) = [p; 1]ᵀ Q [p; 1]`
/// is the weighted sum of squared distances of `p` to the planes (units: weight × length²).
///
/// Entries, row-major upper triangle: `[a00, a01, a02, a03, a11, a12, a13, a22, a23, a33]`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Quadric(pub [f64; 10]);

impl Quadric {
    /// The quadric of one plane with unit normal `n` through point `p`, scaled by `weight`.
    pub fn plane(n: Vec3, p: Vec3, weight: f64) -> Self {
        let d = -n.dot(&p);
        let (a, b, c) = (n.x, n.y, n.z);
        let w = weight;
        Self([
            w * a * a,
            w * a * b,
            w * a * c,
            w * a * d,
            w * b * b,
            w * b * c,
            w * b * d,
            w * c * c,
            w * c * d,
            w * d * d,
        ])
    }

    /// Adds `other` in place.
    pub fn add_assign(&mut self, other: &Quadric) {
        for (s, o) in self.0.iter_mut().zip(other.0.iter()) {
            *s += o;
        }
    }

    /// The sum of two quadrics.
    pub fn sum(&self, other: &Quadric) -> Quadric {
        let mut q = *self;
        q.add_assign(other);
        q
    }

    /// `[p; 1]ᵀ Q [p; 1]`, clamped at 0 (rounding can make it slightly negative).
    pub fn eval(&self, p: &Vec3) -> f64 {
        let q = &self.0;
        let (x, y, z) = (p.x, p.y, p.z);
        let v = q[0] * x * x
            + 2.0 * q[1] * x * y
            + 2.0 * q[2] * x * z
            + 2.0 * q[3] * x
            + q[4] * y * y
            + 2.0 * q[5] * y * z
            + 2.0 * q[6] * y
            + q[7] * z * z
            + 2.0 * q[8] * z
            + q[9];
        v.max(0.0)
    }
}

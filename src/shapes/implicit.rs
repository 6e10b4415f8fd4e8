//! The rest-pose surface as an implicit function: a smooth union of signed-distance-like
//! primitives (rounded cones along bones, ellipsoids for body masses), negative inside.
//! Units are metres.

use crate::math::Vec3;

/// One solid primitive of a figure.
#[derive(Debug, Clone, PartialEq)]
pub enum Primitive {
    /// Rounded cone between `a` and `b` whose radius goes linearly from `ra` to `rb`.
    Capsule {
        /// First end (usually the proximal joint).
        a: Vec3,
        /// Second end.
        b: Vec3,
        /// Radius at `a`.
        ra: f64,
        /// Radius at `b`.
        rb: f64,
    },
    /// Axis-aligned ellipsoid.
    Ellipsoid {
        /// Centre.
        center: Vec3,
        /// Semi-axes along x, y, z.
        radii: Vec3,
    },
}

impl Primitive {
    /// Signed distance (exact for spheres and cylinders, a close bound elsewhere), metres.
    pub fn sdf(&self, p: &Vec3) -> f64 {
        match self {
            Primitive::Capsule { a, b, ra, rb } => {
                let ba = b - a;
                let t = ((p - a).dot(&ba) / ba.norm_squared()).clamp(0.0, 1.0);
                (p - (a + ba * t)).norm() - (ra + (rb - ra) * t)
            }
            Primitive::Ellipsoid { center, radii } => {
                // Inigo Quilez's bound: k0 (k0 − 1) / k1 is smooth and has unit gradient on the surface.
                let q = p - center;
                let k0 = q.component_div(radii).norm();
                let k1 = q.component_div(&radii.component_mul(radii)).norm();
                if k1 == 0.0 {
                    -radii.min()
                } else {
                    k0 * (k0 - 1.0) / k1
                }
            }
        }
    }

    /// Axis-aligned bounds `(min, max)` of the solid.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        match self {
            Primitive::Capsule { a, b, ra, rb } => {
                let r = Vec3::repeat(ra.max(*rb));
                (a.inf(b) - r, a.sup(b) + r)
            }
            Primitive::Ellipsoid { center, radii } => (center - radii, center + radii),
        }
    }
}

/// A primitive carried by one joint of the skeleton (it moves with that joint's transform).
#[derive(Debug, Clone, PartialEq)]
pub struct Part {
    /// The solid.
    pub primitive: Primitive,
    /// Index of the joint whose transform moves it.
    pub joint: usize,
}

/// Smooth union of parts: `value(p) < 0` inside the figure.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// Parts, unioned in this order.
    pub parts: Vec<Part>,
    /// Blend radius of the polynomial smooth minimum, metres (0 = hard union).
    pub blend: f64,
}

/// Polynomial smooth minimum (Quilez): equals `min(a, b)` when `|a − b| ≥ k`.
pub fn smooth_min(a: f64, b: f64, k: f64) -> f64 {
    if k <= 0.0 {
        return a.min(b);
    }
    let h = (k - (a - b).abs()).max(0.0) / k;
    a.min(b) - h * h * k * 0.25
}

impl Body {
    /// Implicit value at `p` (≈ signed distance near the surface), metres.
    pub fn value(&self, p: &Vec3) -> f64 {
        let mut acc = f64::INFINITY;
        for part in &self.parts {
            let d = part.primitive.sdf(p);
            acc = if acc.is_finite() { smooth_min(acc, d, self.blend) } else { d };
        }
        acc
    }

    /// Central-difference gradient with step `h` (metres).
    pub fn gradient(&self, p: &Vec3, h: f64) -> Vec3 {
        let mut g = Vec3::zeros();
        for k in 0..3 {
            let mut e = Vec3::zeros();
            e[k] = h;
            g[k] = (self.value(&(p + e)) - self.value(&(p - e))) / (2.0 * h);
        }
        g
    }

    /// Moves `p` onto the zero level set by a few Newton steps along the gradient (central
    /// differences with step `h`, metres).
    pub fn project(&self, p: &Vec3, h: f64) -> Vec3 {
        let mut q = *p;
        for _ in 0..6 {
            let v = self.value(&q);
            let g = self.gradient(&q, h);
            let g2 = g.norm_squared();
            if g2 < 1e-12 {
                break;
            }
            let step = g * (v / g2);
            // The function is distance-like (|∇f| ≈ 1 near the surface), so a Newton step much longer
            // than |f| means a vanishing gradient (a crease): cap it.
            let len = step.norm();
            let cap = 2.0 * v.abs();
            q -= if len > cap { step * (cap / len) } else { step };
            if v.abs() < 1e-9 {
                break;
            }
        }
        q
    }

    /// Bounds `(min, max)` of all parts.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        let mut lo = Vec3::repeat(f64::INFINITY);
        let mut hi = Vec3::repeat(f64::NEG_INFINITY);
        for part in &self.parts {
            let (a, b) = part.primitive.bounds();
            lo = lo.inf(&a);
            hi = hi.sup(&b);
        }
        (lo, hi)
    }
}

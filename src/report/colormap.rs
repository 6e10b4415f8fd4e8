//! Colours: an 8-bit RGB type, the viridis colour map (perceptually uniform, colour-blind safe)
//! and a qualitative palette for methods.

/// An 8-bit sRGB colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rgb(pub u8, pub u8, pub u8);

impl Rgb {
    /// `#rrggbb`.
    pub fn hex(self) -> String {
        format!("#{:02x}{:02x}{:02x}", self.0, self.1, self.2)
    }
    /// Each channel × `f` (clamped to [0, 1]), for shading.
    pub fn scaled(self, f: f64) -> Self {
        let f = f.clamp(0.0, 1.0);
        let s = |c: u8| (c as f64 * f).round() as u8;
        Rgb(s(self.0), s(self.1), s(self.2))
    }
}

/// Viridis at 9 evenly spaced stops (matplotlib's table), interpolated linearly.
const VIRIDIS: [Rgb; 9] = [
    Rgb(0x44, 0x01, 0x54),
    Rgb(0x47, 0x2d, 0x7b),
    Rgb(0x3b, 0x52, 0x8b),
    Rgb(0x2c, 0x72, 0x8e),
    Rgb(0x21, 0x91, 0x8c),
    Rgb(0x28, 0xae, 0x80),
    Rgb(0x5e, 0xc9, 0x62),
    Rgb(0xad, 0xdc, 0x30),
    Rgb(0xfd, 0xe7, 0x25),
];

/// Viridis at `x` ∈ [0, 1] (clamped; NaN gives the low end).
pub fn viridis(x: f64) -> Rgb {
    let x = if x.is_nan() { 0.0 } else { x.clamp(0.0, 1.0) };
    let pos = x * (VIRIDIS.len() - 1) as f64;
    let i = (pos.floor() as usize).min(VIRIDIS.len() - 2);
    let f = pos - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    let l = |p: u8, q: u8| (p as f64 + (q as f64 - p as f64) * f).round() as u8;
    Rgb(l(a.0, b.0), l(a.1, b.1), l(a.2, b.2))
}

/// The viridis stops as (offset, colour) for an SVG gradient.
pub fn viridis_stops() -> Vec<(f64, Rgb)> {
    VIRIDIS.iter().enumerate().map(|(i, &c)| (i as f64 / (VIRIDIS.len() - 1) as f64, c)).collect()
}

/// A qualitative palette (Okabe–Ito), cycled for methods.
pub fn method_color(i: usize) -> Rgb {
    const P: [Rgb; 8] = [
        Rgb(0x00, 0x72, 0xb2),
        Rgb(0xd5, 0x5e, 0x00),
        Rgb(0x00, 0x9e, 0x73),
        Rgb(0xcc, 0x79, 0xa7),
        Rgb(0xe6, 0x9f, 0x00),
        Rgb(0x56, 0xb4, 0xe9),
        Rgb(0x00, 0x00, 0x00),
        Rgb(0xf0, 0xe4, 0x42),
    ];
    P[i % P.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ends_and_hex() {
        assert_eq!(viridis(0.0), VIRIDIS[0]);
        assert_eq!(viridis(1.0), VIRIDIS[8]);
        assert_eq!(viridis(2.0), VIRIDIS[8]);
        assert_eq!(viridis(f64::NAN), VIRIDIS[0]);
        assert_eq!(Rgb(255, 0, 16).hex(), "#ff0010");
        assert_eq!(Rgb(200, 100, 0).scaled(0.5), Rgb(100, 50, 0));
    }
}

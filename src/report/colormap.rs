//! Colours for the SVG report: an 8-bit RGB type, viridis (from `crate::render::colormap`)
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

/// Viridis at `x` ∈ [0, 1] (clamped; NaN gives the low end): the renderer's colour map, so SVG
/// heat maps and PNG renders share one definition.
pub fn viridis(x: f64) -> Rgb {
    let [r, g, b] = crate::render::colormap::viridis(x);
    Rgb(r, g, b)
}

/// Viridis at nine evenly spaced offsets as (offset, colour), for an SVG gradient.
pub fn viridis_stops() -> Vec<(f64, Rgb)> {
    (0..9).map(|i| i as f64 / 8.0).map(|t| (t, viridis(t))).collect()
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

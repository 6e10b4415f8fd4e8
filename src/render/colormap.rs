//! Colormaps for per-vertex scalar fields (heat maps of errors, distances) and their legend.

use super::Image;

/// Clamps `t` to `[0, 1]` (NaN maps to 0).
fn unit(t: f64) -> f64 {
    if t.is_nan() {
        0.0
    } else {
        t.clamp(0.0, 1.0)
    }
}

fn to_u8(x: f64) -> u8 {
    (unit(x) * 255.0).round() as u8
}

/// Google's Turbo colormap (Mikhailov 2019, Apache-2.0), piecewise linear through 17 samples of
/// its 256-entry table (max deviation from the table 6/255): dark blue at 0, green near 0.5, dark
/// red at 1. `t` is clamped to `[0, 1]`.
pub fn turbo(t: f64) -> [u8; 3] {
    const STOPS: [[f64; 3]; 17] = [
        [0.1900, 0.0718, 0.2322],
        [0.2509, 0.2517, 0.6324],
        [0.2762, 0.4199, 0.8897],
        [0.2594, 0.5777, 0.9986],
        [0.1602, 0.7332, 0.9252],
        [0.0927, 0.8634, 0.7655],
        [0.1922, 0.9474, 0.5993],
        [0.4210, 0.9935, 0.3912],
        [0.6384, 0.9910, 0.2365],
        [0.7994, 0.9277, 0.2042],
        [0.9290, 0.8173, 0.2261],
        [0.9921, 0.6810, 0.2059],
        [0.9853, 0.5018, 0.1324],
        [0.9253, 0.3229, 0.0577],
        [0.8230, 0.1909, 0.0195],
        [0.6747, 0.0895, 0.0045],
        [0.4796, 0.0158, 0.0106],
    ];
    let c = piecewise(&STOPS, t);
    [to_u8(c[0]), to_u8(c[1]), to_u8(c[2])]
}

/// Linear interpolation through equally spaced stops over `[0, 1]`.
fn piecewise(stops: &[[f64; 3]], t: f64) -> [f64; 3] {
    let x = unit(t) * (stops.len() - 1) as f64;
    let i = (x.floor() as usize).min(stops.len() - 2);
    let f = x - i as f64;
    std::array::from_fn(|k| stops[i][k] + (stops[i + 1][k] - stops[i][k]) * f)
}

/// Matplotlib's viridis, piecewise linear through nine samples of the original table.
pub fn viridis(t: f64) -> [u8; 3] {
    const STOPS: [[f64; 3]; 9] = [
        [68.0, 1.0, 84.0],
        [71.0, 44.0, 122.0],
        [59.0, 81.0, 139.0],
        [44.0, 113.0, 142.0],
        [33.0, 144.0, 141.0],
        [39.0, 173.0, 129.0],
        [92.0, 200.0, 99.0],
        [170.0, 220.0, 50.0],
        [253.0, 231.0, 37.0],
    ];
    piecewise(&STOPS, t).map(|c| c.round().clamp(0.0, 255.0) as u8)
}

/// Maps values to colours with `cmap`, linearly from `lo` (→ 0) to `hi` (→ 1); with `hi <= lo`
/// every value maps to 0. Non-finite values map to 0.
pub fn map_values(values: &[f64], lo: f64, hi: f64, cmap: fn(f64) -> [u8; 3]) -> Vec<[u8; 3]> {
    let span = hi - lo;
    values.iter().map(|&x| cmap(if span > 0.0 && x.is_finite() { (x - lo) / span } else { 0.0 })).collect()
}

/// A horizontal colour bar (the legend of a heat map): `cmap(0)` in the leftmost column,
/// `cmap(1)` in the rightmost.
pub fn colorbar(width: u32, height: u32, cmap: fn(f64) -> [u8; 3]) -> Image {
    let mut img = Image::filled(width, height, [255, 255, 255]);
    for x in 0..width {
        let c = cmap(if width > 1 { x as f64 / (width - 1) as f64 } else { 0.0 });
        for y in 0..height {
            img.set_pixel(x, y, c);
        }
    }
    img
}

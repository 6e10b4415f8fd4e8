//! A small orthographic SVG mesh drawing: painter's algorithm (faces sorted far to near), one
//! flat-shaded polygon per face, colour per face. Self-contained text, for inlining into HTML.
//!
//! View: the camera looks along −z after a rotation of `yaw_deg` about the y axis (the datasets
//! are y-up), x to the right, y up on the page. Lambert shading from a fixed light over the
//! viewer's right shoulder.

use std::fmt::Write;

use crate::eval::sequence::MeshData;
use crate::math::Vec3;

use super::colormap::Rgb;

/// How to draw a mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshView {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Rotation about y before projecting, degrees.
    pub yaw_deg: f64,
    /// Skip faces turned away from the viewer (meshes with consistent outward orientation).
    pub cull_back_faces: bool,
    /// Fit the drawing to this box `[min, max]` of (x, y) view coordinates instead of the mesh's
    /// own (keeps several frames at one scale).
    pub frame: Option<([f64; 2], [f64; 2])>,
}

impl Default for MeshView {
    fn default() -> Self {
        Self { width: 240, height: 320, yaw_deg: 0.0, cull_back_faces: true, frame: None }
    }
}

/// Positions rotated into view coordinates.
pub fn view_positions(mesh: &MeshData, yaw_deg: f64) -> Vec<Vec3> {
    let (s, c) = yaw_deg.to_radians().sin_cos();
    mesh.vertices.iter().map(|v| Vec3::new(c * v[0] + s * v[2], v[1], -s * v[0] + c * v[2])).collect()
}

/// The (x, y) bounding box of view coordinates, `None` without vertices.
pub fn view_box(points: &[Vec3]) -> Option<([f64; 2], [f64; 2])> {
    let first = points.first()?;
    Some(points.iter().fold(([first.x, first.y], [first.x, first.y]), |(lo, hi), p| {
        ([lo[0].min(p.x), lo[1].min(p.y)], [hi[0].max(p.x), hi[1].max(p.y)])
    }))
}

/// Draws `mesh` with one colour per face, `(n_faces)`, as an `<svg>` element.
pub fn mesh_svg(mesh: &MeshData, face_colors: &[Rgb], view: &MeshView) -> String {
    let p = view_positions(mesh, view.yaw_deg);
    let (w, h) = (view.width as f64, view.height as f64);
    let mut out = String::new();
    let _ = write!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{}" height="{}" viewBox="0 0 {} {}" class="mesh">"#,
        view.width, view.height, view.width, view.height
    );
    let Some((lo, hi)) = view.frame.or_else(|| view_box(&p)) else {
        out.push_str("</svg>");
        return out;
    };
    let margin = 6.0;
    let span = ((hi[0] - lo[0]) / (w - 2.0 * margin)).max((hi[1] - lo[1]) / (h - 2.0 * margin));
    let scale = if span > 0.0 { 1.0 / span } else { 1.0 };
    let cx = 0.5 * (lo[0] + hi[0]);
    let cy = 0.5 * (lo[1] + hi[1]);
    let to_screen = |v: &Vec3| (0.5 * w + (v.x - cx) * scale, 0.5 * h - (v.y - cy) * scale);
    let light = Vec3::new(0.35, 0.45, 1.0).normalize();

    let mut order: Vec<(f64, usize, f64)> = Vec::with_capacity(mesh.faces.len());
    for (f, t) in mesh.faces.iter().enumerate() {
        let Some([a, b, c]) =
            t.iter().map(|&k| p.get(k as usize)).collect::<Option<Vec<_>>>().map(|v| [*v[0], *v[1], *v[2]])
        else {
            continue;
        };
        let n = (b - a).cross(&(c - a));
        let len = n.norm();
        if len == 0.0 || (view.cull_back_faces && n.z < 0.0) {
            continue;
        }
        let n = n / len;
        let shade = 0.3 + 0.7 * n.dot(&light).abs();
        order.push(((a.z + b.z + c.z) / 3.0, f, shade));
    }
    order.sort_by(|x, y| x.0.total_cmp(&y.0));
    out.push_str(r#"<g stroke-width="0.35" stroke-linejoin="round">"#);
    for (_, f, shade) in order {
        let t = mesh.faces[f];
        let col = face_colors.get(f).copied().unwrap_or(Rgb(180, 180, 180)).scaled(shade);
        let [(x0, y0), (x1, y1), (x2, y2)] = t.map(|k| to_screen(&p[k as usize]));
        let hex = col.hex();
        let _ =
            write!(out, r#"<path d="M{x0:.1} {y0:.1}L{x1:.1} {y1:.1}L{x2:.1} {y2:.1}Z" fill="{hex}" stroke="{hex}"/>"#);
    }
    out.push_str("</g></svg>");
    out
}

/// One colour for every face.
pub fn uniform_colors(mesh: &MeshData, c: Rgb) -> Vec<Rgb> {
    vec![c; mesh.faces.len()]
}

/// Face colours from per-vertex values (`None`: no value): the mean of a face's known corner
/// values through `colormap` over `[lo, hi]`; `missing` where no corner has a value.
pub fn face_colors_from_vertices(
    mesh: &MeshData,
    values: &[Option<f64>],
    lo: f64,
    hi: f64,
    colormap: impl Fn(f64) -> Rgb,
    missing: Rgb,
) -> Vec<Rgb> {
    mesh.faces
        .iter()
        .map(|t| {
            let known: Vec<f64> = t.iter().filter_map(|&k| values.get(k as usize).copied().flatten()).collect();
            if known.is_empty() {
                missing
            } else {
                let m = known.iter().sum::<f64>() / known.len() as f64;
                colormap(if hi > lo { (m - lo) / (hi - lo) } else { 0.0 })
            }
        })
        .collect()
}

//! Software rendering of meshes to images, for checks and reports: an orthographic camera fitted
//! to a bounding box, a z-buffer rasteriser, Lambert shading of per-vertex colours (heat maps) or
//! one flat colour, supersampled anti-aliasing, and PNG output.
//!
//! Depends on `mesh` and `geometry` only.

pub mod colormap;
#[doc(hidden)]
pub mod image;

use std::path::PathBuf;

use crate::geometry::{vertex_normals, NormalWeighting};
use crate::math::Vec3;
use crate::mesh::Mesh;

pub use image::Image;

/// Errors of the renderer.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// Per-vertex colours do not match the mesh.
    #[error("got {got} vertex colours for a mesh with {expected} vertices")]
    ColorCount {
        /// Vertices of the mesh.
        expected: usize,
        /// Colours given.
        got: usize,
    },
    /// Bad options (zero size, zero view direction, up parallel to the view).
    #[error("invalid render options: {0}")]
    InvalidOptions(String),
    /// PNG encoding failed.
    #[error("PNG encoding failed: {0}")]
    Png(String),
    /// Writing the image failed.
    #[error("cannot write {path}: {source}")]
    Io {
        /// Destination.
        path: PathBuf,
        /// Cause.
        #[source]
        source: std::io::Error,
    },
}

/// An orthographic camera: the direction it looks along and the world direction that appears up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Viewing direction (from the camera into the scene); need not be unit.
    pub view_dir: Vec3,
    /// Up direction on screen; must not be parallel to `view_dir`.
    pub up: Vec3,
}

impl Camera {
    /// Looking along −z with y up: a figure facing +z is seen from the front, one facing +x from
    /// its left side.
    pub fn front() -> Self {
        Self { view_dir: Vec3::new(0.0, 0.0, -1.0), up: Vec3::y() }
    }

    /// Orbit around the y axis: `azimuth_deg` turns the camera from the front (+z) toward +x,
    /// `elevation_deg` raises it above the horizon (looking down).
    pub fn orbit(azimuth_deg: f64, elevation_deg: f64) -> Self {
        let (a, e) = (azimuth_deg.to_radians(), elevation_deg.to_radians());
        let eye = Vec3::new(a.sin() * e.cos(), e.sin(), a.cos() * e.cos());
        Self { view_dir: -eye, up: Vec3::y() }
    }

    /// Orthonormal screen basis `(right, up, toward_viewer)`.
    fn basis(&self) -> Result<(Vec3, Vec3, Vec3), RenderError> {
        let f = self
            .view_dir
            .try_normalize(1e-12)
            .ok_or_else(|| RenderError::InvalidOptions("zero view direction".into()))?;
        let right = f
            .cross(&self.up)
            .try_normalize(1e-9)
            .ok_or_else(|| RenderError::InvalidOptions("camera up is parallel to the view direction".into()))?;
        let up = right.cross(&f);
        Ok((right, up, -f))
    }
}

/// How a render is framed and shaded.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderOptions {
    /// Output width, pixels.
    pub width: u32,
    /// Output height, pixels.
    pub height: u32,
    /// Camera.
    pub camera: Camera,
    /// Background colour.
    pub background: [u8; 3],
    /// Surface colour when no per-vertex colours are given.
    pub color: [u8; 3],
    /// Light direction in screen coordinates (x right, y up, z toward the viewer).
    pub light: Vec3,
    /// Ambient share of the shading, in `[0, 1]`.
    pub ambient: f64,
    /// Empty border around the fitted box, as a fraction of the image size.
    pub margin: f64,
    /// World box `(min, max)` to fit in the frame; `None` fits the mesh's own bounding box. Give
    /// the common box of all frames of a sequence so they share one framing.
    pub bounds: Option<(Vec3, Vec3)>,
    /// Supersampling factor per axis (1 = none).
    pub supersample: u32,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            width: 320,
            height: 320,
            camera: Camera::front(),
            background: [255, 255, 255],
            color: [170, 180, 200],
            light: Vec3::new(-0.4, 0.5, 1.0),
            ambient: 0.25,
            margin: 0.05,
            bounds: None,
            supersample: 2,
        }
    }
}

/// Axis-aligned box of several meshes (`None` when they have no vertices).
pub fn common_bounds(meshes: &[&Mesh]) -> Option<(Vec3, Vec3)> {
    let mut it = meshes.iter().flat_map(|m| m.vertices().iter());
    let first = *it.next()?;
    Some(it.fold((first, first), |(lo, hi), v| (lo.inf(v), hi.sup(v))))
}

/// Renders `mesh` with Lambert shading (two-sided), per-vertex `colors` (interpolated across
/// faces) or the flat `opts.color`, hidden surfaces removed by a z-buffer.
pub fn render_mesh(mesh: &Mesh, colors: Option<&[[u8; 3]]>, opts: &RenderOptions) -> Result<Image, RenderError> {
    if let Some(c) = colors {
        if c.len() != mesh.n_vertices() {
            return Err(RenderError::ColorCount { expected: mesh.n_vertices(), got: c.len() });
        }
    }
    if opts.width == 0 || opts.height == 0 || opts.supersample == 0 || opts.supersample > 16 {
        return Err(RenderError::InvalidOptions(format!(
            "size {}×{} with supersampling {} (need a positive size and a factor in 1..=16)",
            opts.width, opts.height, opts.supersample
        )));
    }
    let (right, up, back) = opts.camera.basis()?;
    let light = opts.light.try_normalize(1e-12).unwrap_or_else(Vec3::z);
    let ss = opts.supersample;
    let (w, h) = (opts.width * ss, opts.height * ss);
    let mut img = Image::filled(w, h, opts.background);
    let Some((lo, hi)) = opts.bounds.or_else(|| common_bounds(&[mesh])) else {
        return Ok(img.downsample(ss));
    };

    // Fit the projected box corners, uniform scale, centred.
    let (mut xmin, mut xmax, mut ymin, mut ymax) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for k in 0..8 {
        let c = Vec3::new(
            if k & 1 == 0 { lo.x } else { hi.x },
            if k & 2 == 0 { lo.y } else { hi.y },
            if k & 4 == 0 { lo.z } else { hi.z },
        );
        let (x, y) = (c.dot(&right), c.dot(&up));
        xmin = xmin.min(x);
        xmax = xmax.max(x);
        ymin = ymin.min(y);
        ymax = ymax.max(y);
    }
    let usable = 1.0 - 2.0 * opts.margin.clamp(0.0, 0.45);
    let scale = (w as f64 * usable / (xmax - xmin).max(1e-12)).min(h as f64 * usable / (ymax - ymin).max(1e-12));
    let (xc, yc) = (0.5 * (xmin + xmax), 0.5 * (ymin + ymax));
    let screen: Vec<[f64; 3]> = mesh
        .vertices()
        .iter()
        .map(|p| {
            [w as f64 * 0.5 + (p.dot(&right) - xc) * scale, h as f64 * 0.5 - (p.dot(&up) - yc) * scale, p.dot(&back)]
        })
        .collect();
    let normals: Vec<Vec3> = vertex_normals(mesh, NormalWeighting::Area)
        .iter()
        .map(|n| Vec3::new(n.dot(&right), n.dot(&up), n.dot(&back)))
        .collect();
    let base: Vec<[f64; 3]> = match colors {
        Some(c) => c.iter().map(|c| c.map(|x| x as f64)).collect(),
        None => vec![opts.color.map(|x| x as f64); mesh.n_vertices()],
    };

    let mut depth = vec![f64::NEG_INFINITY; w as usize * h as usize];
    for t in mesh.faces() {
        let [a, b, c] = t.map(|k| k as usize);
        let (pa, pb, pc) = (screen[a], screen[b], screen[c]);
        let area = (pb[0] - pa[0]) * (pc[1] - pa[1]) - (pb[1] - pa[1]) * (pc[0] - pa[0]);
        if area.abs() < 1e-12 {
            continue;
        }
        let x0 = pa[0].min(pb[0]).min(pc[0]).floor().max(0.0) as u32;
        let x1 = (pa[0].max(pb[0]).max(pc[0]).ceil().min(w as f64 - 1.0)).max(0.0) as u32;
        let y0 = pa[1].min(pb[1]).min(pc[1]).floor().max(0.0) as u32;
        let y1 = (pa[1].max(pb[1]).max(pc[1]).ceil().min(h as f64 - 1.0)).max(0.0) as u32;
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
                // Barycentric coordinates from edge functions (either winding is drawn).
                let wa = ((pb[0] - px) * (pc[1] - py) - (pb[1] - py) * (pc[0] - px)) / area;
                let wb = ((pc[0] - px) * (pa[1] - py) - (pc[1] - py) * (pa[0] - px)) / area;
                let wc = 1.0 - wa - wb;
                if wa < 0.0 || wb < 0.0 || wc < 0.0 {
                    continue;
                }
                let z = wa * pa[2] + wb * pb[2] + wc * pc[2];
                let di = y as usize * w as usize + x as usize;
                if z <= depth[di] {
                    continue;
                }
                depth[di] = z;
                let mut n = normals[a] * wa + normals[b] * wb + normals[c] * wc;
                if n.z < 0.0 {
                    n = -n;
                }
                let lambert = n.try_normalize(1e-12).map_or(1.0, |n| n.dot(&light).max(0.0));
                let shade = opts.ambient + (1.0 - opts.ambient) * lambert;
                let col: [u8; 3] = std::array::from_fn(|k| {
                    ((base[a][k] * wa + base[b][k] * wb + base[c][k] * wc) * shade).round().clamp(0.0, 255.0) as u8
                });
                img.set_pixel(x, y, col);
            }
        }
    }
    Ok(img.downsample(ss))
}

/// Renders several meshes with one shared framing (their common box) and places them side by side.
pub fn render_strip(meshes: &[&Mesh], opts: &RenderOptions) -> Result<Image, RenderError> {
    let mut o = opts.clone();
    if o.bounds.is_none() {
        o.bounds = common_bounds(meshes);
    }
    let frames = meshes.iter().map(|m| render_mesh(m, None, &o)).collect::<Result<Vec<_>, _>>()?;
    Ok(Image::hstack_with(&frames, 0, opts.background))
}

//! Generates a few poses of each figure and writes PNG renders (front and three-quarter views)
//! plus a strip of all poses per kind and a heat map of the displacement from the rest pose.
//!
//! `cargo run --release --example render_shapes -- [OUT_DIR] [COUNT] [SEED] [VERTICES]` (default
//! `target/render_shapes`, 5, 0, 2000).

use std::path::PathBuf;
use std::time::Instant;

use neuromorph::mesh::Topology;
use neuromorph::render::{colormap, render_mesh, render_strip, Camera, Image, RenderOptions};
use neuromorph::shapes::{generate_with, FigureKind, GenerateConfig, GenerateOptions};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let out = PathBuf::from(args.first().map(String::as_str).unwrap_or("target/render_shapes"));
    let count: usize = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(5);
    let seed: u64 = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(0);
    let target: usize = args.get(3).map(|s| s.parse()).transpose()?.unwrap_or(2000);
    for kind in [FigureKind::Humanoid, FigureKind::Quadruped] {
        let t = Instant::now();
        let opts = GenerateOptions { target_vertices: target };
        let shapes = generate_with(&GenerateConfig::new(kind, count, seed), &opts)?;
        let elapsed = t.elapsed();
        let m = &shapes[0].mesh;
        let topo = Topology::of(m);
        let angles: Vec<f64> = (0..m.n_faces()).map(|f| min_angle_deg(m.triangle(f))).collect();
        let (worst_face, worst) =
            angles.iter().copied().enumerate().fold((0, f64::INFINITY), |b, (f, a)| if a < b.1 { (f, a) } else { b });
        let below = angles.iter().filter(|&&a| a < 15.0).count();
        let at = m.triangle(worst_face).iter().sum::<neuromorph::math::Vec3>() / 3.0;
        println!("  smallest angle {worst:.2}° at ({:.3}, {:.3}, {:.3}), {below} faces below 15°", at.x, at.y, at.z);
        println!(
            "{}: {} shapes in {:.3} s, {} vertices, {} faces, genus {:?}, closed {}",
            kind.name(),
            shapes.len(),
            elapsed.as_secs_f64(),
            m.n_vertices(),
            m.n_faces(),
            topo.genus(m.n_faces()),
            topo.is_closed()
        );
        let opts = RenderOptions { width: 360, height: 360, ..Default::default() };
        let three_quarter = RenderOptions { camera: Camera::orbit(40.0, 20.0), ..opts.clone() };
        for s in &shapes {
            let a = render_mesh(&s.mesh, None, &opts)?;
            let b = render_mesh(&s.mesh, None, &three_quarter)?;
            Image::hstack(&[a, b]).write_png(&out.join(format!("{}.png", s.name)))?;
        }
        // Heat map: how far each vertex moves from the rest pose to pose 1 (turbo, 0 → max).
        if let Some(posed) = shapes.get(1) {
            let d: Vec<f64> = m.vertices().iter().zip(posed.mesh.vertices()).map(|(p, q)| (p - q).norm()).collect();
            let max = d.iter().copied().fold(0.0, f64::max);
            let colors = colormap::map_values(&d, 0.0, max, colormap::turbo);
            render_mesh(&posed.mesh, Some(&colors), &three_quarter)?
                .write_png(&out.join(format!("{}_displacement.png", kind.name())))?;
        }
        let meshes: Vec<_> = shapes.iter().map(|s| &s.mesh).collect();
        let strip_opts = RenderOptions { width: 220, height: 220, camera: Camera::orbit(25.0, 10.0), ..opts };
        render_strip(&meshes, &strip_opts)?.write_png(&out.join(format!("{}_strip.png", kind.name())))?;
    }
    println!("wrote {}", out.display());
    Ok(())
}

/// Smallest interior angle of a triangle, degrees.
fn min_angle_deg(p: [neuromorph::math::Vec3; 3]) -> f64 {
    (0..3).map(|k| (p[(k + 1) % 3] - p[k]).angle(&(p[(k + 2) % 3] - p[k])).to_degrees()).fold(f64::INFINITY, f64::min)
}

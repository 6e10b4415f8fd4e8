//! Unit tests of `src/render/mod.rs`.

mod colormap;
mod image;

use neuromorph::math::Vec3;
use neuromorph::mesh::Mesh;
use neuromorph::render::*;

/// Unit square in the plane z = `z`, coloured `c`, facing +z.
fn square(z: f64, half: f64) -> Mesh {
    Mesh::from_arrays(
        &[[-half, -half, z], [half, -half, z], [half, half, z], [-half, half, z]],
        &[[0, 1, 2], [0, 2, 3]],
    )
    .unwrap()
}

#[test]
fn square_fills_the_fitted_frame_and_nearer_surface_wins() {
    let opts =
        RenderOptions { width: 100, height: 100, margin: 0.1, supersample: 1, ambient: 1.0, ..Default::default() };
    let img = render_mesh(&square(0.0, 1.0), None, &opts).unwrap();
    // Fitted with 10 % margins: an 80×80 square.
    let f = img.fraction_not(opts.background);
    assert!((f - 0.64).abs() < 0.02, "{f}");
    assert_eq!(img.pixel(50, 50), Some(opts.color));
    assert_eq!(img.pixel(5, 5), Some(opts.background));

    // A small red square in front of a large blue one: red in the centre, blue around it.
    let big = square(0.0, 1.0);
    let small = square(0.5, 0.3);
    let mut v = big.vertices().to_vec();
    v.extend_from_slice(small.vertices());
    let f: Vec<[u32; 3]> = [[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]].to_vec();
    let both = Mesh::new(v, f).unwrap();
    let colors = [[0, 0, 255]; 4].into_iter().chain([[255, 0, 0]; 4]).collect::<Vec<_>>();
    let img = render_mesh(&both, Some(&colors), &opts).unwrap();
    assert_eq!(img.pixel(50, 50), Some([255, 0, 0]));
    assert_eq!(img.pixel(20, 50), Some([0, 0, 255]));
    // Seen from behind, the big square hides the small one.
    let back = RenderOptions { camera: Camera { view_dir: Vec3::z(), up: Vec3::y() }, ..opts.clone() };
    let img = render_mesh(&both, Some(&colors), &back).unwrap();
    assert_eq!(img.pixel(50, 50), Some([0, 0, 255]));
    assert!(matches!(render_mesh(&both, Some(&colors[..3]), &opts), Err(RenderError::ColorCount { .. })));
    let bad = RenderOptions { camera: Camera { view_dir: Vec3::y(), up: Vec3::y() }, ..opts };
    assert!(matches!(render_mesh(&both, None, &bad), Err(RenderError::InvalidOptions(_))));
}

#[test]
fn lambert_shading_follows_the_light() {
    let lit =
        RenderOptions { width: 20, height: 20, supersample: 1, ambient: 0.0, light: Vec3::z(), ..Default::default() };
    let img = render_mesh(&square(0.0, 1.0), None, &lit).unwrap();
    assert_eq!(img.pixel(10, 10), Some(lit.color));
    let grazing = RenderOptions { light: Vec3::new(1.0, 0.0, 1.0), ..lit.clone() };
    let img = render_mesh(&square(0.0, 1.0), None, &grazing).unwrap();
    let want = lit.color.map(|c| (c as f64 * std::f64::consts::FRAC_1_SQRT_2).round() as u8);
    assert_eq!(img.pixel(10, 10), Some(want));
}

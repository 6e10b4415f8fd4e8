//! Unit tests of `src/report/mesh_svg.rs`.

use neuromorph::eval::sequence::MeshData;
use neuromorph::report::colormap::Rgb;
use neuromorph::report::mesh_svg::*;

#[test]
fn draws_front_faces_far_to_near() {
    // Two parallel triangles facing +z; the far one (z = 0) must come first.
    let m = MeshData {
        vertices: vec![
            [0., 0., 1.],
            [1., 0., 1.],
            [0., 1., 1.],
            [0., 0., 0.],
            [1., 0., 0.],
            [0., 1., 0.],
            [0., 0., 2.],
        ],
        faces: vec![[0, 1, 2], [3, 4, 5], [0, 2, 1]],
    };
    let cols = vec![Rgb(255, 0, 0), Rgb(0, 0, 255), Rgb(0, 255, 0)];
    let s = mesh_svg(&m, &cols, &MeshView::default());
    assert_eq!(s.matches("<path").count(), 2, "the back face is culled");
    let blue = s.find("fill=\"#0000").unwrap();
    let red = s.find("fill=\"#").unwrap();
    assert_eq!(blue, red, "far (blue) face first");
    let s2 = mesh_svg(&m, &cols, &MeshView { cull_back_faces: false, ..Default::default() });
    assert_eq!(s2.matches("<path").count(), 3);
    let vals = vec![Some(0.0), Some(1.0), None, None, None, None, None];
    let fc = face_colors_from_vertices(&m, &vals, 0.0, 1.0, |x| Rgb((x * 255.0) as u8, 0, 0), Rgb(1, 1, 1));
    assert_eq!(fc, vec![Rgb(127, 0, 0), Rgb(1, 1, 1), Rgb(127, 0, 0)]);
}

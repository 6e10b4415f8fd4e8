//! Unit tests of `src/mesh/io/off.rs`.

use neuromorph::mesh::io::off::*;
use neuromorph::mesh::io::MeshIoErrorKind;
use neuromorph::mesh::Mesh;

fn p(s: &str) -> Result<Mesh, MeshIoErrorKind> {
    parse(s.as_bytes())
}

#[test]
fn variants_and_polygons() {
    let m = p("# c\nCOFF 4 1 0\n0 0 0 1 1 1 1\n1 0 0 1 1 1 1\n\n1 1 0 1 1 1 1\n0 1 0 1 1 1 1\n4 0 1 2 3 255 0 0\n")
        .unwrap();
    assert_eq!(m.faces(), &[[0, 1, 2], [0, 2, 3]]);
    let m = p("OFF\n3 1\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n").unwrap();
    assert_eq!(m.n_faces(), 1);
    assert!(matches!(p("OFF\n3 1 0\n0 0 0\n1 0 0\n"), Err(MeshIoErrorKind::Truncated { expected: 3, found: 2, .. })));
    assert!(matches!(
        p("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1\n"),
        Err(MeshIoErrorKind::TooFewValues { line: 6, .. })
    ));
    assert!(matches!(p("OFF 3 1 0 0\n"), Err(MeshIoErrorKind::Header { .. })));
}

//! Mesh IO round trips and real-data reads: our writers against our readers, and our readers
//! against independent writers/readers (ply-rs-bw's writer, tobj, the oracle python's trimesh).

use crate::common;

use std::path::{Path, PathBuf};

use neuromorph::math::Vec3;
use neuromorph::mesh::io::{
    self, encode_mesh, parse_mesh, read_mesh, read_point_map, read_vts, read_vts_checked, validate_indices, write_mesh,
    write_mesh_with, IndexBase, MeshFormat, PlyEncoding, Precision, WriteOptions,
};
use neuromorph::mesh::Mesh;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn data(rel: &str) -> Option<PathBuf> {
    let p = common::shared_dir()?.join("data").join(rel);
    p.exists().then_some(p)
}

/// A random mesh whose coordinates include awkward values (signed zero, tiny, huge, subnormal
/// f32, values with 17 significant digits).
fn awkward_mesh(seed: u64) -> Mesh {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut v: Vec<Vec3> =
        (0..200).map(|_| Vec3::new(rng.gen_range(-2.0..2.0), rng.gen(), rng.gen::<f64>() * 1e-3)).collect();
    v.extend([
        Vec3::new(-0.0, 1e-30, 1e30),
        Vec3::new(f32::MIN_POSITIVE as f64 / 8.0, 0.1, 1.0 / 3.0),
        Vec3::new(f32::MAX as f64, -(f32::MAX as f64), 123_456_789.123_456_79),
    ]);
    let n = v.len() as u32;
    let f = (0..300).map(|_| [rng.gen_range(0..n), rng.gen_range(0..n), rng.gen_range(0..n)]).collect();
    Mesh::new(v, f).unwrap()
}

fn f32_bits(m: &Mesh) -> Vec<[u32; 3]> {
    m.vertices_f32().iter().map(|v| [v[0].to_bits(), v[1].to_bits(), v[2].to_bits()]).collect()
}

fn f64_bits(m: &Mesh) -> Vec<[u64; 3]> {
    m.vertices().iter().map(|v| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()]).collect()
}

const ALL: [(MeshFormat, PlyEncoding); 5] = [
    (MeshFormat::Off, PlyEncoding::Ascii),
    (MeshFormat::Obj, PlyEncoding::Ascii),
    (MeshFormat::Ply, PlyEncoding::Ascii),
    (MeshFormat::Ply, PlyEncoding::BinaryLittleEndian),
    (MeshFormat::Ply, PlyEncoding::BinaryBigEndian),
];

#[test]
fn generated_mesh_round_trips_bitwise_in_every_format_and_precision() {
    let m = awkward_mesh(7);
    for (format, ply_encoding) in ALL {
        for precision in [Precision::F32, Precision::F64] {
            let opts = WriteOptions { precision, ply_encoding };
            let bytes = encode_mesh(&m, format, &opts);
            let back =
                parse_mesh(&bytes, format, Path::new("mem")).unwrap_or_else(|e| panic!("{format:?} {opts:?}: {e}"));
            assert_eq!(back.faces(), m.faces(), "{format:?} {opts:?}");
            match precision {
                // f32 output: reads back as exactly the f32-rounded input.
                Precision::F32 => assert_eq!(f32_bits(&back), f32_bits(&m), "{format:?} {opts:?}"),
                Precision::F64 => assert_eq!(f64_bits(&back), f64_bits(&m), "{format:?} {opts:?}"),
            }
        }
    }
}

#[test]
fn write_mesh_picks_format_by_extension_case_insensitively() {
    let dir = tempfile::tempdir().unwrap();
    let m = awkward_mesh(3);
    for name in ["a.OFF", "b.Obj", "c.PLY", "d.ply"] {
        let p = dir.path().join(name);
        write_mesh(&p, &m).unwrap();
        let back = read_mesh(&p).unwrap();
        assert_eq!(back.faces(), m.faces());
        assert_eq!(f32_bits(&back), f32_bits(&m));
    }
    let bytes = std::fs::read(dir.path().join("c.PLY")).unwrap();
    assert!(bytes.starts_with(b"ply\nformat binary_little_endian 1.0\n"), "default PLY is binary LE");
    let e = write_mesh(&dir.path().join("x.stl"), &m).unwrap_err();
    assert!(matches!(e.kind, io::MeshIoErrorKind::UnknownFormat));
    // Nothing but the outputs: no temporary files left behind.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 4);
}

#[test]
fn faust_r_off_to_binary_ply_keeps_f32_coordinates_and_faces() {
    let Some(src) = data("faust_r/shapes/000.off") else { return common::skip("../shared/data/faust_r missing") };
    let m = read_mesh(&src).unwrap();
    assert_eq!((m.n_vertices(), m.n_faces()), (4999, 9994));
    // First vertex as written in the file (17 significant digits, parsed exactly).
    assert_eq!(m.vertices()[0], Vec3::new(0.04269676424559786, 0.5972964782852433, 0.15676151295654853));
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("000.ply");
    write_mesh(&out, &m).unwrap();
    let back = read_mesh(&out).unwrap();
    assert_eq!(f32_bits(&back), f32_bits(&m));
    assert_eq!(back.faces(), m.faces());
    // f64 PLY keeps every bit.
    let out64 = dir.path().join("000_f64.ply");
    write_mesh_with(&out64, &m, &WriteOptions { precision: Precision::F64, ..Default::default() }).unwrap();
    assert_eq!(f64_bits(&read_mesh(&out64).unwrap()), f64_bits(&m));
}

#[test]
fn faust_registration_binary_ply() {
    let Some(p) = data("faust_reg/tr_reg_000.ply") else { return common::skip("../shared/data/faust_reg missing") };
    let m = read_mesh(&p).unwrap();
    assert_eq!((m.n_vertices(), m.n_faces()), (6890, 13776));
    // All registrations share the SMPL triangulation.
    let m1 = read_mesh(&p.with_file_name("tr_reg_001.ply")).unwrap();
    assert_eq!(m.faces(), m1.faces());
}

#[test]
fn ground_truth_files() {
    let Some(faust) = data("faust_r") else { return common::skip("../shared/data/faust_r missing") };
    let vts = read_vts(&faust.join("correspondences/000.vts"), IndexBase::Zero).unwrap();
    assert_eq!(vts.len(), 5000);
    let n = read_mesh(&faust.join("shapes/000.off")).unwrap().n_vertices();
    validate_indices(&vts, n).unwrap();
    assert_eq!(vts[0], 4414, "first line of 000.vts, 0-based as written");

    let Some(smal) = data("smal_r") else { return common::skip("../shared/data/smal_r missing") };
    let mut checked = 0;
    for split in ["shapes_train", "shapes_test"] {
        for e in std::fs::read_dir(smal.join(split)).unwrap() {
            let shape = e.unwrap().path();
            let vts_path = smal.join("corres").join(shape.file_stem().unwrap()).with_extension("vts");
            if !vts_path.exists() {
                continue;
            }
            let n = read_mesh(&shape).unwrap().n_vertices();
            let v = read_vts_checked(&vts_path, IndexBase::One, n).unwrap();
            assert_eq!(v.len(), 3889, "{}", vts_path.display());
            checked += 1;
        }
    }
    assert_eq!(checked, 49);
    // The base is never guessed: a one-based file read as zero-based is taken as written.
    let raw = read_vts(&smal.join("corres/cow2.vts"), IndexBase::Zero).unwrap();
    let one = read_vts(&smal.join("corres/cow2.vts"), IndexBase::One).unwrap();
    assert!(raw.iter().zip(&one).all(|(a, b)| *a == b + 1));

    let Some(camel) = data("camel_gallop") else { return common::skip("../shared/data/camel_gallop missing") };
    let map = read_point_map(&camel.join("maps/1_to_3"), IndexBase::Zero).unwrap();
    assert_eq!(map.len(), 4999);
    assert_eq!(map.len(), read_mesh(&camel.join("camel-gallop-01.off")).unwrap().n_vertices());
    validate_indices(&map, read_mesh(&camel.join("camel-gallop-03.off")).unwrap().n_vertices()).unwrap();
    assert!(map.iter().all(|&t| t < 5002));
}

#[test]
fn all_real_meshes_read() {
    let Some(shared) = common::shared_dir() else { return common::skip("../shared missing") };
    let mut paths = Vec::new();
    for dir in ["faust_r/shapes", "faust_reg", "smal_r/shapes_train", "smal_r/shapes_test", "camel_gallop"] {
        let d = shared.join("data").join(dir);
        if let Ok(rd) = std::fs::read_dir(&d) {
            paths.extend(rd.map(|e| e.unwrap().path()).filter(|p| MeshFormat::from_path(p).is_some()));
        }
    }
    if paths.is_empty() {
        return common::skip("no meshes under ../shared/data");
    }
    for r in io::read_meshes_parallel(&paths) {
        let m = r.unwrap();
        assert!(m.n_vertices() > 1000 && m.n_faces() > 1000);
    }
}

/// PLY variants written by ply-rs-bw's own writer (an independent encoder): count/index types,
/// `vertex_index` naming, double coordinates, extra properties and elements, all encodings.
#[test]
fn ply_variants_from_an_independent_writer() {
    use ply_rs_bw::ply::{
        Addable, DefaultElement, ElementDef, Encoding, Ply, Property, PropertyDef, PropertyType, ScalarType,
    };
    let m = awkward_mesh(11);
    let quads_as_tris = m.faces();
    let list_types = [
        (ScalarType::UChar, ScalarType::Int),
        (ScalarType::Int, ScalarType::UInt),
        (ScalarType::UInt, ScalarType::Int),
        (ScalarType::UShort, ScalarType::UInt),
    ];
    for encoding in [Encoding::Ascii, Encoding::BinaryLittleEndian, Encoding::BinaryBigEndian] {
        for (li, (count_t, index_t)) in list_types.iter().enumerate() {
            for double in [false, true] {
                let index_name = if li % 2 == 0 { "vertex_indices" } else { "vertex_index" };
                let mut ply = Ply::<DefaultElement>::new();
                ply.header.encoding = encoding;
                // An element before the vertices, to be skipped.
                let mut cam = ElementDef::new("camera".into());
                cam.properties.add(PropertyDef::new("view_px".into(), PropertyType::Scalar(ScalarType::Float)));
                cam.properties
                    .add(PropertyDef::new("tags".into(), PropertyType::List(ScalarType::UChar, ScalarType::Short)));
                ply.header.elements.add(cam);
                let mut ve = ElementDef::new("vertex".into());
                let ct = if double { ScalarType::Double } else { ScalarType::Float };
                for a in ["x", "nx", "y", "z"] {
                    ve.properties.add(PropertyDef::new(a.into(), PropertyType::Scalar(ct.clone())));
                }
                ve.properties.add(PropertyDef::new("red".into(), PropertyType::Scalar(ScalarType::UChar)));
                ply.header.elements.add(ve);
                let mut fe = ElementDef::new("face".into());
                fe.properties
                    .add(PropertyDef::new(index_name.into(), PropertyType::List(count_t.clone(), index_t.clone())));
                fe.properties.add(PropertyDef::new("flags".into(), PropertyType::Scalar(ScalarType::Int)));
                ply.header.elements.add(fe);

                let mut c = DefaultElement::new();
                c.insert("view_px".into(), Property::Float(1.5));
                c.insert("tags".into(), Property::ListShort(vec![1, -2, 3]));
                ply.payload.insert("camera".into(), vec![c]);
                let verts = m
                    .vertices()
                    .iter()
                    .map(|v| {
                        let mut e = DefaultElement::new();
                        let val = |x: f64| if double { Property::Double(x) } else { Property::Float(x as f32) };
                        e.insert("x".into(), val(v.x));
                        e.insert("nx".into(), val(0.25));
                        e.insert("y".into(), val(v.y));
                        e.insert("z".into(), val(v.z));
                        e.insert("red".into(), Property::UChar(200));
                        e
                    })
                    .collect();
                ply.payload.insert("vertex".into(), verts);
                let faces = quads_as_tris
                    .iter()
                    .map(|f| {
                        let mut e = DefaultElement::new();
                        let list = match index_t {
                            ScalarType::Int => Property::ListInt(f.iter().map(|&i| i as i32).collect()),
                            _ => Property::ListUInt(f.to_vec()),
                        };
                        e.insert(index_name.into(), list);
                        e.insert("flags".into(), Property::Int(-7));
                        e
                    })
                    .collect();
                ply.payload.insert("face".into(), faces);
                let mut buf = Vec::new();
                ply_rs_bw::writer::Writer::new().write_ply(&mut buf, &mut ply).unwrap();
                let what = format!("{encoding:?} {count_t:?}/{index_t:?} double={double}");
                let back =
                    parse_mesh(&buf, MeshFormat::Ply, Path::new("mem.ply")).unwrap_or_else(|e| panic!("{what}: {e}"));
                assert_eq!(back.faces(), m.faces(), "{what}");
                if double && encoding != Encoding::Ascii {
                    assert_eq!(f64_bits(&back), f64_bits(&m), "{what}");
                } else if !double {
                    assert_eq!(f32_bits(&back), f32_bits(&m), "{what}");
                } else {
                    // ply-rs-bw writes ascii doubles with `{}`: shortest round trip, so exact too.
                    assert_eq!(f64_bits(&back), f64_bits(&m), "{what}");
                }
            }
        }
    }
}

/// Our OBJ reader against tobj on a file with groups, quads, `v/vt/vn` corners and negative
/// indices: same triangle corner positions. Also: we keep file vertex order and unused vertices.
#[test]
fn obj_matches_tobj_geometry_and_keeps_vertex_order() {
    let text = "# cube-ish\nmtllib none.mtl\no a\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 9 9 9\nvt 0 0\nvn 0 0 1\n\
g top\nusemtl m\nf 1/1/1 2/1/1 3/1/1 4/1/1\ng side\nv 0 0 1\nv 1 0 1\nf 1//1 2//1 -1//1\nf -2 -1 3 4\ns off\nl 1 2\n";
    let ours = parse_mesh(text.as_bytes(), MeshFormat::Obj, Path::new("t.obj")).unwrap();
    assert_eq!(ours.n_vertices(), 7, "unused vertex 5 kept, file order kept");
    assert_eq!(ours.vertices()[4], Vec3::new(9.0, 9.0, 9.0));
    assert_eq!(ours.faces(), &[[0, 1, 2], [0, 2, 3], [0, 1, 6], [5, 6, 2], [5, 2, 3]]);

    let opts = tobj::LoadOptions { single_index: false, triangulate: true, ignore_points: true, ignore_lines: true };
    let (models, _) =
        tobj::load_obj_buf(&mut text.as_bytes(), &opts, |_| Err(tobj::LoadError::OpenFileFailed)).unwrap();
    let mut theirs: Vec<[[f64; 3]; 3]> = Vec::new();
    for model in &models {
        let p = &model.mesh.positions;
        for t in model.mesh.indices.chunks(3) {
            let c = |i: u32| [p[3 * i as usize] as f64, p[3 * i as usize + 1] as f64, p[3 * i as usize + 2] as f64];
            theirs.push([c(t[0]), c(t[1]), c(t[2])]);
        }
    }
    let mine: Vec<[[f64; 3]; 3]> = (0..ours.n_faces()).map(|f| ours.triangle(f).map(|v| [v.x, v.y, v.z])).collect();
    assert_eq!(mine, theirs);
    // Per-vertex colours after x y z (tobj refuses files where only some vertices have them).
    let coloured = text.replace("v 1 0 1\n", "v 1 0 1 0.5 0.5 0.5\n");
    let c = parse_mesh(coloured.as_bytes(), MeshFormat::Obj, Path::new("t.obj")).unwrap();
    assert_eq!(c, ours);
}

/// The oracle's trimesh reads what our writers wrote: same vertex count, faces and coordinates.
#[test]
fn oracle_trimesh_reads_our_files() {
    let Some(py) = common::oracle_python() else {
        return common::skip("oracle python missing (NEUROMORPH_ORACLE_PYTHON)");
    };
    let m = awkward_mesh(5);
    let dir = tempfile::tempdir().unwrap();
    let mut files = Vec::new();
    for (format, ply_encoding) in ALL {
        let p = dir.path().join(format!("m_{:?}.{}", ply_encoding, format.extension()));
        write_mesh_with(&p, &m, &WriteOptions { precision: Precision::F64, ply_encoding }).unwrap();
        files.push(p);
    }
    let script = r#"
import sys, json, trimesh, numpy as np
out = []
for p in sys.argv[1:]:
    t = trimesh.load(p, process=False, maintain_order=True, force="mesh")
    out.append({"v": np.ascontiguousarray(t.vertices, dtype=np.float64).view(np.uint64).tolist(), "f": np.asarray(t.faces).tolist()})
print(json.dumps(out))
"#;
    let o = std::process::Command::new(py).arg("-c").arg(script).args(&files).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let parsed: Vec<serde_json::Value> = serde_json::from_slice(&o.stdout).unwrap();
    for (p, r) in files.iter().zip(parsed) {
        // Bit patterns: serde_json's default float parsing is not correctly rounded.
        let v: Vec<[u64; 3]> = serde_json::from_value(r["v"].clone()).unwrap();
        let v: Vec<[f64; 3]> = v.iter().map(|a| a.map(f64::from_bits)).collect();
        let f: Vec<[u32; 3]> = serde_json::from_value(r["f"].clone()).unwrap();
        assert_eq!(f, m.faces(), "{}", p.display());
        assert_eq!(v.len(), m.n_vertices(), "{}", p.display());
        // f64 output is written with shortest round-trip digits: bit-exact in every format.
        for (a, b) in v.iter().zip(m.vertices()) {
            for (x, y) in a.iter().zip([b.x, b.y, b.z]) {
                assert_eq!(x.to_bits(), y.to_bits(), "{}: {x} vs {y}", p.display());
            }
        }
    }
}

/// Dialects real files use: CRLF, comments anywhere, counts on the header line, colour/normal
/// columns, polygons, missing edge count; the same square every time.
#[test]
fn text_dialects_read_the_same_mesh() {
    let square = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]];
    let fan = [[0, 1, 2], [0, 2, 3]];
    let expected = Mesh::from_arrays(&square, &fan).unwrap();
    let cases: [(&str, MeshFormat); 9] = [
        ("OFF\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n", MeshFormat::Off),
        ("OFF\r\n4 2 0\r\n0 0 0\r\n1 0 0\r\n1 1 0\r\n0 1 0\r\n3 0 1 2\r\n3 0 2 3\r\n", MeshFormat::Off),
        ("# made by hand\nOFF 4 1 4 # counts here\n\n0 0 0\n# between\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3 0.5 0.5 0.5 1\n", MeshFormat::Off),
        ("CNOFF\n4 1\n0 0 0 0 0 1 1 0 0 1\n1 0 0 0 0 1 1 0 0 1\n1 1 0 0 0 1 1 0 0 1\n0 1 0 0 0 1 1 0 0 1\n4 0 1 2 3\n", MeshFormat::Off),
        ("NOFF\n4 1 0\n0 0 0 0 0 1\n1 0 0 0 0 1\n1 1 0 0 0 1\n0 1 0 0 0 1\n4\t0\t1\t2\t3\n", MeshFormat::Off),
        ("v 0 0 0\r\nv 1 0 0\r\nv 1 1 0\r\nv 0 1 0\r\nf 1 2 3 4\r\n", MeshFormat::Obj),
        ("v 0 0 0 1\nv 1 0 0 1\nv 1 1 0 1\nv 0 1 0 1\nvt 0 0\nf 1/1 2/1 3/1\nf -4/1 -2/1 -1/1\n", MeshFormat::Obj),
        ("ply\r\nformat ascii 1.0\r\nelement vertex 4\r\nproperty float x\r\nproperty float y\r\nproperty float z\r\n\
element face 1\r\nproperty list uchar int vertex_indices\r\nend_header\r\n0 0 0\r\n1 0 0\r\n1 1 0\r\n0 1 0\r\n4 0 1 2 3\r\n", MeshFormat::Ply),
        ("ply\nformat ascii 1.0\ncomment c\nobj_info o\nelement vertex 4\nproperty int x\nproperty short y\nproperty double z\n\
property uchar alpha\nelement face 2\nproperty list uint uint vertex_index\nproperty list uchar float texcoord\nend_header\n\
0 0 0 9\n1 0 0 9\n1 1 0 9\n0 1 0 9\n3 0 1 2 2 0.5 0.5\n3 0 2 3 0\n", MeshFormat::Ply),
    ];
    for (i, (text, format)) in cases.iter().enumerate() {
        let m = parse_mesh(text.as_bytes(), *format, Path::new("d")).unwrap_or_else(|e| panic!("case {i}: {e}"));
        assert_eq!(m, expected, "case {i}");
    }
}

#[test]
fn error_messages_name_file_and_place() {
    let e = parse_mesh(b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 5\n", MeshFormat::Off, Path::new("shapes/a.off"))
        .unwrap_err();
    assert_eq!(e.to_string(), "shapes/a.off: face 0 refers to vertex 5, but there are 3 vertices (line 6)");
    let e = parse_mesh(b"OFF\n3 1 0\n0 0 0\n", MeshFormat::Off, Path::new("b.off")).unwrap_err();
    assert_eq!(e.to_string(), "b.off: file ends after 1 of 3 declared vertex elements (line 3)");
}

/// Our readers against the oracle's trimesh on real files: same vertices (bit for bit) and faces.
#[test]
fn oracle_trimesh_agrees_on_real_files() {
    let Some(py) = common::oracle_python() else {
        return common::skip("oracle python missing (NEUROMORPH_ORACLE_PYTHON)");
    };
    let files: Vec<PathBuf> =
        ["faust_r/shapes/000.off", "faust_reg/tr_reg_000.ply", "camel_gallop/camel-gallop-01.off"]
            .iter()
            .filter_map(|r| data(r))
            .collect();
    if files.len() < 3 {
        return common::skip("../shared/data meshes missing");
    }
    let script = r#"
import sys, json, trimesh, numpy as np
out = []
for p in sys.argv[1:]:
    t = trimesh.load(p, process=False, maintain_order=True, force="mesh")
    out.append({"v": np.ascontiguousarray(t.vertices, dtype=np.float64).view(np.uint64).tolist(), "f": np.asarray(t.faces).tolist()})
print(json.dumps(out))
"#;
    let o = std::process::Command::new(py).arg("-c").arg(script).args(&files).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let parsed: Vec<serde_json::Value> = serde_json::from_slice(&o.stdout).unwrap();
    for (p, r) in files.iter().zip(parsed) {
        let m = read_mesh(p).unwrap();
        let v: Vec<[u64; 3]> = serde_json::from_value(r["v"].clone()).unwrap();
        let f: Vec<[u32; 3]> = serde_json::from_value(r["f"].clone()).unwrap();
        assert_eq!(f, m.faces(), "{}", p.display());
        assert_eq!(v, f64_bits(&m), "{}", p.display());
    }
}

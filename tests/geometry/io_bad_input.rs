//! Malformed inputs: every one gives `Err` of the expected kind, names the file in a one-line
//! message, never panics, and never allocates for counts the data cannot back.

use std::alloc::{GlobalAlloc, Layout, System};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

use neuromorph::mesh::io::{
    correspondence::parse_index_file, parse_mesh, read_mesh, read_point_map, read_vts, IndexBase, MeshFormat,
    MeshIoError, MeshIoErrorKind as K,
};
use proptest::prelude::*;
use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Counts allocations of 64 MiB or more: nothing in these tests may need one, so a reader that
/// trusts a declared count shows up here (and not as an OOM kill).
struct Watch;
static HUGE_ALLOCS: AtomicUsize = AtomicUsize::new(0);
const HUGE: usize = 64 << 20;
unsafe impl GlobalAlloc for Watch {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if l.size() >= HUGE {
            HUGE_ALLOCS.fetch_add(1, Ordering::SeqCst);
        }
        System.alloc(l)
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        System.dealloc(p, l)
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        if new >= HUGE {
            HUGE_ALLOCS.fetch_add(1, Ordering::SeqCst);
        }
        System.realloc(p, l, new)
    }
}
#[global_allocator]
static GLOBAL: Watch = Watch;

type Check = fn(&K) -> bool;

fn ply_bin(header_body: &str, payload: &[u8]) -> Vec<u8> {
    let mut v = format!("ply\nformat binary_little_endian 1.0\n{header_body}end_header\n").into_bytes();
    v.extend_from_slice(payload);
    v
}

fn utf16(t: &str) -> Vec<u8> {
    t.encode_utf16().flat_map(|u| u.to_le_bytes()).collect()
}

fn f32s(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

const TRI_OFF: &str = "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n";
const VXYZ: &str = "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n";
const FACE: &str = "element face 1\nproperty list uchar int vertex_indices\n";

/// (file name, bytes, expected kind).
fn corpus() -> Vec<(&'static str, Vec<u8>, Check)> {
    let mut rng = ChaCha8Rng::seed_from_u64(20210601);
    let mut random = vec![0u8; 4096];
    rng.fill_bytes(&mut random);
    let mut random_ply = b"ply\n".to_vec();
    random_ply.extend_from_slice(&random);
    let s = |t: &str| t.as_bytes().to_vec();
    let tri_verts = f32s(&[0., 0., 0., 1., 0., 0., 0., 1., 0.]);
    let mut tri_face = vec![3u8];
    tri_face.extend([0i32, 1, 2].iter().flat_map(|i| i.to_le_bytes()));
    let mut neg_face = vec![3u8];
    neg_face.extend([0i32, -1, 2].iter().flat_map(|i| i.to_le_bytes()));
    let mut two_face = vec![2u8];
    two_face.extend([0i32, 1].iter().flat_map(|i| i.to_le_bytes()));
    let cat = |a: &[u8], b: &[u8]| [a, b].concat();

    vec![
        // ---- OFF ----
        ("empty.off", vec![], |k| matches!(k, K::Header { .. })),
        ("only_magic.off", s("OFF\n"), |k| matches!(k, K::Header { .. })),
        ("comments_only.off", s("# nothing\n\n   \n"), |k| matches!(k, K::Header { .. })),
        ("wrong_magic.off", s("OOF\n3 1 0\n"), |k| matches!(k, K::Header { line: Some(1), .. })),
        ("four_d.off", s("4OFF\n1 0 0\n0 0 0 1\n"), |k| matches!(k, K::Header { .. })),
        ("binary.off", s("OFF BINARY\n"), |k| matches!(k, K::Header { .. })),
        ("few_vertices.off", s("OFF\n3 1 0\n0 0 0\n1 0 0\n"),
            |k| matches!(k, K::Truncated { expected: 3, found: 2, element, line: Some(4) } if element == "vertex")),
        ("few_faces.off", s(&format!("{TRI_OFF}3 0 1 2\n").replace("3 1 0", "3 2 0")),
            |k| matches!(k, K::Truncated { expected: 2, found: 1, element, .. } if element == "face")),
        ("nan.off", s("OFF\n3 1 0\n0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n"), |k| matches!(k, K::NonFinite { vertex: 1, line: Some(4) })),
        ("inf.off", s("OFF\n3 1 0\n0 0 0\n1 0 0\n0 -inf 0\n3 0 1 2\n"), |k| matches!(k, K::NonFinite { vertex: 2, line: Some(5) })),
        ("index_out_of_range.off", s(&format!("{TRI_OFF}3 0 1 3\n")),
            |k| matches!(k, K::FaceIndexOutOfRange { face: 0, index: 3, n_vertices: 3, line: Some(6) })),
        ("negative_index.off", s(&format!("{TRI_OFF}3 0 -1 2\n")), |k| matches!(k, K::NegativeIndex { index: -1, face: Some(0), .. })),
        ("two_corner_face.off", s(&format!("{TRI_OFF}2 0 1\n")), |k| matches!(k, K::FaceTooSmall { face: 0, n: 2, line: Some(6) })),
        ("short_face_line.off", s(&format!("{TRI_OFF}4 0 1 2\n")), |k| matches!(k, K::TooFewValues { line: 6, expected: 4, found: 3, .. })),
        ("short_vertex.off", s("OFF\n3 1 0\n0 0\n"), |k| matches!(k, K::TooFewValues { line: 3, element: "vertex", .. })),
        ("bad_number.off", s("OFF\n3 1 0\n0 0 0\n1 0 zero\n"), |k| matches!(k, K::BadNumber { line: 4, token } if token == "zero")),
        ("bad_count.off", s("OFF\nthree 1 0\n"), |k| matches!(k, K::BadNumber { line: 2, .. })),
        ("count_1e12.off", s("OFF\n1000000000000 1 0\n0 0 0\n"), |k| matches!(k, K::CountTooLarge { count: 1_000_000_000_000, .. })),
        ("face_count_1e12.off", s("OFF 3 1000000000000 0\n0 0 0\n1 0 0\n0 1 0\n"), |k| matches!(k, K::CountTooLarge { .. })),
        ("count_1e9.off", s("OFF\n1000000000 1000000000 0\n0 0 0\n"),
            |k| matches!(k, K::Truncated { expected: 1_000_000_000, found: 1, .. })),
        ("huge_face_arity.off", s(&format!("{TRI_OFF}1000000000000 0 1 2\n")), |k| matches!(k, K::TooFewValues { found: 3, .. })),
        ("invalid_utf8.off", cat(b"OFF\n3 1 0\n0 0 0\n1 \xff\xfe 0\n", b""), |k| matches!(k, K::InvalidUtf8 { line: 4 })),
        ("random_bytes.off", random.clone(), |k| matches!(k, K::Header { .. } | K::InvalidUtf8 { .. })),
        // ---- PLY ----
        ("empty.ply", vec![], |k| matches!(k, K::Header { .. })),
        ("not_ply.ply", s("plx\nformat ascii 1.0\nend_header\n"), |k| matches!(k, K::Header { line: Some(1), .. })),
        ("no_end_header.ply", s(&format!("ply\nformat ascii 1.0\n{VXYZ}")), |k| matches!(k, K::Header { .. })),
        ("bad_format.ply", s(&format!("ply\nformat binary_middle_endian 1.0\n{VXYZ}{FACE}end_header\n")), |k| matches!(k, K::Header { .. })),
        ("missing_z.ply", ply_bin("element vertex 3\nproperty float x\nproperty float y\nelement face 1\nproperty list uchar int vertex_indices\n", &[]),
            |k| matches!(k, K::MissingProperty { element, property } if element == "vertex" && property == "z")),
        ("no_face_element.ply", ply_bin(VXYZ, &tri_verts), |k| matches!(k, K::MissingElement { element } if element == "face")),
        ("no_vertex_element.ply", ply_bin(FACE, &tri_face), |k| matches!(k, K::MissingElement { element } if element == "vertex")),
        ("float_index_list.ply", ply_bin(&format!("{VXYZ}element face 1\nproperty list uchar float vertex_indices\n"), &[]),
            |k| matches!(k, K::MissingProperty { element, .. } if element == "face")),
        ("duplicate_property.ply", ply_bin(&format!("{VXYZ}property float z\n{FACE}"), &[]), |k| matches!(k, K::Header { .. })),
        ("truncated_mid_vertex.ply", ply_bin(&format!("{VXYZ}{FACE}"), &tri_verts[..20]),
            |k| matches!(k, K::Truncated { element, expected: 3, found: 1, .. } if element == "vertex")),
        ("truncated_mid_face.ply", ply_bin(&format!("{VXYZ}{FACE}"), &cat(&tri_verts, &tri_face[..7])),
            |k| matches!(k, K::Truncated { element, expected: 1, found: 0, .. } if element == "face")),
        ("count_1e12_binary.ply", ply_bin(&format!("{}{FACE}", VXYZ.replace(" 3\n", " 1000000000000\n")), &tri_verts),
            |k| matches!(k, K::CountTooLarge { element, count: 1_000_000_000_000, .. } if element == "vertex")),
        ("count_1e12_ascii.ply", s(&format!("ply\nformat ascii 1.0\n{VXYZ}{}end_header\n0 0 0\n", FACE.replace(" 1\n", " 1000000000000\n"))),
            |k| matches!(k, K::CountTooLarge { element, .. } if element == "face")),
        ("count_1e9_binary.ply", ply_bin(&format!("{VXYZ}{}", FACE.replace(" 1\n", " 1000000000\n")), &cat(&tri_verts, &tri_face)),
            |k| matches!(k, K::Truncated { element, expected: 1_000_000_000, .. } if element == "face")),
        ("count_1e9_ascii.ply", s(&format!("ply\nformat ascii 1.0\n{}{FACE}end_header\n0 0 0\n", VXYZ.replace(" 3\n", " 1000000000\n"))),
            |k| matches!(k, K::Truncated { element, expected: 1_000_000_000, found: 1, .. } if element == "vertex")),
        ("huge_ignored_element.ply", ply_bin(&format!("element junk 4000000000\nproperty uint v\n{VXYZ}{FACE}"), &tri_verts),
            |k| matches!(k, K::Truncated { element, .. } if element == "junk")),
        ("negative_index.ply", ply_bin(&format!("{VXYZ}{FACE}"), &cat(&tri_verts, &neg_face)),
            |k| matches!(k, K::NegativeIndex { index: -1, face: Some(0), .. })),
        ("two_corner_face.ply", ply_bin(&format!("{VXYZ}{FACE}"), &cat(&tri_verts, &two_face)), |k| matches!(k, K::FaceTooSmall { face: 0, n: 2, .. })),
        ("index_out_of_range.ply", s(&format!("ply\nformat ascii 1.0\n{VXYZ}{FACE}end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n")),
            |k| matches!(k, K::FaceIndexOutOfRange { index: 7, line: Some(13), .. })),
        ("nan.ply", s(&format!("ply\nformat ascii 1.0\n{VXYZ}{FACE}end_header\n0 0 0\n1 NaN 0\n0 1 0\n3 0 1 2\n")),
            |k| matches!(k, K::NonFinite { vertex: 1, line: Some(11) })),
        ("inf_binary.ply", ply_bin(&format!("{VXYZ}{FACE}"), &cat(&f32s(&[0., 0., 0., 1., 0., 0., 0., f32::INFINITY, 0.]), &tri_face)),
            |k| matches!(k, K::NonFinite { vertex: 2, line: None })),
        ("bad_ascii_number.ply", s(&format!("ply\nformat ascii 1.0\n{VXYZ}{FACE}end_header\n0 0 0\n1 0 0\n0 1 o\n")),
            |k| matches!(k, K::BadNumber { line: 12, token } if token == "o")),
        ("short_ascii_line.ply", s(&format!("ply\nformat ascii 1.0\n{VXYZ}{FACE}end_header\n0 0 0\n1 0\n")),
            |k| matches!(k, K::TooFewValues { line: 11, element: "vertex", .. })),
        ("invalid_utf8_header.ply", cat(b"ply\nformat ascii 1.0\ncomment \xc3\x28\n", b"end_header\n"), |k| matches!(k, K::InvalidUtf8 { line: 3 })),
        ("random_after_magic.ply", random_ply, |_| true),
        ("random_bytes.ply", random.clone(), |k| matches!(k, K::Header { .. } | K::InvalidUtf8 { .. })),
        // ---- OBJ ----
        ("two_corner_face.obj", s("v 0 0 0\nv 1 0 0\nf 1 2\n"), |k| matches!(k, K::FaceTooSmall { face: 0, n: 2, line: Some(3) })),
        ("bad_index.obj", s("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n"), |k| matches!(k, K::FaceIndexOutOfRange { index: 9, n_vertices: 3, line: Some(4), .. })),
        ("zero_index.obj", s("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n"), |k| matches!(k, K::FaceIndexOutOfRange { index: 0, .. })),
        ("relative_too_far.obj", s("v 0 0 0\nv 1 0 0\nf -1 -2 -3\nv 0 1 0\n"), |k| matches!(k, K::FaceIndexOutOfRange { index: -3, .. })),
        ("bad_index_token.obj", s("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 two 3\n"), |k| matches!(k, K::BadNumber { line: 4, .. })),
        ("empty_corner.obj", s("v 0 0 0\nv 1 0 0\nv 0 1 0\nf /1 2 3\n"), |k| matches!(k, K::BadNumber { line: 4, .. })),
        ("short_vertex.obj", s("v 0 0\n"), |k| matches!(k, K::TooFewValues { line: 1, element: "vertex", found: 2, .. })),
        ("nan.obj", s("v 0 0 0\nv NaN 0 0\n"), |k| matches!(k, K::NonFinite { vertex: 1, line: Some(2) })),
        ("invalid_utf8.obj", b"v 0 0 0\nv 1 \xff 0\n".to_vec(), |k| matches!(k, K::InvalidUtf8 { line: 2 })),
        // An OBJ reader skips unknown statements: these read as empty meshes before.
        ("empty.obj", vec![], |k| matches!(k, K::Header { line: None, .. })),
        ("comments_only.obj", s("# just a comment\ng group\n"), |k| matches!(k, K::Header { line: None, .. })),
        ("binary.obj", cat(b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR", &random), |k| matches!(k, K::Header { line: Some(3), .. })),
        // ---- encodings, every format ----
        ("utf16_bom.off", cat(b"\xff\xfe", &utf16(TRI_OFF)), |k| matches!(k, K::Encoding { encoding } if encoding.starts_with("UTF-16"))),
        ("utf16_be_bom.obj", cat(b"\xfe\xff", &utf16(TRI_OFF).chunks(2).flat_map(|c| [c[1], c[0]]).collect::<Vec<u8>>()),
            |k| matches!(k, K::Encoding { .. })),
        ("utf16_no_bom.obj", utf16("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"), |k| matches!(k, K::Encoding { encoding } if encoding.contains("no byte-order"))),
        ("utf32_bom.ply", cat(b"\xff\xfe\0\0", b"p\0\0\0"), |k| matches!(k, K::Encoding { encoding } if encoding.starts_with("UTF-32"))),
        // ---- another format's content ----
        ("ply_content.off", s(&format!("ply\nformat ascii 1.0\n{VXYZ}{FACE}end_header\n")),
            |k| matches!(k, K::Header { message, .. } if message.contains("looks like PLY"))),
        ("off_content.ply", s(TRI_OFF), |k| matches!(k, K::Header { message, .. } if message.contains("looks like OFF"))),
        ("ply_content.obj", s("ply\nformat ascii 1.0\nend_header\n"), |k| matches!(k, K::Header { message, .. } if message.contains("looks like PLY"))),
    ]
}

fn format_of(name: &str) -> MeshFormat {
    MeshFormat::from_path(Path::new(name)).unwrap()
}

fn check_message(e: &MeshIoError, name: &str) {
    let msg = e.to_string();
    assert!(msg.contains(name), "message does not name the file: {msg}");
    assert!(!msg.contains('\n'), "message is not one line: {msg:?}");
}

#[test]
fn every_malformed_input_gives_the_expected_typed_error() {
    let dir = tempfile::tempdir().unwrap();
    let cases = corpus();
    assert!(cases.len() >= 65);
    for (name, bytes, expected) in cases {
        let path = dir.path().join(name);
        std::fs::write(&path, &bytes).unwrap();
        let r =
            catch_unwind(AssertUnwindSafe(|| read_mesh(&path))).unwrap_or_else(|_| panic!("{name}: reader panicked"));
        let e = match r {
            Ok(m) => panic!("{name}: accepted ({} vertices, {} faces)", m.n_vertices(), m.n_faces()),
            Err(e) => e,
        };
        assert!(expected(&e.kind), "{name}: unexpected error kind {:?} ({e})", e.kind);
        check_message(&e, name);
        // The in-memory parser agrees with the file reader.
        let e2 = parse_mesh(&bytes, format_of(name), &path).unwrap_err();
        assert_eq!(e2.to_string(), e.to_string(), "{name}");
    }
    assert_eq!(HUGE_ALLOCS.load(Ordering::SeqCst), 0, "a reader allocated >= 64 MiB for a declared count");
    // The watch itself works.
    drop(std::hint::black_box(Vec::<u8>::with_capacity(HUGE)));
    assert!(HUGE_ALLOCS.load(Ordering::SeqCst) >= 1);
}

/// What a Windows or classic Mac OS tool writes reads as the plain file does: CRLF, lone CR and
/// mixed line ends, a UTF-8 byte-order mark, a Latin-1 comment; the same goes for index files.
#[test]
fn line_ends_and_byte_order_marks_read_like_the_plain_file() {
    let tri_obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    let tri_ply = format!("ply\nformat ascii 1.0\n{VXYZ}{FACE}end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
    for (ext, plain) in [("off", format!("{TRI_OFF}3 0 1 2\n")), ("obj", tri_obj.to_string()), ("ply", tri_ply)] {
        let format = format_of(&format!("x.{ext}"));
        let want = parse_mesh(plain.as_bytes(), format, Path::new("plain")).unwrap();
        let mixed: String = plain
            .split_inclusive('\n')
            .enumerate()
            .map(|(i, l)| if i % 2 == 0 { l.replace('\n', "\r\n") } else { l.to_string() })
            .collect();
        let variants: [(&str, Vec<u8>); 5] = [
            ("crlf", plain.replace('\n', "\r\n").into_bytes()),
            ("cr", plain.replace('\n', "\r").into_bytes()),
            ("mixed", mixed.into_bytes()),
            ("bom", [b"\xEF\xBB\xBF".as_slice(), plain.as_bytes()].concat()),
            ("latin1", [b"# caf\xe9\n".as_slice(), plain.as_bytes()].concat()),
        ];
        for (what, bytes) in variants {
            if ext == "ply" && (what == "cr" || what == "latin1") {
                continue; // the PLY header grammar takes LF or CRLF, and a header comment must be UTF-8
            }
            let got = parse_mesh(&bytes, format, Path::new(what)).unwrap_or_else(|e| panic!("{ext} {what}: {e}"));
            assert_eq!(got, want, "{ext} {what}");
        }
    }
    // Line numbers count a CRLF once.
    let e =
        parse_mesh(TRI_OFF.replace('\n', "\r\n").replace("0 1 0", "0 x 0").as_bytes(), MeshFormat::Off, Path::new("l"))
            .unwrap_err();
    assert!(matches!(e.kind, K::BadNumber { line: 5, .. }), "{e}");
    assert_eq!(parse_index_file(b"\xEF\xBB\xBF3\r\n1\r2\n", IndexBase::Zero).unwrap(), vec![3, 1, 2]);
}

#[test]
fn unknown_extension_and_missing_file() {
    let e = read_mesh(Path::new("mesh.stl")).unwrap_err();
    assert!(matches!(e.kind, K::UnknownFormat));
    check_message(&e, "mesh.stl");
    let e = read_mesh(Path::new("/nonexistent/dir/x.off")).unwrap_err();
    assert!(matches!(&e.kind, K::Io(io) if io.kind() == std::io::ErrorKind::NotFound));
    check_message(&e, "x.off");
}

#[test]
fn ground_truth_files_reject_bad_lines() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&str, &[u8], IndexBase, Check); 6] = [
        ("zero.vts", b"3\n1\n0\n", IndexBase::One, |k| matches!(k, K::ZeroInOneBased { line: 3 })),
        ("negative.vts", b"3\n-1\n", IndexBase::Zero, |k| {
            matches!(k, K::NegativeIndex { index: -1, line: Some(2), .. })
        }),
        ("word.vts", b"3\nfour\n", IndexBase::Zero, |k| matches!(k, K::BadNumber { line: 2, .. })),
        ("two_values.map", b"3\n4 5\n", IndexBase::Zero, |k| matches!(k, K::ExtraValues { line: 2, found: 2, .. })),
        ("too_big.map", b"99999999999\n", IndexBase::Zero, |k| matches!(k, K::BadNumber { line: 1, .. })),
        ("utf8.map", b"1\n\xff\n", IndexBase::Zero, |k| matches!(k, K::InvalidUtf8 { line: 2 })),
    ];
    for (name, bytes, base, expected) in cases {
        let p = dir.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        let e = if name.ends_with(".vts") { read_vts(&p, base) } else { read_point_map(&p, base) }.unwrap_err();
        assert!(expected(&e.kind), "{name}: {:?}", e.kind);
        check_message(&e, name);
    }
}

fn no_panic(bytes: &[u8]) {
    for f in [MeshFormat::Off, MeshFormat::Obj, MeshFormat::Ply] {
        let _ = parse_mesh(bytes, f, Path::new("p"));
    }
    let _ = parse_index_file(bytes, IndexBase::One);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        no_panic(&bytes);
    }

    /// Random tails behind valid-looking heads reach past the magic-number checks.
    #[test]
    fn random_bodies_never_panic(head in 0usize..5, body in proptest::collection::vec(
        prop_oneof![Just(b' '), Just(b'\n'), Just(b'-'), Just(b'3'), Just(b'0'), Just(b'1'), Just(b'/'), Just(b'e'), any::<u8>()], 0..400)) {
        let heads: [&[u8]; 5] = [
            b"OFF\n",
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf ",
            b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n",
            b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list int uint vertex_indices\nend_header\n",
            b"ply\nformat binary_big_endian 1.0\nelement vertex 2\nproperty double x\nproperty double y\nproperty double z\nproperty list uchar uchar junk\nelement face 2\nproperty list uchar int vertex_index\nend_header\n",
        ];
        let bytes = [heads[head], &body[..]].concat();
        no_panic(&bytes);
    }
}

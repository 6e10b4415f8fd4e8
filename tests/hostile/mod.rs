//! The hostile-input corpus: 60 kinds of broken, strange or foreign mesh files (and things that
//! only look like mesh files), each with what every command must make of it. Written into a
//! folder by [`write_corpus`]; `tests/pipeline/hostile_inputs.rs` runs every mesh-reading command on it.
//!
//! The good meshes and the variants that must read fine are encodings of small generated
//! humanoids (500 vertices, one triangulation), so they are large enough for every command and
//! share their topology (the evaluation's ground truth).
#![allow(dead_code)]

use std::path::Path;

use neuromorph::math::Vec3;
use neuromorph::mesh::io::{encode_mesh, MeshFormat, PlyEncoding, Precision, WriteOptions};
use neuromorph::mesh::Mesh;
use neuromorph::shapes::{generate_with, FigureKind, GenerateConfig, GenerateOptions};
use rand::{RngCore, SeedableRng};

/// Vertices of the generated humanoids.
pub const VERTICES: usize = 500;

/// What the commands must make of a file.
#[derive(Debug, Clone, PartialEq)]
pub enum Expect {
    /// Read and processed like any good mesh.
    Good,
    /// Read fine (a scan row `ok`), refused by the commands that process meshes with one of
    /// these causes (lower-case substrings of the one-line error; the commands check in
    /// different orders, so a mesh that is both too small and degenerate may be either).
    Unusable(&'static [&'static str]),
    /// Refused when read, by every command, with this cause.
    Unreadable(&'static str),
    /// Not a file (a folder named like a mesh): folder walks pass it by; named as a mesh, a read
    /// error with this cause.
    NotAFile(&'static str),
}

/// One file of the corpus.
#[derive(Debug, Clone)]
pub struct Case {
    /// File name in the corpus folder (stems are unique: the per-pair commands name shapes by stem).
    pub name: String,
    /// What kind of input it is.
    pub what: &'static str,
    /// What must come of it.
    pub expect: Expect,
}

impl Case {
    /// File stem: the shape name.
    pub fn stem(&self) -> &str {
        self.name.rsplit_once('.').map_or(self.name.as_str(), |(s, _)| s)
    }
    /// Lower-case extension.
    pub fn ext(&self) -> String {
        self.name.rsplit_once('.').map_or(String::new(), |(_, e)| e.to_ascii_lowercase())
    }
    /// The causes a processing command may give (empty for good meshes).
    pub fn causes(&self) -> Vec<&'static str> {
        match &self.expect {
            Expect::Good => vec![],
            Expect::Unusable(c) => c.to_vec(),
            Expect::Unreadable(c) | Expect::NotAFile(c) => vec![c],
        }
    }
    /// True when a folder walk lists it (every file and link; not a folder).
    pub fn listed(&self) -> bool {
        !matches!(self.expect, Expect::NotAFile(_))
    }
    /// True when the name can go on a line of a pair list (no newline in it).
    pub fn plain_name(&self) -> bool {
        !self.name.contains('\n')
    }
}

/// Humanoids sharing one triangulation, `VERTICES` vertices each.
pub fn humanoids(count: usize, seed: u64) -> Vec<Mesh> {
    let cfg = GenerateConfig::new(FigureKind::Humanoid, count, seed);
    let shapes = generate_with(&cfg, &GenerateOptions { target_vertices: VERTICES }).expect("humanoids");
    shapes.into_iter().map(|s| s.mesh).collect()
}

fn text(m: &Mesh, f: MeshFormat) -> String {
    let opts = WriteOptions { precision: Precision::F64, ply_encoding: PlyEncoding::Ascii };
    String::from_utf8(encode_mesh(m, f, &opts)).expect("text formats are UTF-8")
}

fn binary_ply(m: &Mesh) -> Vec<u8> {
    encode_mesh(
        m,
        MeshFormat::Ply,
        &WriteOptions { precision: Precision::F32, ply_encoding: PlyEncoding::BinaryLittleEndian },
    )
}

fn scaled(m: &Mesh, s: f64) -> Mesh {
    m.with_vertices(m.vertices().iter().map(|v| v * s).collect()).unwrap()
}

fn utf16le(s: &str) -> Vec<u8> {
    s.encode_utf16().flat_map(|u| u.to_le_bytes()).collect()
}

/// The first `n` lines of `s` (with their newlines).
fn lines(s: &str, n: usize) -> String {
    s.split_inclusive('\n').take(n).collect()
}

/// `s` with line `k` (0-based) replaced by `with`.
fn replace_line(s: &str, k: usize, with: &str) -> String {
    s.split_inclusive('\n').enumerate().map(|(i, l)| if i == k { format!("{with}\n") } else { l.to_string() }).collect()
}

/// `s` with its last line replaced by `with`.
fn replace_last_line(s: &str, with: &str) -> String {
    replace_line(s, s.trim_end().lines().count() - 1, with)
}

/// Writes the corpus into `dir` (created) and returns its cases, in no particular order.
pub fn write_corpus(dir: &Path) -> Vec<Case> {
    std::fs::create_dir_all(dir).unwrap();
    let h = humanoids(3, 17);
    let (a, b, c) = (&h[0], &h[1], &h[2]);
    let off = text(a, MeshFormat::Off);
    let obj = text(b, MeshFormat::Obj);
    let ply = binary_ply(c);
    let nv = a.n_vertices();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(20240917);
    // A PNG signature and random bytes: binary data with a mesh extension.
    let mut garbage = b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR".to_vec();
    let mut noise = vec![0u8; 4096];
    rng.fill_bytes(&mut noise);
    garbage.extend_from_slice(&noise);

    let mut cases: Vec<Case> = Vec::new();
    let mut file = |name: &str, what: &'static str, bytes: Vec<u8>, expect: Expect| {
        std::fs::write(dir.join(name), bytes).unwrap();
        cases.push(Case { name: name.to_string(), what, expect });
    };
    use Expect::*;

    // ---- good, and variants that must read as well as the good ones ----
    file("good_a.off", "a valid OFF mesh", off.clone().into_bytes(), Good);
    file("good_b.obj", "a valid OBJ mesh", obj.clone().into_bytes(), Good);
    file("good_c.ply", "a valid binary PLY mesh", ply.clone(), Good);
    file("crlf_off.off", "Windows (CRLF) line ends", off.replace('\n', "\r\n").into_bytes(), Good);
    file("crlf_obj.obj", "Windows (CRLF) line ends", obj.replace('\n', "\r\n").into_bytes(), Good);
    file("cr_only_off.off", "classic Mac OS (CR) line ends", off.replace('\n', "\r").into_bytes(), Good);
    file("cr_only_obj.obj", "classic Mac OS (CR) line ends", obj.replace('\n', "\r").into_bytes(), Good);
    let mixed: String = obj
        .split_inclusive('\n')
        .enumerate()
        .map(|(i, l)| if i % 2 == 1 { l.replace('\n', "\r\n") } else { l.to_string() })
        .collect();
    file("mixed_endings.obj", "CRLF and LF line ends mixed", mixed.into_bytes(), Good);
    file("utf8_bom_off.off", "UTF-8 byte-order mark", [b"\xEF\xBB\xBF".as_slice(), off.as_bytes()].concat(), Good);
    file("utf8_bom_obj.obj", "UTF-8 byte-order mark", [b"\xEF\xBB\xBF".as_slice(), obj.as_bytes()].concat(), Good);
    file(
        "latin1_comment.off",
        "a Latin-1 (not UTF-8) comment",
        [b"# cr\xe9\xe9 par l'\xe9quipe\n".as_slice(), off.as_bytes()].concat(),
        Good,
    );
    file(
        "ascii_crlf.ply",
        "ascii PLY with CRLF line ends",
        text(c, MeshFormat::Ply).replace('\n', "\r\n").into_bytes(),
        Good,
    );
    file("huge_coords.off", "coordinates around 1e30", text(&scaled(a, 1e30), MeshFormat::Off).into_bytes(), Good);
    let (va, fa) = a.clone().into_parts();
    let shifted: Vec<Vec3> = va.iter().map(|p| p + Vec3::new(5.0, 0.0, 0.0)).collect();
    let two = Mesh::new(
        [va.clone(), shifted].concat(),
        [fa.clone(), fa.iter().map(|t| t.map(|i| i + nv as u32)).collect()].concat(),
    )
    .unwrap();
    file(
        "two_components.off",
        "two disjoint bodies (handled: geodesics +inf between them)",
        text(&two, MeshFormat::Off).into_bytes(),
        Good,
    );
    file("UPPER_EXT.OFF", "upper-case extension", off.clone().into_bytes(), Good);

    // ---- refused when read ----
    file("empty_off.off", "empty file", vec![], Unreadable("empty file"));
    file("empty_obj.obj", "empty file", vec![], Unreadable("no vertex"));
    file("empty_ply.ply", "empty file", vec![], Unreadable("empty file"));
    file("blank_lines.off", "only whitespace and blank lines", b"  \n\n\t\r\n".to_vec(), Unreadable("empty file"));
    file("garbage_off.off", "binary data (a PNG) named .off", garbage.clone(), Unreadable("expected off"));
    file("garbage_obj.obj", "binary data (a PNG) named .obj", garbage.clone(), Unreadable("nul byte"));
    file("garbage_ply.ply", "binary data (a PNG) named .ply", garbage, Unreadable("invalid utf-8"));
    file(
        "truncated_header_off.off",
        "ends inside the header",
        format!("OFF\n{nv}").into_bytes(),
        Unreadable("file ends before the vertex/face counts"),
    );
    file(
        "truncated_vertices.off",
        "ends after 10 of the vertices",
        lines(&off, 12).into_bytes(),
        Unreadable("file ends after 10 of"),
    );
    let cut = off.rfind(' ').unwrap();
    file(
        "truncated_face.off",
        "ends in the middle of the last face",
        off.as_bytes()[..cut].to_vec(),
        Unreadable("face needs 3 values"),
    );
    file(
        "truncated_header_ply.ply",
        "ends inside the PLY header",
        b"ply\nformat binary_little_endian 1.0\nelement vertex 300\nprop".to_vec(),
        Unreadable("no 'end_header'"),
    );
    let header_len = ply.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    file(
        "truncated_payload.ply",
        "binary PLY cut in the middle of the vertices",
        ply[..header_len + 12 * 100 + 5].to_vec(),
        Unreadable("file ends after"),
    );
    file("nan.off", "a NaN coordinate", replace_line(&off, 4, "0.1 nan 0.3").into_bytes(), Unreadable("non-finite"));
    let inf_obj = obj.replacen("\nv ", "\nv -inf ", 1);
    file("inf.obj", "an infinite coordinate", inf_obj.into_bytes(), Unreadable("non-finite"));
    let mut nan_ply = ply.clone();
    nan_ply[header_len + 12 * 7 + 4..header_len + 12 * 7 + 8].copy_from_slice(&f32::NAN.to_le_bytes());
    file("nan_binary.ply", "a NaN coordinate in binary PLY", nan_ply, Unreadable("non-finite"));
    let last_face = off.trim_end().rsplit('\n').next().unwrap().to_string();
    let bad_face = |with: &str| {
        let mut t: Vec<&str> = last_face.split(' ').collect();
        t[3] = with;
        t.join(" ")
    };
    file(
        "index_out_of_range.off",
        "a face index past the last vertex",
        replace_last_line(&off, &bad_face(&nv.to_string())).into_bytes(),
        Unreadable("refers to vertex"),
    );
    file(
        "negative_index_off.off",
        "a negative face index",
        replace_last_line(&off, &bad_face("-7")).into_bytes(),
        Unreadable("negative index"),
    );
    let mut neg_ply = ply.clone();
    let n = neg_ply.len();
    neg_ply[n - 4..].copy_from_slice(&(-5i32).to_le_bytes());
    file("negative_index_ply.ply", "a negative face index in binary PLY", neg_ply, Unreadable("negative index"));
    file(
        "relative_too_far.obj",
        "a relative (negative) OBJ index before the first vertex",
        format!("{obj}f -1 -2 -999999\n").into_bytes(),
        Unreadable("refers to vertex"),
    );
    file(
        "huge_count_off.off",
        "declares 10^12 vertices",
        replace_line(&off, 1, &format!("1000000000000 {} 0", a.n_faces())).into_bytes(),
        Unreadable("exceeds the maximum"),
    );
    let ply_text = String::from_utf8_lossy(&ply[..header_len]).to_string();
    let faces_line = ply_text.lines().find(|l| l.starts_with("element face")).unwrap().to_string();
    let huge_ply =
        [ply_text.replace(&faces_line, "element face 1000000000000").as_bytes(), &ply[header_len..]].concat();
    file("huge_count_ply.ply", "declares 10^12 faces", huge_ply, Unreadable("exceeds the maximum"));
    file(
        "huge_arity.off",
        "a face declaring 10^12 corners",
        replace_last_line(&off, &last_face.replacen('3', "1000000000000", 1)).into_bytes(),
        Unreadable("needs 1000000000000 values"),
    );
    file(
        "utf16_bom_off.off",
        "UTF-16 text with a byte-order mark",
        [b"\xFF\xFE".as_slice(), &utf16le(&off)].concat(),
        Unreadable("utf-16"),
    );
    file(
        "utf16_bom_obj.obj",
        "UTF-16 text with a byte-order mark",
        [b"\xFF\xFE".as_slice(), &utf16le(&obj)].concat(),
        Unreadable("utf-16"),
    );
    file("utf16_no_bom.obj", "UTF-16 text without a byte-order mark", utf16le(&obj), Unreadable("utf-16"));
    file("ply_named.off", "PLY content with the extension .off", ply.clone(), Unreadable("looks like ply"));
    file(
        "off_named.ply",
        "OFF content with the extension .ply",
        off.clone().into_bytes(),
        Unreadable("looks like off"),
    );
    file(
        "obj_named.off",
        "OBJ content with the extension .off",
        obj.clone().into_bytes(),
        Unreadable("looks like obj"),
    );
    file(
        "long_token.off",
        "a one-megabyte number",
        format!("OFF\n4 1 0\n{}x 0 0\n", "1".repeat(1 << 20)).into_bytes(),
        Unreadable("bad number"),
    );
    file(
        "new\nline.off",
        "a newline in the file name (and a bad header)",
        b"OFX\n".to_vec(),
        Unreadable("expected off"),
    );

    // ---- read fine, refused by the commands that process meshes ----
    file(
        "one_triangle.off",
        "a single triangle",
        b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n".to_vec(),
        Unusable(&["too small", "fewer than"]),
    );
    let flat: Vec<Vec3> = va.iter().map(|p| Vec3::new(p.x + p.y + p.z, 0.0, 0.0)).collect();
    file(
        "zero_area.off",
        "every face degenerate (collinear vertices)",
        text(&a.with_vertices(flat).unwrap(), MeshFormat::Off).into_bytes(),
        Unusable(&["degenerate", "zero"]),
    );
    file(
        "repeated_index.off",
        "every face repeats a vertex",
        b"OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 0 1\n3 1 1 2\n3 2 2 3\n3 3 3 0\n".to_vec(),
        Unusable(&["too small", "degenerate", "repeats a vertex", "fewer than"]),
    );
    file(
        "no_faces.off",
        "vertices and no face",
        lines(&replace_line(&off, 1, &format!("{nv} 0 0")), 2 + nv).into_bytes(),
        Unusable(&["too small", "zero"]),
    );
    let points: String = obj.lines().filter(|l| l.starts_with("v ")).map(|l| format!("{l}\n")).collect();
    file("points.obj", "a point cloud (vertices only)", points.into_bytes(), Unusable(&["too small", "zero"]));
    let (mut vf, mut ff) = a.clone().into_parts();
    let [e0, e1, _] = ff[0];
    vf.push(Vec3::new(3.0, 3.0, 3.0));
    ff.push([e0, e1, vf.len() as u32 - 1]);
    file(
        "fin.off",
        "an edge shared by three faces (non-manifold)",
        text(&Mesh::new(vf, ff).unwrap(), MeshFormat::Off).into_bytes(),
        Unusable(&["edge-manifold"]),
    );
    // Two bodies glued at one vertex: the body and its mirror image in the plane x = x0 through
    // vertex 0, which both keep (faces reversed, so the mirror's face normals point outwards).
    let mut vb = va.clone();
    let map2 = |i: u32| if i == 0 { 0 } else { i + nv as u32 - 1 };
    vb.extend(va.iter().skip(1).map(|p| Vec3::new(2.0 * va[0].x - p.x, p.y, p.z)));
    let fb: Vec<[u32; 3]> = fa.iter().copied().chain(fa.iter().map(|t| [map2(t[0]), map2(t[2]), map2(t[1])])).collect();
    file(
        "bowtie.off",
        "two bodies sharing one vertex (non-manifold vertex)",
        text(&Mesh::new(vb, fb).unwrap(), MeshFormat::Off).into_bytes(),
        Unusable(&["vertex-manifold", "edge-manifold"]),
    );
    let (vd, mut fd) = a.clone().into_parts();
    fd.push(fd[0]);
    file(
        "duplicate_face.off",
        "a face listed twice",
        text(&Mesh::new(vd, fd).unwrap(), MeshFormat::Off).into_bytes(),
        Unusable(&["edge-manifold"]),
    );
    file(
        "overflow_coords.off",
        "coordinates around 1e300 (the area overflows)",
        text(&scaled(a, 1e300), MeshFormat::Off).into_bytes(),
        Unusable(&["too large", "overflowing"]),
    );
    file(
        "tiny_coords.off",
        "coordinates around 1e-300 (the area underflows)",
        text(&scaled(a, 1e-300), MeshFormat::Off).into_bytes(),
        Unusable(&["degenerate", "zero"]),
    );

    // ---- not plain files ----
    #[cfg(unix)]
    {
        use std::os::unix::fs::{symlink, PermissionsExt};
        symlink("good_a.off", dir.join("link_to_good.off")).unwrap();
        cases.push(Case { name: "link_to_good.off".into(), what: "a symbolic link to a good mesh", expect: Good });
        symlink("nowhere.off", dir.join("dangling.off")).unwrap();
        cases.push(Case {
            name: "dangling.off".into(),
            what: "a dangling symbolic link",
            expect: Unreadable("broken symbolic link"),
        });
        symlink("loop.off", dir.join("loop.off")).unwrap();
        cases.push(Case {
            name: "loop.off".into(),
            what: "a symbolic link to itself",
            expect: Unreadable("broken symbolic link"),
        });
        // As root (CI containers) permissions do not bite: the file is then read like any other.
        let unreadable = dir.join("unreadable.off");
        std::fs::write(&unreadable, &off).unwrap();
        std::fs::set_permissions(&unreadable, std::fs::Permissions::from_mode(0o000)).unwrap();
        let root = std::fs::read(&unreadable).is_ok();
        let expect = if root { Good } else { Unreadable("permission denied") };
        cases.push(Case { name: "unreadable.off".into(), what: "no read permission (mode 000)", expect });
    }
    std::fs::create_dir_all(dir.join("folder.off")).unwrap();
    cases.push(Case {
        name: "folder.off".into(),
        what: "a folder named like a mesh",
        expect: NotAFile("is a directory"),
    });
    cases
}

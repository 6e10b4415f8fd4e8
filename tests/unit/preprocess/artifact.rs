//! Unit tests of `src/preprocess/artifact.rs`.

use neuromorph::geometry::geodesic::{distance_matrix, GeodesicMethod};
use neuromorph::geometry::NormalizeParams;
use neuromorph::math::Vec3;
use neuromorph::mesh::Mesh;
use neuromorph::preprocess::artifact::*;
use neuromorph::preprocess::error::ArtifactErrorKind as Kind;
use safetensors::tensor::{Dtype, SafeTensors};

/// Two disjoint tetrahedra (so the geodesics hold +inf), one remeshing per tetrahedron.
fn artifact() -> ShapeArtifact {
    let v = [
        [0., 0., 0.],
        [1., 0., 0.],
        [0., 1., 0.],
        [0., 0., 1.],
        [5., 0., 0.],
        [6., 0., 0.],
        [5., 1., 0.],
        [5., 0., 1.],
    ];
    let tet = [[0u32, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
    let faces: Vec<[u32; 3]> = tet
        .iter()
        .chain(tet.iter())
        .enumerate()
        .map(|(k, t)| {
            let o = if k < 4 { 0 } else { 4 };
            [t[0] + o, t[1] + o, t[2] + o]
        })
        .collect();
    // Coordinates with full f64 precision must survive bit for bit.
    let mut sub = Mesh::from_arrays(&v, &faces).unwrap();
    sub = sub.with_vertices(sub.vertices().iter().map(|p| p * (1.0 / 3.0) + Vec3::repeat(0.1)).collect()).unwrap();
    let geodesics = distance_matrix(&sub, GeodesicMethod::FastMarching).unwrap();
    assert!(geodesics.get(0, 5).is_infinite());
    ShapeArtifact {
        name: "tr_reg_000".into(),
        source_hash: neuromorph::preprocess::source_hash(b"file bytes"),
        params: serde_json::json!({"target_vertices": 8, "seed": 3}),
        full_vertex_count: 20,
        normalization: Some(NormalizeParams { center: [0.1 + 0.2, -9.1416561147227e-16, 1.0 / 3.0], scale: 0.123 }),
        sub,
        samples: vec![0, 2, 4, 6, 8, 10, 12, 19],
        remeshings: vec![
            Remeshing { idx: vec![0, 1, 2, 3], faces: tet.to_vec() },
            Remeshing { idx: vec![4, 5, 6], faces: vec![[0, 1, 2]] },
            Remeshing { idx: vec![], faces: vec![] },
        ],
        geodesics,
    }
}

fn raw(tensors: &[(&str, Owned)], meta: &[(&str, &str)]) -> Vec<u8> {
    let meta = meta.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
    safetensors::tensor::serialize(tensors.iter().map(|(k, t)| (*k, t)), Some(meta)).unwrap()
}

#[test]
fn save_load_round_trip_exact() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("shape.safetensors");
    let a = artifact();
    a.save(&path).unwrap();
    let b = ShapeArtifact::load(&path).unwrap();
    assert_eq!(a, b);
    for (p, q) in a.sub.vertices().iter().zip(b.sub.vertices()) {
        assert_eq!(p.x.to_bits(), q.x.to_bits());
    }
    assert!(b.geodesics.get(1, 6).is_infinite());
    // Saving again gives the same bytes (deterministic header order).
    assert_eq!(std::fs::read(&path).unwrap(), a.to_bytes(&path).unwrap());
    // Only the artifact is left in the folder (atomic write cleaned up).
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn load_rejects_bad_files_naming_them() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.safetensors");
    let good = artifact().to_bytes(&path).unwrap();
    let check = |bytes: &[u8], want: &str| {
        std::fs::write(&path, bytes).unwrap();
        let e = ShapeArtifact::load(&path).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("bad.safetensors") && msg.contains(want), "{msg:?} should mention {want:?}");
    };
    check(&good[..good.len() - 3], "not a valid safetensors file");
    check(b"", "not a valid safetensors file");
    // One flipped bit in the geodesics (the last tensor): valid safetensors, caught by the checksum.
    let mut flipped = good.clone();
    let at = flipped.len() - 5;
    flipped[at] ^= 0x04;
    check(&flipped, "checksum mismatch");

    // Rebuild the file tensor by tensor with one thing broken each time.
    let st = SafeTensors::deserialize(&good).unwrap();
    let (_, header) = SafeTensors::read_metadata(&good).unwrap();
    // Rebuilt without the checksum (as another writer would), so each broken part is what fails.
    let meta: Vec<(String, String)> = header
        .metadata()
        .clone()
        .unwrap()
        .into_iter()
        .filter(|(k, _)| k != neuromorph::tensor_file::CHECKSUM_KEY)
        .collect();
    let owned = |name: &str| {
        let t = st.tensor(name).unwrap();
        Owned { dtype: t.dtype(), shape: t.shape().to_vec(), bytes: t.data().to_vec() }
    };
    let names: Vec<String> = st.names().into_iter().map(String::from).collect();
    let rebuild = |replace: &str, with: Option<Owned>, extra_meta: &[(&str, &str)]| {
        let mut ts: Vec<(&str, Owned)> = Vec::new();
        for n in &names {
            if n != replace {
                ts.push((n.as_str(), owned(n)));
            }
        }
        if let Some(t) = with {
            ts.push((replace, t));
        }
        let mut m: Vec<(&str, &str)> = meta.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
        for (k, v) in extra_meta {
            m.retain(|(kk, _)| kk != k);
            m.push((k, v));
        }
        raw(&ts, &m)
    };
    let mut faces = owned("sub.faces");
    faces.bytes[0..8].copy_from_slice(&8i64.to_le_bytes());
    check(&rebuild("sub.faces", Some(faces), &[]), "sub.faces\" holds index 8 at position 0, but the bound is 8");
    let mut idx = owned("remesh.1.faces");
    idx.bytes[16..24].copy_from_slice(&(-1i64).to_le_bytes());
    check(&rebuild("remesh.1.faces", Some(idx), &[]), "index -1");
    let mut samples = owned("samples");
    samples.bytes[0..8].copy_from_slice(&20i64.to_le_bytes());
    check(&rebuild("samples", Some(samples), &[]), "bound is 20");
    check(&rebuild("geodesics", None, &[]), "\"geodesics\" is missing");
    let g = owned("geodesics");
    let g64 = Owned { dtype: Dtype::F64, shape: vec![4, 8], bytes: g.bytes.clone() };
    check(&rebuild("geodesics", Some(g64), &[]), "dtype F64, expected F32");
    let g_wrong = Owned { dtype: Dtype::F32, shape: vec![4, 16], bytes: g.bytes };
    check(&rebuild("geodesics", Some(g_wrong), &[]), "shape [4, 16], expected [8, 8]");
    let v = owned("sub.vertices");
    let v_wrong = Owned { dtype: Dtype::F64, shape: vec![6, 4], bytes: v.bytes };
    check(&rebuild("sub.vertices", Some(v_wrong), &[]), "expected [rows, 3]");
    check(&rebuild("", None, &[("format_version", "2")]), "version \"2\"");
    check(&rebuild("", None, &[("format", "other")]), "format \"other\"");
    check(&rebuild("", None, &[("n_remeshings", "2")]), "unexpected tensor \"remesh.2");
    check(&rebuild("", None, &[("n_remeshings", "4")]), "\"remesh.3.idx\" is missing");
    check(&rebuild("", None, &[("params", "{oops")]), "metadata key \"params\"");
    check(&rebuild("normalization", None, &[]), "\"normalization\" is missing");
    check(&rebuild("", None, &[("normalized", "yes")]), "metadata key \"normalized\"");
    let extra = Owned { dtype: Dtype::F32, shape: vec![1], bytes: vec![0; 4] };
    check(&rebuild("junk", Some(extra), &[]), "unexpected tensor \"junk\"");
    // The untouched rebuild loads.
    std::fs::write(&path, rebuild("", None, &[])).unwrap();
    assert_eq!(ShapeArtifact::load(&path).unwrap(), artifact());
    let missing = ShapeArtifact::load(&dir.path().join("nope.safetensors")).unwrap_err();
    assert!(missing.to_string().contains("nope.safetensors"));
}

#[test]
fn save_rejects_inconsistent_parts() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("x.safetensors");
    let mut a = artifact();
    a.samples[7] = 20;
    assert!(matches!(a.save(&path).unwrap_err().kind, Kind::IndexOutOfRange { .. }));
    let mut a = artifact();
    a.remeshings[1].faces[0][2] = 3;
    assert!(matches!(a.save(&path).unwrap_err().kind, Kind::IndexOutOfRange { .. }));
    let mut a = artifact();
    a.geodesics.n = 7;
    assert!(matches!(a.save(&path).unwrap_err().kind, Kind::Shape { .. }));
    assert!(!path.exists());
}

//! Any bytes: the obj reader returns Ok or a typed error, never panics, and whatever it accepts
//! survives our own write/read round trip unchanged (f64, so bit-exact).
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use neuromorph::mesh::io::{encode_mesh, parse_mesh, MeshFormat, PlyEncoding, Precision, WriteOptions};

fuzz_target!(|data: &[u8]| {
    let origin = Path::new("fuzz.obj");
    let Ok(mesh) = parse_mesh(data, MeshFormat::Obj, origin) else { return };
    for ply_encoding in [PlyEncoding::Ascii, PlyEncoding::BinaryLittleEndian] {
        let opts = WriteOptions { precision: Precision::F64, ply_encoding };
        let bytes = encode_mesh(&mesh, MeshFormat::Obj, &opts);
        let back = parse_mesh(&bytes, MeshFormat::Obj, origin).expect("own output must read back");
        assert_eq!(back, mesh);
    }
});

//! Any bytes: the off reader returns Ok or a typed error, never panics, and whatever it accepts
//! survives our own write/read round trip unchanged (f64, so bit-exact).
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use neuromorph::mesh::io::{encode_mesh, parse_mesh, MeshFormat, PlyEncoding, Precision, WriteOptions};

fuzz_target!(|data: &[u8]| {
    let origin = Path::new("fuzz.off");
    let Ok(mesh) = parse_mesh(data, MeshFormat::Off, origin) else { return };
    for ply_encoding in [PlyEncoding::Ascii, PlyEncoding::BinaryLittleEndian] {
        let opts = WriteOptions { precision: Precision::F64, ply_encoding };
        let bytes = encode_mesh(&mesh, MeshFormat::Off, &opts);
        let back = parse_mesh(&bytes, MeshFormat::Off, origin).expect("own output must read back");
        assert_eq!(back, mesh);
    }
});

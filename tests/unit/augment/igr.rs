//! Unit tests of `src/augment/igr.rs`.

use neuromorph::augment::igr::*;
use neuromorph::mesh::Mesh;

#[test]
fn npy_header_and_payload() {
    let mesh = Mesh::from_arrays(&[[0., 0., 0.], [1., 0., 0.], [0., 1., 0.]], &[[0, 1, 2]]).unwrap();
    let c = igr_cloud(&mesh, 10, 1).unwrap();
    let bytes = encode_npy(&c).unwrap();
    assert_eq!(&bytes[..6], b"\x93NUMPY");
    let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let header = std::str::from_utf8(&bytes[10..10 + header_len]).unwrap();
    assert!(header.contains("'descr': '<f4'") && header.contains("'shape': (10, 6,"), "{header}");
    assert!(header.contains("'fortran_order': False"));
    assert_eq!(bytes.len(), 10 + header_len + 10 * 6 * 4);
    let first = f32::from_le_bytes(bytes[10 + header_len..14 + header_len].try_into().unwrap());
    assert_eq!(first, c.rows[0][0]);
    let mean: f64 = c.rows.iter().map(|r| r[0] as f64).sum::<f64>() / 10.0;
    assert!(mean.abs() < 1e-6);
    assert!(c.rows.iter().all(|r| r[5] == 1.0));
}

#[test]
fn split_json_is_nested_and_sorted() {
    let mut s = IgrSplit::default();
    s.add("d", "c", "b", "b_to_a_t0.5");
    s.add("d", "c", "a", "a");
    assert_eq!(s.len(), 2);
    assert_eq!(s.to_json().to_string(), r#"{"d":{"c":{"a":["a"],"b":["b_to_a_t0.5"]}}}"#);
}

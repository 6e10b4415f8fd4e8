//! Unit tests of `src/mesh/io/correspondence.rs`.

use neuromorph::mesh::io::correspondence::*;
use neuromorph::mesh::io::MeshIoErrorKind;

#[test]
fn bases() {
    assert_eq!(parse_index_file(b"3\n1\n\n2\n", IndexBase::One).unwrap(), vec![2, 0, 1]);
    assert_eq!(parse_index_file(b"0\r\n5\n", IndexBase::Zero).unwrap(), vec![0, 5]);
    assert!(matches!(parse_index_file(b"1\n0\n", IndexBase::One), Err(MeshIoErrorKind::ZeroInOneBased { line: 2 })));
    assert!(matches!(parse_index_file(b"1 2\n", IndexBase::Zero), Err(MeshIoErrorKind::ExtraValues { line: 1, .. })));
    assert!(matches!(parse_index_file(b"-1\n", IndexBase::Zero), Err(MeshIoErrorKind::NegativeIndex { .. })));
    assert!(validate_indices(&[0, 4], 5).is_ok());
    assert!(matches!(validate_indices(&[0, 5], 5), Err(MeshIoErrorKind::IndexOutOfRange { entry: 1, .. })));
}

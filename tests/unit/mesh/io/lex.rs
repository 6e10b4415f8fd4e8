//! Unit tests of `src/mesh/io/lex.rs`.

use neuromorph::mesh::io::lex::*;
use neuromorph::mesh::io::MeshIoErrorKind;

#[test]
fn lines_numbers_and_comments() {
    let mut l = Lines::new(b"a\r\n\n# c\n b # x\nlast");
    assert_eq!(l.next_content(), Some((1, &b"a"[..])));
    assert_eq!(l.next_content(), Some((4, &b" b "[..])));
    assert_eq!(l.next_content(), Some((5, &b"last"[..])));
    assert_eq!(l.next_content(), None);
    // Lone CRs end lines too; CRLF is one line end, not two.
    let mut l = Lines::new(b"a\rb\r\nc\n\rd");
    let all: Vec<_> = std::iter::from_fn(|| l.next_line()).collect();
    assert_eq!(all, [(1, &b"a"[..]), (2, b"b"), (3, b"c"), (4, b""), (5, b"d")]);
}

#[test]
fn encodings_and_formats() {
    assert_eq!(text(b"\xEF\xBB\xBFOFF").unwrap(), b"OFF");
    assert_eq!(text(b"OFF\n").unwrap(), b"OFF\n");
    assert!(
        matches!(text(b"\xFF\xFEO\0F\0F\0"), Err(MeshIoErrorKind::Encoding { encoding }) if encoding.starts_with("UTF-16"))
    );
    assert!(matches!(text(b"\xFE\xFF\0O"), Err(MeshIoErrorKind::Encoding { .. })));
    assert!(
        matches!(text(b"v\0 \x001\0"), Err(MeshIoErrorKind::Encoding { encoding }) if encoding.contains("no byte-order"))
    );
    assert!(matches!(text(b"\0v\0 "), Err(MeshIoErrorKind::Encoding { .. })));
    assert!(text(b"ply\n\0\0\0\0").is_ok());
    assert_eq!(looks_like(b"# c\nply\nformat"), Some("PLY"));
    assert_eq!(looks_like(b"COFF 3 1 0"), Some("OFF"));
    assert_eq!(looks_like(b"v 0 0 0"), Some("OBJ"));
    assert_eq!(looks_like(b"\x01\x02"), None);
    assert_eq!(format_hint(b"ply\n", "PLY"), "");
    assert!(format_hint(b"ply\n", "OFF").contains("looks like PLY"));
}

#[test]
fn integers() {
    assert_eq!(parse_int(b"-12", 1).unwrap(), -12);
    assert_eq!(parse_int(b"+7", 1).unwrap(), 7);
    assert_eq!(parse_int(b"99999999999999999999999", 1).unwrap(), i64::MAX);
    assert!(matches!(parse_int(b"1.0", 3), Err(MeshIoErrorKind::BadNumber { line: 3, .. })));
    assert!(matches!(parse_int(b"-", 3), Err(MeshIoErrorKind::BadNumber { .. })));
    assert!(matches!(parse_int(b"\xff", 2), Err(MeshIoErrorKind::InvalidUtf8 { line: 2 })));
    assert_eq!(capped_capacity(1_000_000_000_000, 100, 6), 16);
}

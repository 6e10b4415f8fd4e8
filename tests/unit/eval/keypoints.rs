//! Unit tests of `src/eval/keypoints.rs`.

use neuromorph::eval::error::EvalError;
use neuromorph::eval::keypoints::*;
use std::path::Path;

#[test]
fn parse_share_and_errors() {
    let p = Path::new("a.txt");
    let a = Keypoints::parse("# head\n3 10\n\n1 5 # nose\n7 2\n", p).unwrap();
    let b = Keypoints::parse("1 50\n7 20\n9 0\n", p).unwrap();
    assert_eq!(a.shared_with(&b), (vec![1, 7], vec![5, 2], vec![50, 20]));
    assert_eq!(a.max_vertex(), Some(10));
    assert!(matches!(Keypoints::parse("1 2\n1 3\n", p), Err(EvalError::Parse { line: 2, .. })));
    assert!(matches!(Keypoints::parse("1\n", p), Err(EvalError::Parse { line: 1, .. })));
    assert!(matches!(Keypoints::parse("1 -2\n", p), Err(EvalError::Parse { line: 1, .. })));
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("k.txt");
    a.write(&f).unwrap();
    assert_eq!(Keypoints::read(&f).unwrap(), a);
}

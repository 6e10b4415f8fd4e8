//! Unit tests of `src/eval/correspondence.rs`.

use neuromorph::eval::correspondence::*;
use neuromorph::eval::error::EvalError;
use neuromorph::mesh::io::IndexBase;

#[test]
fn roundtrip_and_checks() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("0_to_1");
    let m = PointMap::new(vec![2, 0, 1, 1], 3).unwrap();
    m.write(&p).unwrap();
    assert_eq!(PointMap::read(&p, IndexBase::Zero, 4, 3).unwrap(), m);
    assert!(matches!(PointMap::read(&p, IndexBase::Zero, 5, 3), Err(EvalError::MapLength { got: 4, .. })));
    assert!(matches!(
        PointMap::read(&p, IndexBase::Zero, 4, 2),
        Err(EvalError::IndexOutOfRange { entry: 0, index: 2, .. })
    ));
    assert!(PointMap::new(vec![3], 3).is_err());
    let back = PointMap::new(vec![1, 2, 0], 4).unwrap();
    assert_eq!(m.then(&back).unwrap().as_slice(), &[0, 1, 2, 2]);
    assert_eq!(PointMap::identity(3).then(&back), Some(back.clone()));
    assert!(back.then(&back).is_none());
    assert_eq!(expand_pair_pattern("{source_num}_to_{target_num}", "camel-gallop-01", "camel-gallop-10"), "1_to_10");
    assert_eq!(expand_pair_pattern("{source}_to_{target}.txt", "a00", "b"), "a00_to_b.txt");
    assert_eq!(expand_pair_pattern("{source_num}", "x000", ""), "0");
}

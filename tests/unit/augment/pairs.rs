//! Unit tests of `src/augment/pairs.rs`.

use neuromorph::augment::pairs::*;
use neuromorph::mesh::Mesh;

fn names(n: usize) -> Vec<String> {
    (0..n).map(|i| format!("s{i}")).collect()
}

#[test]
fn counts_and_order_of_the_pair_choices() {
    let n = names(5);
    assert_eq!(PairChoice::Unordered.pairs(&n, &[]).unwrap().len(), 10);
    assert_eq!(PairChoice::Ordered.pairs(&n, &[]).unwrap().len(), 20);
    let l = PairChoice::List(vec![["s3".into(), "s1".into()]]);
    assert_eq!(l.pairs(&n, &[]).unwrap(), [(3, 1)]);
    assert!(PairChoice::List(vec![["s3".into(), "x".into()]]).pairs(&n, &[]).is_err());
    // 1-D "descriptors": each shape's nearest are its neighbours on the line.
    let d: Vec<Option<Vec<f64>>> = [0.0, 1.0, 3.0, 7.0, 8.0].iter().map(|&x| Some(vec![x])).collect();
    let p = PairChoice::Nearest(2).pairs(&n, &d).unwrap();
    assert_eq!(p, [(0, 1), (0, 2), (1, 0), (1, 2), (2, 1), (2, 0), (3, 4), (3, 2), (4, 3), (4, 2)]);
    let mut d2 = d.clone();
    d2[1] = None;
    let p = PairChoice::Nearest(1).pairs(&n, &d2).unwrap();
    assert_eq!(p, [(0, 2), (2, 0), (3, 4), (4, 3)]);
}

#[test]
fn d2_ignores_rigid_motion_and_scale_and_sees_pose() {
    let v: Vec<[f64; 3]> =
        (0..8).map(|i| [(i & 1) as f64 - 0.5, ((i >> 1) & 1) as f64 - 0.5, ((i >> 2) & 1) as f64 - 0.5]).collect();
    let f: Vec<[u32; 3]> = vec![
        [0, 2, 1],
        [1, 2, 3],
        [4, 5, 6],
        [5, 7, 6],
        [0, 1, 4],
        [1, 5, 4],
        [2, 6, 3],
        [3, 6, 7],
        [0, 4, 2],
        [2, 4, 6],
        [1, 3, 5],
        [3, 7, 5],
    ];
    let mesh = Mesh::from_arrays(&v, &f).unwrap();
    let moved =
        Mesh::from_arrays(&v.iter().map(|p| [3.0 * p[2] + 1.0, 3.0 * p[0] - 2.0, 3.0 * p[1]]).collect::<Vec<_>>(), &f)
            .unwrap();
    let stretched = Mesh::from_arrays(&v.iter().map(|p| [4.0 * p[0], p[1], p[2]]).collect::<Vec<_>>(), &f).unwrap();
    let a = d2_descriptor(&mesh, 1).unwrap();
    let b = d2_descriptor(&moved, 1).unwrap();
    let c = d2_descriptor(&stretched, 1).unwrap();
    assert!((a.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    // Same seed, same sampled faces and weights: equal up to rounding of the moved points.
    assert!(l1(&a, &b) < 0.01, "{}", l1(&a, &b));
    assert!(l1(&a, &c) > 0.3, "{}", l1(&a, &c));
}

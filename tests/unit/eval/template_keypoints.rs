//! Unit tests of `src/eval/template_keypoints.rs`.

use neuromorph::eval::error::EvalError;
use neuromorph::eval::template_keypoints::*;
use neuromorph::math::Vec3;
use neuromorph::mesh::io::IndexBase;
use std::collections::BTreeSet;

/// A 10 × 10 grid in the plane z = 0, unit spacing.
fn grid() -> Vec<Vec3> {
    (0..100).map(|i| Vec3::new((i % 10) as f64, (i / 10) as f64, 0.0)).collect()
}

fn min_pairwise(points: &[Vec3], idx: &[usize]) -> f64 {
    let mut m = f64::INFINITY;
    for (a, &i) in idx.iter().enumerate() {
        for &j in &idx[a + 1..] {
            m = m.min((points[i] - points[j]).norm());
        }
    }
    m
}

#[test]
fn farthest_point_sampling_is_spread_and_deterministic() {
    let g = grid();
    let s = farthest_point_sample(&g, 4).unwrap();
    // The first is a corner (farthest from the centre; ties → lowest index: (0, 0)), then the
    // opposite corner, then the two others.
    assert_eq!(s, vec![0, 99, 9, 90]);
    let s9 = farthest_point_sample(&g, 9).unwrap();
    assert_eq!(&s9[..4], &s[..]);
    assert_eq!(s9.iter().collect::<BTreeSet<_>>().len(), 9);
    // Nine points on a 10 × 10 grid: spacing at least 4 (a 3 × 3 lattice of step 4.5 would
    // give 4.5; FPS is within a factor 2 of the optimum).
    assert!(min_pairwise(&g, &s9) >= 4.0, "{}", min_pairwise(&g, &s9));
    // Far better spread than the first nine indices (one row, spacing 1).
    assert_eq!(min_pairwise(&g, &(0..9).collect::<Vec<_>>()), 1.0);
    assert_eq!(farthest_point_sample(&g, 9).unwrap(), s9);
    // A translated copy gives the same choice (centred first).
    let moved: Vec<Vec3> = g.iter().map(|p| p + Vec3::new(100.0, -5.0, 3.0)).collect();
    assert_eq!(farthest_point_sample(&moved, 9).unwrap(), s9);
    // Coincident points: a duplicate is never chosen before every distinct point is.
    let mut dup = g.clone();
    dup.push(g[0]);
    let all = farthest_point_sample(&dup, 100).unwrap();
    assert!(!all.contains(&100));
    assert!(matches!(farthest_point_sample(&g, 101), Err(EvalError::KeypointCount { requested: 101, .. })));
    assert!(farthest_point_sample(&g, 0).unwrap().is_empty());
}

#[test]
fn dropping_is_seeded_exact_and_keeps_three_shared() {
    let names = ["a", "b", "c", "d", "e"];
    let ids: Vec<u64> = (0..20).map(|i| i * 7).collect();
    let o = drop_annotations(&names, &ids, 0.1, 42).unwrap();
    assert_eq!((o.requested, o.n_dropped(), o.refused), (10, 10, 0));
    assert_eq!(o, drop_annotations(&names, &ids, 0.1, 42).unwrap(), "same seed, same drops");
    assert_ne!(o.dropped, drop_annotations(&names, &ids, 0.1, 43).unwrap().dropped);
    assert!(o.dropped.iter().flatten().all(|k| ids.contains(k)));
    // Independent of the order of the shapes.
    let rev: Vec<&str> = names.iter().rev().copied().collect();
    let r = drop_annotations(&rev, &ids, 0.1, 42).unwrap();
    let back: Vec<_> = r.dropped.into_iter().rev().collect();
    assert_eq!(back, o.dropped);
    assert_eq!(drop_annotations(&names, &ids, 0.0, 42).unwrap().n_dropped(), 0);

    // Asking for almost everything: the floor of 3 shared keypoints per pair holds, and the
    // outcome says how many were refused.
    let o = drop_annotations(&names, &ids, 0.95, 7).unwrap();
    assert_eq!(o.requested, 95);
    assert!(o.n_dropped() < 95 && o.refused > 0, "{} dropped, {} refused", o.n_dropped(), o.refused);
    for s in 0..names.len() {
        for t in s + 1..names.len() {
            let shared = ids.iter().filter(|k| !o.dropped[s].contains(k) && !o.dropped[t].contains(k)).count();
            assert!(shared >= MIN_SHARED, "{s}-{t}: {shared}");
        }
    }
    // One shape alone keeps at least three.
    let o = drop_annotations(&["x"], &ids, 0.99, 1).unwrap();
    assert_eq!(o.n_dropped(), 20 - MIN_SHARED);
    assert!(drop_annotations(&names, &ids, 1.0, 1).is_err());
    assert!(drop_annotations(&names, &ids, -0.1, 1).is_err());
    assert!(drop_annotations(&names, &ids, f64::NAN, 1).is_err());
}

#[test]
fn derived_keypoints_follow_the_template() {
    let g = grid();
    let a = TemplateShape { points: (0..100).collect(), positions: g.clone() };
    // Shape b: template point k on vertex 99 − k.
    let b = TemplateShape { points: (0..100).rev().collect(), positions: g.iter().rev().copied().collect() };
    let d = derive_keypoints(&[("a", &a), ("b", &b)], 0, 4, 0.25, 3).unwrap();
    assert_eq!(d.ids, vec![0, 99, 9, 90]);
    assert_eq!(d.drops.n_dropped(), 2);
    for (kp, t) in d.keypoints.iter().zip([&a, &b]) {
        for (id, v) in kp.iter() {
            assert_eq!(v, t.points[id as usize]);
        }
    }
    let (shared, _, _) = d.keypoints[0].shared_with(&d.keypoints[1]);
    assert!(shared.len() >= MIN_SHARED);
    assert_eq!(d.keypoints[0].len() + d.keypoints[1].len(), 8 - 2);
    // The ids come from the reference shape: b's positions are a's reversed, so its FPS
    // starts at its own lowest index of the farthest corner.
    let d_b = derive_keypoints(&[("a", &a), ("b", &b)], 1, 4, 0.0, 3).unwrap();
    assert_eq!(d_b.ids, vec![0, 99, 9, 90]);
    assert!(derive_keypoints(&[("a", &a)], 1, 4, 0.0, 3).is_err());
    assert!(matches!(
        shape_keypoints(&[1, 2], &[0, 5], &BTreeSet::new()),
        Err(EvalError::KeypointCount { requested: 6, available: 2 })
    ));
}

#[test]
fn reading_checks_range_and_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = dir.path().join("m.off");
    std::fs::write(&mesh, "OFF\n4 2 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 1 2\n3 0 1 3\n").unwrap();
    let vts = dir.path().join("m.vts");
    std::fs::write(&vts, "1\n4\n2\n").unwrap();
    let t = TemplateShape::read(&mesh, &vts, IndexBase::One).unwrap();
    assert_eq!(t.points, vec![0, 3, 1]);
    assert_eq!(t.positions[1], Vec3::new(0.0, 0.0, 1.0));
    // 0-based, 4 is out of range for 4 vertices.
    let e = TemplateShape::read(&mesh, &vts, IndexBase::Zero).unwrap_err().to_string();
    assert!(e.contains("m.vts") && !e.contains('\n'), "{e}");
    let e = TemplateShape::read(&mesh, &dir.path().join("none.vts"), IndexBase::One).unwrap_err().to_string();
    assert!(e.contains("none.vts"), "{e}");
    let e = TemplateShape::read(&dir.path().join("none.off"), &vts, IndexBase::One).unwrap_err().to_string();
    assert!(e.contains("none.off"), "{e}");
    assert_eq!(common_length([5, 3, 3, 5, 4]), Some(5));
    assert_eq!(common_length([3, 5, 5]), Some(5));
    assert_eq!(common_length([]), None);
}

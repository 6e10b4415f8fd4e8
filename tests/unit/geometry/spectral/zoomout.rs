//! Unit tests of `src/geometry/spectral/zoomout.rs`.

use faer::Mat;
use neuromorph::geometry::spectral::eigen::{laplace_eigen, EigenOptions};
use neuromorph::geometry::spectral::zoomout::*;
use neuromorph::math::Vec3;
use neuromorph::mesh::Mesh;

/// A bumpy, asymmetric height field on an (m+1)² grid.
fn bumpy(m: usize) -> Mesh {
    let mut v = Vec::new();
    for j in 0..=m {
        for i in 0..=m {
            let (x, y) = (i as f64 / m as f64, j as f64 / m as f64);
            v.push(Vec3::new(x + 0.2 * y * y, y, 0.3 * (3.0 * x + 1.0).sin() * (2.0 * y * y + x).cos() + 0.1 * x * y));
        }
    }
    let id = |i: usize, j: usize| (j * (m + 1) + i) as u32;
    let mut f = Vec::new();
    for j in 0..m {
        for i in 0..m {
            f.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            f.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    Mesh::new(v, f).unwrap()
}

#[test]
fn identity_stays_identity() {
    let mesh = bumpy(20);
    let e = laplace_eigen(&mesh, &EigenOptions::with_k(30)).unwrap();
    let id: Vec<u32> = (0..mesh.n_vertices() as u32).collect();
    let sched = ZoomOutSchedule { k_init: 10, k_final: 30, step: 5, subsample: None };
    let (out, stats) = zoomout(&e, &e, &id, &sched).unwrap();
    assert_eq!(out, id);
    assert_eq!((stats.iterations, stats.changed), (5, 0));
}

#[test]
fn sampled_identity_stays_identity_and_a_shifted_start_is_repaired() {
    let mesh = bumpy(20);
    let e = laplace_eigen(&mesh, &EigenOptions::with_k(30)).unwrap();
    let id: Vec<u32> = (0..mesh.n_vertices() as u32).collect();
    let samples = neuromorph::geometry::farthest::farthest_vertices(&mesh, 120);
    let sched = ZoomOutSchedule { k_init: 10, k_final: 30, step: 5, subsample: Some(120) };
    let (out, stats) = zoomout_sampled(&e, &e, &id, &sched, &samples, &samples).unwrap();
    assert_eq!(out, id);
    assert_eq!((stats.iterations, stats.changed), (5, 0));
    // A start off by one grid column almost everywhere ends far closer to the identity.
    let shifted: Vec<u32> = id.iter().map(|&i| if i % 21 < 20 { i + 1 } else { i }).collect();
    let (out, _) = zoomout_sampled(&e, &e, &shifted, &sched, &samples, &samples).unwrap();
    let right = out.iter().zip(&id).filter(|(a, b)| a == b).count();
    let before = shifted.iter().zip(&id).filter(|(a, b)| a == b).count();
    assert!(right > 3 * before, "{right} vs {before}");
    assert!(zoomout_sampled(&e, &e, &id, &sched, &samples[..20], &samples).is_err());
    assert!(ZoomOutSchedule { subsample: Some(20), ..sched }.validate().is_err());
}

#[test]
fn bad_inputs_are_errors() {
    let mesh = bumpy(6);
    let e = laplace_eigen(&mesh, &EigenOptions::with_k(10)).unwrap();
    let id: Vec<u32> = (0..mesh.n_vertices() as u32).collect();
    let s = ZoomOutSchedule { k_init: 4, k_final: 10, step: 2, subsample: None };
    assert!(zoomout(&e, &e, &id[1..], &s).is_err());
    let mut bad = id.clone();
    bad[0] = 10_000;
    assert!(zoomout(&e, &e, &bad, &s).is_err());
    assert!(zoomout(&e, &e, &id, &ZoomOutSchedule { k_final: 12, ..s }).is_err());
    assert!(ZoomOutSchedule { k_init: 4, k_final: 11, step: 2, subsample: None }.validate().is_err());
    assert!(ZoomOutSchedule { k_init: 0, ..s }.validate().is_err());
    assert_eq!(s.dims(), vec![4, 6, 8, 10]);
}

#[test]
fn nearest_rows_ties_to_smallest() {
    let p = Mat::<f64>::from_fn(4, 2, |i, j| if i < 2 { 1.0 } else { (i + j) as f64 });
    let q = Mat::<f64>::from_fn(1, 2, |_, _| 1.0);
    assert_eq!(nearest_rows(p.as_ref(), q.as_ref()), vec![0]);
}

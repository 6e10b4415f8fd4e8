//! Unit tests of `src/eval/geodesic_error.rs`.

use neuromorph::eval::geodesic_error::*;
use neuromorph::geometry::geodesic::GeodesicMethod;
use neuromorph::mesh::Mesh;

fn strip() -> Mesh {
    // A 4×1 strip of unit squares along x: geodesics along the bottom edge are exact.
    let mut v = Vec::new();
    for i in 0..5 {
        v.push([i as f64, 0.0, 0.0]);
        v.push([i as f64, 1.0, 0.0]);
    }
    let mut f = Vec::new();
    for i in 0..4u32 {
        let (a, b, c, d) = (2 * i, 2 * i + 2, 2 * i + 3, 2 * i + 1);
        f.push([a, b, c]);
        f.push([a, c, d]);
    }
    Mesh::from_arrays(&v, &f).unwrap()
}

#[test]
fn errors_on_a_strip() {
    let m = strip();
    let g = ShapeGeodesics::compute(&m, GeodesicMethod::FastMarching, &[0, 0, 8], "strip").unwrap();
    assert_eq!(g.sources(), &[0, 8]);
    assert!((g.sqrt_area() - 2.0).abs() < 1e-12);
    let e = geodesic_errors(&g, &[0, 8, 0], &[0, 4, 8]).unwrap();
    assert_eq!(e.errors[0], 0.0);
    assert!((e.errors[1] - 2.0 / 2.0).abs() < 1e-6);
    assert!((e.errors[2] - 4.0 / 2.0).abs() < 1e-6);
    assert!(geodesic_errors(&g, &[2], &[0]).is_err());
    assert!(geodesic_errors(&g, &[0], &[10]).is_err());
    let c = cumulative_curve(&e.errors, &curve_thresholds(2.0, 3));
    assert_eq!(c, vec![1.0 / 3.0, 2.0 / 3.0, 1.0]);
    let pv = per_vertex_mean(3, &[0, 0, 2], &[1.0, 3.0, 5.0]);
    assert_eq!(pv[0], 2.0);
    assert!(pv[1].is_nan());
}

#[test]
fn disk_cache_roundtrip_and_key_mismatch() {
    let m = strip();
    let dir = tempfile::tempdir().unwrap();
    let store = GeodesicStore::new(GeodesicMethod::FastMarching, Some(dir.path().to_path_buf()), true);
    let (a, o1) = store.rows("s/trip", &m, &[3, 1]).unwrap();
    assert_eq!(o1, RowsOrigin::Computed);
    let (_, o2) = store.rows("s/trip", &m, &[1, 3]).unwrap();
    assert_eq!(o2, RowsOrigin::Memory);
    let fresh = GeodesicStore::new(GeodesicMethod::FastMarching, Some(dir.path().to_path_buf()), false);
    let (b, o3) = fresh.rows("s/trip", &m, &[1, 3, 3]).unwrap();
    assert_eq!(o3, RowsOrigin::Disk);
    assert_eq!(*a, *b);
    let file = std::fs::read_dir(dir.path()).unwrap().next().unwrap().unwrap().path();
    assert!(ShapeGeodesics::load(&file, &[0u8; 32]).unwrap().is_none());
    // A flipped bit in a row is caught, and the rows are recomputed (and the file rewritten).
    let good = std::fs::read(&file).unwrap();
    let mut flipped = good.clone();
    let at = good.len() - 40;
    flipped[at] ^= 0x20;
    std::fs::write(&file, &flipped).unwrap();
    let key = cache_key(&m, GeodesicMethod::FastMarching, &[1, 3]);
    assert!(ShapeGeodesics::load(&file, &key).unwrap_err().to_string().contains("checksum"));
    let (d, o) = fresh.rows("s/trip", &m, &[1, 3]).unwrap();
    assert_eq!((o, *d == *a), (RowsOrigin::Computed, true));
    assert_eq!(std::fs::read(&file).unwrap(), good);
    std::fs::write(&file, b"NMGEOD01 short").unwrap();
    assert!(ShapeGeodesics::load(&file, &cache_key(&m, GeodesicMethod::FastMarching, &[1, 3])).is_err());
    // A corrupt file is recomputed.
    let (c, o4) = fresh.rows("s/trip", &m, &[1, 3]).unwrap();
    assert_eq!((o4, *c == *a), (RowsOrigin::Computed, true));
}

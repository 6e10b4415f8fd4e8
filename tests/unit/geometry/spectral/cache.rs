//! Unit tests of `src/geometry/spectral/cache.rs`.

use neuromorph::geometry::spectral::cache::*;
use neuromorph::geometry::spectral::eigen::{EigenStats, LaplaceEigen};

#[test]
fn roundtrip_and_key_mismatch() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("e.safetensors");
    let e = LaplaceEigen {
        n: 3,
        values: vec![0.0, 2.5],
        vectors: vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
        mass: vec![0.1, 0.2, 0.3],
        stats: EigenStats { krylov_dim: 7, ..Default::default() },
    };
    assert!(load_eigen(&p, "k1", 3).unwrap().is_none());
    save_eigen(&p, &e, "k1").unwrap();
    assert_eq!(load_eigen(&p, "k1", 3).unwrap(), Some(e.clone()));
    assert!(load_eigen(&p, "k2", 3).unwrap().is_none());
    assert!(load_eigen(&p, "k1", 4).is_err());
    std::fs::write(&p, b"garbage").unwrap();
    assert!(load_eigen(&p, "k1", 3).is_err());
    // A flipped bit in the vectors is caught, not loaded.
    save_eigen(&p, &e, "k1").unwrap();
    let mut b = std::fs::read(&p).unwrap();
    let at = b.len() - 30;
    b[at] ^= 1;
    std::fs::write(&p, &b).unwrap();
    assert!(load_eigen(&p, "k1", 3).unwrap_err().to_string().contains("checksum"));
}

//! Unit tests of `src/seed.rs`.

use neuromorph::seed::*;

#[test]
fn the_domain_seed_and_parts_are_hashed_in_order() {
    let mut h = blake3::Hasher::new();
    h.update(b"d\0");
    h.update(&7u64.to_le_bytes());
    h.update(b"ab");
    let want = u64::from_le_bytes(h.finalize().as_bytes()[..8].try_into().unwrap());
    assert_eq!(hashed_seed(b"d\0", 7, &[b"a", b"b"]), want);
    assert_eq!(hashed_seed(b"d\0", 7, &[b"ab"]), want);
    assert_ne!(hashed_seed(b"d\0", 8, &[b"ab"]), want);
}

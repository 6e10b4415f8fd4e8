//! Unit tests of `src/train/rng.rs`.

use neuromorph::train::rng::*;
use rand::Rng;

#[test]
fn streams_are_reproducible_and_distinct() {
    let a: u64 = derived_rng("draw", 1, &[2, 3]).gen();
    let b: u64 = derived_rng("draw", 1, &[2, 3]).gen();
    assert_eq!(a, b);
    assert_ne!(a, derived_rng("draw", 1, &[3, 2]).gen::<u64>());
    assert_ne!(a, derived_rng("order", 1, &[2, 3]).gen::<u64>());
    assert_ne!(a, derived_rng("draw", 2, &[2, 3]).gen::<u64>());
    assert_ne!(derive_key("ab", 0, &[]), derive_key("a", 0, &[u64::from(b'b')]));
}

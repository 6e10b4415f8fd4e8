//! Seeds derived from a seed and names: the per-stage seed of a pipeline, the per-shape seed of
//! preprocessing, the per-pair seed of the random baseline and the keypoint drop order all come
//! from [`hashed_seed`], so they are independent of order and thread count and fixed by the one
//! pipeline seed. (Training's random streams have their own, length-prefixed derivation:
//! `train::rng`.)

/// The first 8 bytes, little-endian, of blake3(`domain`, `seed` little-endian, `parts`…), the
/// byte strings simply concatenated (a part that must be kept apart from the next carries its
/// own separator).
pub fn hashed_seed(domain: &[u8], seed: u64, parts: &[&[u8]]) -> u64 {
    let mut h = blake3::Hasher::new();
    h.update(domain);
    h.update(&seed.to_le_bytes());
    for p in parts {
        h.update(p);
    }
    let mut b = [0u8; 8];
    b.copy_from_slice(&h.finalize().as_bytes()[..8]);
    u64::from_le_bytes(b)
}

#[cfg(test)]
mod tests {
    use super::*;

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
}

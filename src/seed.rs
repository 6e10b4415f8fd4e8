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

//! Random streams derived from explicit parts: `ChaCha8(blake3(domain, seed, parts…))`. Every
//! random choice of training names its parts (e.g. `("draw", seed, epoch, pair)`), so any draw
//! can be regenerated on its own, independent of the order or the number of threads.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The 32-byte ChaCha8 key of `(domain, seed, parts)`.
pub fn derive_key(domain: &str, seed: u64, parts: &[u64]) -> [u8; 32] {
    let mut h = blake3::Hasher::new();
    h.update(b"neuromorph.train.rng.v1\0");
    h.update(&(domain.len() as u64).to_le_bytes());
    h.update(domain.as_bytes());
    h.update(&seed.to_le_bytes());
    h.update(&(parts.len() as u64).to_le_bytes());
    for p in parts {
        h.update(&p.to_le_bytes());
    }
    *h.finalize().as_bytes()
}

/// The random stream of `(domain, seed, parts)`.
pub fn derived_rng(domain: &str, seed: u64, parts: &[u64]) -> ChaCha8Rng {
    ChaCha8Rng::from_seed(derive_key(domain, seed, parts))
}

/// A `u64` seed derived from `(domain, seed, parts)` (for APIs that take a `u64` seed).
pub fn derived_seed(domain: &str, seed: u64, parts: &[u64]) -> u64 {
    let k = derive_key(domain, seed, parts);
    u64::from_le_bytes([k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7]])
}

/// Human-readable description of the derivation, recorded in checkpoints.
pub const DERIVATION: &str =
    "ChaCha8Rng::from_seed(blake3(\"neuromorph.train.rng.v1\\0\", len(domain), domain, seed, len(parts), parts…)); \
     domains: order(seed, epoch), draw(seed, epoch, pair), val_order(seed), val_draw(seed, 0, pair), init = seed";

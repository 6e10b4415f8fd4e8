//! What identifies this binary's code, embedded by `build.rs`: cache keys at every layer (stage
//! keys, the geodesic and eigenpair caches, checkpoints the train stage resumes) include
//! [`CODE_ID`], so outputs of another build are never reused as if this one had made them.

/// blake3 over the sources (`src/**`, `build.rs`, `Cargo.toml`, `Cargo.lock`,
/// `.cargo/config.toml`), the compiler version, the target CPU features and the cargo features.
pub const CODE_ID: &str = env!("NEUROMORPH_CODE_ID");
/// blake3 over the source files alone (the first part of [`CODE_ID`]).
pub const SOURCE_HASH: &str = env!("NEUROMORPH_SOURCE_HASH");
/// The git commit the binary was built from (`unknown` outside a checkout).
pub const GIT_COMMIT: &str = env!("NEUROMORPH_GIT_COMMIT");
/// Whether the checkout had uncommitted changes to tracked files: `true`, `false` or `unknown`.
pub const GIT_DIRTY: &str = env!("NEUROMORPH_GIT_DIRTY");

/// The first 12 hex digits of a code identity, for messages (`unrecorded` when empty).
pub fn short(code: &str) -> String {
    if code.is_empty() {
        "unrecorded".into()
    } else {
        code.chars().take(12).collect()
    }
}

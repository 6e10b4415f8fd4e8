//! Preprocessing of one shape: normalise → decimate → remeshings → geodesic matrix.

/// blake3 of a file's bytes as lowercase hex: the artifact's `source_hash`.
pub fn source_hash(bytes: &[u8]) -> String {
    blake3::hash(bytes).to_hex().to_string()
}

//! safetensors files with a deterministic header. `safetensors::serialize` takes the metadata as
//! a `HashMap`, whose random iteration order makes identical files differ byte for byte (and
//! defeats content hashing of stage outputs); here the metadata is a `BTreeMap` and the header is
//! written with sorted keys. Tensors are laid out in the order given; the crate's reader validates
//! the result like any other file.
//!
//! The format has no checksum, and a flipped bit in tensor data passes its validation, so every
//! file written here carries one in its metadata ([`CHECKSUM_KEY`]: blake3 of the tensor table
//! and the data), which [`verify_checksum`] checks on load. The metadata is left out: its values
//! are parsed and checked by the readers, and a volatile entry (a checkpoint's wall time) must not
//! make two otherwise identical files differ in more than that entry.

use std::collections::BTreeMap;

use safetensors::tensor::Dtype;

/// Metadata key of the content checksum (lowercase hex blake3, see [`content_digest`]).
pub const CHECKSUM_KEY: &str = "neuromorph.blake3";

/// blake3 of a file's content as the checksum covers it: the tensor entries (name, dtype,
/// shape, offsets) sorted by name, then the data section. Independent of how the JSON header is
/// spelled.
fn content_digest<'a>(
    tensors: impl Iterator<Item = (&'a str, Dtype, &'a [usize], (usize, usize))>,
    data: &[u8],
) -> String {
    let mut h = blake3::Hasher::new();
    h.update(b"neuromorph safetensors content v1\0");
    let mut field = |b: &[u8]| {
        h.update(&(b.len() as u64).to_le_bytes());
        h.update(b);
    };
    let mut tensors: Vec<_> = tensors.collect();
    tensors.sort_by(|a, b| a.0.cmp(b.0));
    for (name, dtype, shape, (start, end)) in tensors {
        field(name.as_bytes());
        field(format!("{dtype:?}").as_bytes());
        let dims: Vec<u8> = shape.iter().flat_map(|&d| (d as u64).to_le_bytes()).collect();
        field(&dims);
        field(&[(start as u64).to_le_bytes(), (end as u64).to_le_bytes()].concat());
    }
    h.update(data);
    h.finalize().to_hex().to_string()
}

/// Checks the content checksum of safetensors bytes written by [`safetensors_bytes`]. A file
/// without one (written before checksums, or by another tool) passes: there is nothing to check.
/// The error says what was expected and found; the caller names the file.
pub fn verify_checksum(bytes: &[u8]) -> Result<(), String> {
    let (n, header) = safetensors::SafeTensors::read_metadata(bytes).map_err(|e| e.to_string())?;
    let empty = std::collections::HashMap::new();
    let meta = header.metadata().as_ref().unwrap_or(&empty);
    let Some(expected) = meta.get(CHECKSUM_KEY) else { return Ok(()) };
    let tensors = header.tensors();
    let table = tensors.iter().map(|(name, t)| (name.as_str(), t.dtype, t.shape.as_slice(), t.data_offsets));
    let found = content_digest(table, &bytes[8 + n..]);
    if &found != expected {
        return Err(format!(
            "content checksum mismatch (recorded {}…, computed {}…): the file is damaged",
            expected.chars().take(12).collect::<String>(),
            &found[..12]
        ));
    }
    Ok(())
}

/// A tensor's bytes, ready to be written.
#[derive(Debug, Clone, PartialEq)]
pub struct TensorBytes {
    /// Element type.
    pub dtype: Dtype,
    /// Shape.
    pub shape: Vec<usize>,
    /// Little-endian element bytes, row-major.
    pub bytes: Vec<u8>,
}

impl safetensors::tensor::View for &TensorBytes {
    fn dtype(&self) -> Dtype {
        self.dtype
    }
    fn shape(&self) -> &[usize] {
        &self.shape
    }
    fn data(&self) -> std::borrow::Cow<'_, [u8]> {
        std::borrow::Cow::Borrowed(&self.bytes)
    }
    fn data_len(&self) -> usize {
        self.bytes.len()
    }
}

/// The bytes of a safetensors file holding `tensors` (in this order) and `meta`, plus the
/// content checksum under [`CHECKSUM_KEY`].
pub fn safetensors_bytes(tensors: &[(String, TensorBytes)], meta: &BTreeMap<String, String>) -> Vec<u8> {
    let mut offsets = Vec::with_capacity(tensors.len());
    let mut offset = 0usize;
    for (_, t) in tensors {
        offsets.push((offset, offset + t.bytes.len()));
        offset += t.bytes.len();
    }
    let mut data = Vec::with_capacity(offset);
    for (_, t) in tensors {
        data.extend(&t.bytes);
    }
    let table = tensors.iter().zip(&offsets).map(|((name, t), &o)| (name.as_str(), t.dtype, t.shape.as_slice(), o));
    let mut meta = meta.clone();
    let digest = content_digest(table, &data);
    meta.insert(CHECKSUM_KEY.to_string(), digest);
    let mut header = serde_json::Map::new();
    header.insert("__metadata__".into(), serde_json::to_value(&meta).unwrap_or_default());
    let mut offset = 0usize;
    for (name, t) in tensors {
        let end = offset + t.bytes.len();
        let dtype = serde_json::to_value(t.dtype).unwrap_or_default();
        header
            .insert(name.clone(), serde_json::json!({"dtype": dtype, "shape": t.shape, "data_offsets": [offset, end]}));
        offset = end;
    }
    let mut head = serde_json::Value::Object(header).to_string().into_bytes();
    // The format pads the header with spaces to a multiple of 8 bytes.
    head.resize(head.len().next_multiple_of(8), b' ');
    let mut out = Vec::with_capacity(8 + head.len() + offset);
    out.extend((head.len() as u64).to_le_bytes());
    out.extend(head);
    out.extend(data);
    out
}

/// Orders tensors as `safetensors::serialize` lays them out: by decreasing element alignment,
/// then by name (so every element is aligned to its size in the file).
pub fn sort_for_alignment(tensors: &mut [(String, TensorBytes)]) {
    tensors.sort_by(|(a, x), (b, y)| y.dtype.bitsize().cmp(&x.dtype.bitsize()).then_with(|| a.cmp(b)));
}

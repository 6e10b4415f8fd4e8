//! safetensors files with a deterministic header. `safetensors::serialize` takes the metadata as
//! a `HashMap`, whose random iteration order makes identical files differ byte for byte (and
//! defeats content hashing of stage outputs); here the metadata is a `BTreeMap` and the header is
//! written with sorted keys. Tensors are laid out in the order given; the crate's reader validates
//! the result like any other file.

use std::collections::BTreeMap;

use safetensors::tensor::Dtype;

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

/// The bytes of a safetensors file holding `tensors` (in this order) and `meta`.
pub fn safetensors_bytes(tensors: &[(String, TensorBytes)], meta: &BTreeMap<String, String>) -> Vec<u8> {
    let mut header = serde_json::Map::new();
    header.insert("__metadata__".into(), serde_json::to_value(meta).unwrap_or_default());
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
    for (_, t) in tensors {
        out.extend(&t.bytes);
    }
    out
}

/// Orders tensors as `safetensors::serialize` lays them out: by decreasing element alignment,
/// then by name (so every element is aligned to its size in the file).
pub fn sort_for_alignment(tensors: &mut [(String, TensorBytes)]) {
    tensors.sort_by(|(a, x), (b, y)| y.dtype.bitsize().cmp(&x.dtype.bitsize()).then_with(|| a.cmp(b)));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_content_same_bytes_and_the_reader_accepts_it() {
        let t = |d: Dtype, n: usize| TensorBytes { dtype: d, shape: vec![n], bytes: vec![7u8; n * d.bitsize() / 8] };
        let mut tensors = vec![("b".to_string(), t(Dtype::F32, 3)), ("a".to_string(), t(Dtype::F64, 2))];
        sort_for_alignment(&mut tensors);
        assert_eq!(tensors[0].0, "a");
        let meta: BTreeMap<String, String> = (0..20).map(|i| (format!("k{i}"), format!("{{\"v\": {i}}}"))).collect();
        let one = safetensors_bytes(&tensors, &meta);
        assert_eq!(one, safetensors_bytes(&tensors, &meta.clone().into_iter().rev().collect()));
        let st = safetensors::SafeTensors::deserialize(&one).unwrap();
        assert_eq!(st.tensor("b").unwrap().shape(), &[3]);
        let (_, m) = safetensors::SafeTensors::read_metadata(&one).unwrap();
        assert_eq!(m.metadata().as_ref().unwrap().get("k7").map(String::as_str), Some("{\"v\": 7}"));
    }
}

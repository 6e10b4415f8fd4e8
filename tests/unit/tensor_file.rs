//! Unit tests of `src/tensor_file.rs`.

use neuromorph::tensor_file::*;
use safetensors::tensor::Dtype;
use std::collections::BTreeMap;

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

    // The checksum holds, and catches a flipped bit in the data; other metadata does not enter it.
    verify_checksum(&one).unwrap();
    let mut flipped = one.clone();
    let last = flipped.len() - 1;
    flipped[last] ^= 0x10;
    assert!(verify_checksum(&flipped).unwrap_err().contains("checksum mismatch"));
    let other_meta = safetensors_bytes(&tensors, &BTreeMap::from([("k".to_string(), "v".to_string())]));
    let (_, m2) = safetensors::SafeTensors::read_metadata(&other_meta).unwrap();
    assert_eq!(m2.metadata().as_ref().unwrap()[CHECKSUM_KEY], m.metadata().as_ref().unwrap()[CHECKSUM_KEY]);
    // A file without a checksum (another writer) has nothing to check.
    let plain = safetensors::serialize(
        [("a", safetensors::tensor::TensorView::new(Dtype::F32, vec![1], &[0u8; 4]).unwrap())],
        None,
    )
    .unwrap();
    verify_checksum(&plain).unwrap();
    assert!(verify_checksum(b"garbage").is_err());
}

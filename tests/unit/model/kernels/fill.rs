//! Unit tests of `src/model/kernels/fill.rs`.

use neuromorph::model::kernels::fill::*;

#[test]
fn every_element_is_written_once_across_a_partial_last_item() {
    for len in [0, 7, ELEMS, 3 * ELEMS + 5] {
        let v = filled(len, ELEMS, |span, out| out.extend(span.map(|i| i as u64 * 3)));
        assert_eq!(v, (0..len as u64).map(|i| i * 3).collect::<Vec<_>>());
        assert_eq!(par_copy(&v), v);
    }
}

#[test]
#[should_panic(expected = "written only up to")]
fn a_work_item_that_leaves_slots_unwritten_panics() {
    filled::<u8, _>(10, 4, |span, out| out.extend(span.take(3).map(|i| i as u8)));
}

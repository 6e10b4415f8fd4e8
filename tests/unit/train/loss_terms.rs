//! Unit tests of `src/train/loss_terms.rs`.

use neuromorph::train::loss_terms::*;

#[test]
fn stored_as_the_array_checkpoints_hold() {
    let t = LossTerms { arap: 1.0, reg: 2.0, geo: 3.0, total: 6.0 };
    assert_eq!(serde_json::to_string(&t).unwrap(), "[1.0,2.0,3.0,6.0]");
    assert_eq!(serde_json::from_str::<LossTerms>("[1.0,2.0,3.0,6.0]").unwrap(), t);
}

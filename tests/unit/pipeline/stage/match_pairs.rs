//! Unit tests of `src/pipeline/stage/match_pairs.rs`.

use neuromorph::eval::config::PairSelection;
use neuromorph::pipeline::stage::match_pairs::*;
use std::path::Path;

#[test]
fn spec_defaults_and_validation() {
    let s: MatchSpec = toml::from_str("pairs = \"ordered\"").unwrap();
    assert_eq!(s.checkpoint, Path::new("train/ckpt_last.safetensors"));
    assert_eq!((s.out.as_path(), s.pattern.as_str()), (Path::new("maps"), "{source}_to_{target}"));
    assert_eq!(s.pairs, PairSelection::Ordered);
    assert!(toml::from_str::<MatchSpec>("bogus = 1").is_err());
    let st = s.clone().build().unwrap();
    assert_eq!(st.map_rel("a", "b"), Path::new("maps/a_to_b"));
    assert!(MatchSpec { out: "..".into(), ..s.clone() }.build().is_err());
    assert!(MatchSpec { pattern: "{source}".into(), ..s.clone() }.build().is_err());
    assert!(MatchSpec { pattern: "../{source}_{target}".into(), ..s.clone() }.build().is_err());
    assert!(MatchSpec { shapes: Some(vec!["a".into(), "a".into()]), ..s.clone() }.build().is_err());
    let list = PairSelection::List(vec![["a".into(), "c".into()]]);
    assert!(MatchSpec { shapes: Some(vec!["a".into(), "b".into()]), pairs: list, ..s }.build().is_err());
}

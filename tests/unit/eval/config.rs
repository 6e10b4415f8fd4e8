//! Unit tests of `src/eval/config.rs`.

use neuromorph::eval::config::*;
use neuromorph::eval::error::EvalError;

#[test]
fn toml_and_pairs() {
    let c: EvaluationConfig = toml::from_str(
        r#"
        shapes_dir = "/d/shapes"
        shapes = { first = 80, last = 99, width = 3 }
        ground_truth = { kind = "template", dir = "/d/correspondences" }
        methods = [{ kind = "nearest_neighbour" }, { kind = "random", seed = 4, label = "rnd" }]
        "#,
    )
    .unwrap();
    c.validate().unwrap();
    assert_eq!(c.shapes.names()[0], "080");
    assert_eq!(c.pair_indices().len(), 190);
    assert_eq!(c.methods[1].label(), "rnd");
    let mut o = c.clone();
    o.pairs = PairSelection::Ordered;
    assert_eq!(o.pair_indices().len(), 380);
    o.pairs = PairSelection::List(vec![["081".into(), "080".into()]]);
    assert_eq!(o.pair_indices(), vec![(1, 0)]);
    o.pairs = PairSelection::List(vec![["081".into(), "zzz".into()]]);
    assert!(o.validate().is_err());
    assert!(toml::from_str::<EvaluationConfig>(
        "shapes_dir='a'\nshapes=['a']\nground_truth={kind='shared_topology'}\nmethods=[]\nbogus=1"
    )
    .is_err());
    let t: EvaluationConfig = toml::from_str("shapes_dir='a'\nshapes=['a','b']\npairs='ordered'\nground_truth={kind='shared_topology'}\nmethods=[{kind='identity'},{kind='identity'}]").unwrap();
    assert!(matches!(t.validate(), Err(EvalError::Config { field: "methods", .. })));
}

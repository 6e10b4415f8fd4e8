//! Unit tests of `src/pipeline/overrides.rs`.

use neuromorph::pipeline::overrides::*;

#[test]
fn parses_values_as_toml_or_string() {
    let o: Override = "match.checkpoint=/m/c.safetensors".parse().unwrap();
    assert_eq!((o.table.as_str(), o.keys.as_slice()), ("match", &["checkpoint".to_string()][..]));
    assert_eq!(o.value, toml::Value::String("/m/c.safetensors".into()));
    let o: Override = "train.range=[0, 8]".parse().unwrap();
    assert_eq!(o.value.as_array().map(Vec::len), Some(2));
    let o: Override = "match.adapt.steps = 4".parse().unwrap();
    assert_eq!((o.keys.len(), o.value.as_integer()), (2, Some(4)));
    assert!("match".parse::<Override>().is_err());
    assert!("match.=3".parse::<Override>().is_err());
    assert!("match.kind=train".parse::<Override>().is_err());
}

#[test]
fn sets_keys_of_named_stages_and_the_header() {
    let mut doc: toml::Table = toml::from_str(
        "[pipeline]\nname = \"n\"\nseed = 1\n[[stage]]\nkind = \"match\"\ncheckpoint = \"a\"\n[[stage]]\nkind = \"refine\"\nname = \"r2\"\n",
    )
    .unwrap();
    let set = |s: &str| s.parse::<Override>().unwrap();
    apply(&mut doc, &[set("match.checkpoint=b"), set("r2.zoomout.k_final=60"), set("pipeline.seed=7")]).unwrap();
    let stages = doc["stage"].as_array().unwrap();
    assert_eq!(stages[0]["checkpoint"].as_str(), Some("b"));
    assert_eq!(stages[1]["zoomout"]["k_final"].as_integer(), Some(60));
    assert_eq!(doc["pipeline"]["seed"].as_integer(), Some(7));
    let e = apply(&mut doc, &[set("refine.x=1")]).unwrap_err();
    assert!(e.contains("no stage named `refine`"), "{e}");
}

//! Unit tests of `src/pipeline/stage/preprocess.rs`.

use neuromorph::pipeline::stage::preprocess::*;
use neuromorph::preprocess::RemeshConfig;
use std::path::Path;

#[test]
fn shape_seeds_depend_on_stage_seed_and_name_only() {
    assert_eq!(shape_seed(5, "a"), shape_seed(5, "a"));
    assert_ne!(shape_seed(5, "a"), shape_seed(5, "b"));
    assert_ne!(shape_seed(5, "a"), shape_seed(6, "a"));
}

#[test]
fn spec_parses_with_defaults_and_rejects_bad_values() {
    let s: PreprocessSpec = toml::from_str("target_vertices = 500\nremeshings = { count = 8 }").unwrap();
    assert_eq!(s.remeshings, RemeshConfig { count: 8, r_min: 200, r_max: None });
    assert_eq!((s.input.as_path(), s.out.as_path()), (Path::new("shapes"), Path::new("preprocessed")));
    assert!(s.normalize);
    assert!(toml::from_str::<PreprocessSpec>("vertices = 5").is_err());
    let bad = PreprocessSpec { target_vertices: 2, ..Default::default() };
    assert!(bad.build().unwrap_err().to_string().contains("target_vertices"));
    let bad = PreprocessSpec { out: "../x".into(), ..Default::default() };
    assert!(bad.build().is_err());
    assert!(PreprocessSpec { out: ".".into(), ..Default::default() }.build().is_err());
    let here = PreprocessSpec { out: ".".into(), ..Default::default() }.build_unowned().unwrap();
    assert_eq!(here.artifact_rel("a"), Path::new("a.safetensors"));
    let st = PreprocessSpec { out: "./p".into(), ..Default::default() }.build().unwrap();
    assert_eq!(st.artifact_rel("a"), Path::new("p/a.safetensors"));
}

//! Unit tests of `src/pipeline/stage/evaluate.rs`.

use neuromorph::eval::config::{GroundTruthConfig, MethodConfig};
use neuromorph::pipeline::spec::{PipelineFile, StageSpec};
use neuromorph::pipeline::stage::evaluate::*;
use neuromorph::pipeline::stage::Stage;
use neuromorph::pipeline::PipelineError;
use std::path::Path;

const FILE: &str = r#"
[pipeline]
name = "t"
seed = 1

[[stage]]
kind = "evaluate"
name = "eval"
shapes_dir = "shapes"
shapes = ["a", "b", "c"]
ground_truth = { kind = "template", dir = "/data/gt" }
methods = [{ kind = "nearest_neighbour" }, { kind = "map_files", dir = "maps" }]
"#;

fn spec(text: &str) -> Result<EvaluateSpec, PipelineError> {
    let f = PipelineFile::parse(text, Path::new("t.toml"))?;
    match f.stages.into_iter().next() {
        Some(StageSpec::Evaluate(s)) => Ok(s),
        other => panic!("{other:?}"),
    }
}

#[test]
fn stage_table_is_an_evaluate_table_plus_name_and_out() {
    let s = spec(FILE).unwrap();
    assert_eq!((s.name.as_deref(), s.out.as_path()), (Some("eval"), Path::new(DEFAULT_OUT)));
    let stage = s.clone().build().unwrap();
    assert_eq!(stage.spec.config.geodesics.cache_dir.as_deref(), Some(Path::new(DEFAULT_GEODESIC_CACHE)));
    let inputs: Vec<String> = stage.inputs().iter().map(|p| p.display().to_string()).collect();
    assert_eq!(
        inputs,
        ["shapes/a.off", "shapes/b.off", "shapes/c.off", "/data/gt/a.vts", "/data/gt/b.vts", "/data/gt/c.vts", "maps"]
    );
    // Serialising gives the same table back (the manifest's params).
    let back: EvaluateSpec = serde_json::from_value(serde_json::to_value(&s).unwrap()).unwrap();
    assert_eq!(back, s);

    let e = spec(&FILE.replace("shapes_dir", "bogus = 1\nshapes_dir")).unwrap_err();
    assert!(matches!(e, PipelineError::Toml { line: 9, column: 1, .. }), "{e}");
    let e = spec(&FILE.replace("name = \"eval\"", "name = 3")).unwrap_err().to_string();
    assert!(e.contains("`name`"), "{e}");
    let e = spec(&FILE.replace("\"c\"]", "\"a\"]")).unwrap().build().unwrap_err().to_string();
    assert!(e.contains("listed twice"), "{e}");
    let e = spec(&FILE.replace("name = \"eval\"", "out = \"../e.json\"")).unwrap().build().unwrap_err().to_string();
    assert!(e.contains("inside the run folder"), "{e}");
}

#[test]
fn relative_paths_resolve_against_the_run_folder() {
    let s = spec(FILE).unwrap().build().unwrap();
    let r = map_config_paths(&s.spec.config, |p| neuromorph::pipeline::hash::resolve(Path::new("/run"), p));
    assert_eq!(r.shapes_dir, Path::new("/run/shapes"));
    assert!(matches!(&r.ground_truth, GroundTruthConfig::Template { dir, .. } if dir == Path::new("/data/gt")));
    assert!(matches!(&r.methods[1], MethodConfig::MapFiles { dir, .. } if dir == Path::new("/run/maps")));
    assert_eq!(r.geodesics.cache_dir.as_deref(), Some(Path::new("/run/.neuromorph/geodesic-cache")));
}

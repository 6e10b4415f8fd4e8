//! Unit tests of `src/pipeline/spec.rs`.

use neuromorph::pipeline::spec::*;
use neuromorph::pipeline::PipelineError;
use std::path::Path;

const OK: &str = r#"
[pipeline]
name = "t"
seed = 3

[[stage]]
kind = "generate"
figure = "quadruped"
count = 2

[[stage]]
kind = "scan"
name = "check"
out = "s.json"
"#;

#[test]
fn parses_typed_stages() {
    let f = PipelineFile::parse(OK, Path::new("t.toml")).unwrap();
    assert_eq!(f.pipeline.seed, 3);
    assert_eq!(f.stages.len(), 2);
    match &f.stages[0] {
        StageSpec::Generate(g) => assert_eq!((g.count, g.out.as_path()), (2, Path::new("shapes"))),
        other => panic!("{other:?}"),
    }
    match &f.stages[1] {
        StageSpec::Scan(s) => assert_eq!(s.name.as_deref(), Some("check")),
        other => panic!("{other:?}"),
    }
}

#[test]
fn errors_name_line_and_column() {
    let bad = OK.replace("count = 2", "count = 2\ncolour = \"red\"");
    let e = PipelineFile::parse(&bad, Path::new("t.toml")).unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("colour"), "{msg}");
    let want = bad.lines().position(|l| l.starts_with("colour")).unwrap() + 1;
    assert!(matches!(e, PipelineError::Toml { line, column: 1, .. } if line == want), "{msg}");

    let e = PipelineFile::parse("[pipeline]\nname = \"x\"\nseed = -1\n", Path::new("t.toml")).unwrap_err();
    assert!(matches!(e, PipelineError::Toml { line: 3, .. }), "{e}");

    let e = PipelineFile::parse(&OK.replace("\"scan\"", "\"scna\""), Path::new("t.toml")).unwrap_err();
    assert!(e.to_string().contains("scna"), "{e}");

    let e = PipelineFile::parse("[pipeline]\nname = \"x\"\nseed = 1\nfoo = 2\n", Path::new("t.toml")).unwrap_err();
    assert!(matches!(e, PipelineError::Toml { line: 4, column: 1, .. }), "{e}");
}

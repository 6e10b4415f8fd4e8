//! Unit tests of `src/pipeline/paths.rs`.

use neuromorph::pipeline::paths::*;
use std::path::Path;

#[test]
fn outputs_resolve_in_the_run_folder_and_data_beside_the_pipeline_file() {
    let b =
        PathBase::new(Path::new("/runs/night"), Path::new("repo/pipelines"), vec!["maps".into(), "eval.json".into()]);
    assert_eq!(b.resolve(Path::new("maps")), Path::new("/runs/night/maps"));
    assert_eq!(b.resolve(Path::new("maps/a_to_b.txt")), Path::new("/runs/night/maps/a_to_b.txt"));
    assert_eq!(b.resolve(Path::new("./eval.json")), Path::new("/runs/night/eval.json"));
    assert_eq!(b.resolve(Path::new(".neuromorph/geodesic-cache")), Path::new("/runs/night/.neuromorph/geodesic-cache"));
    assert_eq!(b.resolve(Path::new("../../shared/data")), Path::new("shared/data"));
    assert_eq!(b.resolve(Path::new("../../../shared/data")), Path::new("../shared/data"));
    assert_eq!(b.resolve(Path::new("mapsx")), Path::new("repo/pipelines/mapsx"));
    assert_eq!(b.resolve(Path::new("/abs/x")), Path::new("/abs/x"));
    let only = PathBase::run_folder_only(Path::new("out"));
    assert_eq!(only.resolve(Path::new("../d")), Path::new("d"));
}

#[test]
fn lexical_join_and_file_dir() {
    assert_eq!(join_lexically(Path::new("out/a"), Path::new("../b/c")), Path::new("out/b/c"));
    assert_eq!(join_lexically(Path::new("out/a"), Path::new("../../../s/d")), Path::new("../s/d"));
    assert_eq!(join_lexically(Path::new("a"), Path::new("..")), Path::new("."));
    assert_eq!(file_dir(Path::new("p.toml")), Path::new("."));
    assert_eq!(file_dir(Path::new("pipelines/p.toml")), Path::new("pipelines"));
}

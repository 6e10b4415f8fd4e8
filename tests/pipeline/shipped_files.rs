//! Every pipeline file shipped in `pipelines/` parses and validates (stage parameters, names,
//! dependencies), so a documented command never fails on its own file.

use crate::common;

#[test]
fn every_shipped_pipeline_file_validates() {
    let mut files = Vec::new();
    let mut dirs = vec![common::repo_root().join("pipelines")];
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                dirs.push(p);
            } else if p.extension().is_some_and(|x| x == "toml") {
                files.push(p);
            }
        }
    }
    files.sort();
    assert!(files.len() >= 10, "{files:?}");
    let bad: Vec<String> = files
        .iter()
        .filter_map(|f| neuromorph::pipeline::Plan::load(f).err().map(|e| format!("{}: {e}", f.display())))
        .collect();
    assert!(bad.is_empty(), "{bad:#?}");
    println!("{} pipeline files validate", files.len());
}

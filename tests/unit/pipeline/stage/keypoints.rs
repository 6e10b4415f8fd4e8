//! Unit tests of `src/pipeline/stage/keypoints.rs`.

use neuromorph::pipeline::hash::slash_path;
use neuromorph::pipeline::stage::keypoints::*;
use neuromorph::pipeline::stage::Stage;
use std::path::Path;

#[test]
fn spec_defaults_and_validation() {
    let s: KeypointsSpec = toml::from_str("template = { dir = \"corres\" }\ncount = 20").unwrap();
    assert_eq!(s.template, TemplateSpec { dir: "corres".into(), extension: "vts".into(), one_based: false });
    assert_eq!(
        (s.missing, s.out.as_path(), s.shapes_dir.as_path()),
        (0.0, Path::new("keypoints"), Path::new("shapes"))
    );
    assert!(s.clone().build().is_ok());
    assert!(toml::from_str::<KeypointsSpec>("count = 20").is_err(), "template is required");
    assert!(toml::from_str::<KeypointsSpec>("template = { dir = \"c\", base = 1 }\ncount = 2").is_err());
    assert!(toml::from_str::<KeypointsSpec>("template = { dir = \"c\" }\ncount = 2\nbogus = 1").is_err());
    let e = KeypointsSpec { count: 2, ..s.clone() }.build().unwrap_err().to_string();
    assert!(e.contains("at least 3"), "{e}");
    let e = KeypointsSpec { missing: 1.0, ..s.clone() }.build().unwrap_err().to_string();
    assert!(e.contains("[0, 1)"), "{e}");
    assert!(KeypointsSpec { out: "..".into(), ..s.clone() }.build().is_err());
    assert!(KeypointsSpec { shapes: Some(vec!["a".into(), "a".into()]), ..s.clone() }.build().is_err());
    let st = KeypointsSpec { shapes: Some(vec!["a".into()]), ..s }.build().unwrap();
    let inputs: Vec<String> = st.inputs().iter().map(|p| slash_path(p)).collect();
    assert_eq!(inputs, ["shapes/a.off", "corres"]);
}

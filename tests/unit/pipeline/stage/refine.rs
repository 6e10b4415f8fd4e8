//! Unit tests of `src/pipeline/stage/refine.rs`.

use neuromorph::geometry::spectral::ZoomOutSchedule;
use neuromorph::pipeline::stage::refine::*;
use std::path::Path;

#[test]
fn spec_defaults_and_validation() {
    let s: RefineSpec = toml::from_str("").unwrap();
    assert_eq!(s.init, InitSpec::default());
    assert_eq!(s.zoomout, ZoomOutSchedule { k_init: 20, k_final: 100, step: 5, subsample: None });
    assert_eq!(s.out, Path::new("refined"));
    let nn: RefineSpec = toml::from_str("init = \"nearest_neighbour\"\nzoomout = { k_final = 60 }").unwrap();
    assert_eq!(nn.init, InitSpec::Baseline(InitBaseline::NearestNeighbour));
    assert_eq!(nn.zoomout.k_final, 60);
    let m: RefineSpec = toml::from_str("init = { maps = \"m\", pattern = \"{source}-{target}\" }").unwrap();
    assert!(matches!(&m.init, InitSpec::Maps(i) if i.maps == Path::new("m") && i.pattern == "{source}-{target}"));
    assert!(toml::from_str::<RefineSpec>("bogus = 1").is_err());
    assert!(toml::from_str::<RefineSpec>("zoomout = { k = 3 }").is_err());
    assert!(toml::from_str::<RefineSpec>("init = \"random\"").is_err());
    assert!(s.clone().build().is_ok());
    assert!(RefineSpec { out: "..".into(), ..s.clone() }.build().is_err());
    assert!(RefineSpec { pattern: "{source}".into(), ..s.clone() }.build().is_err());
    let bad = ZoomOutSchedule { k_init: 20, k_final: 101, step: 5, subsample: None };
    assert!(RefineSpec { zoomout: bad, ..s }.build().is_err());
}

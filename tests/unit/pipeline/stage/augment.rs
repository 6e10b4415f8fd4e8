//! Unit tests of `src/pipeline/stage/augment.rs`.

use neuromorph::augment::PairChoice;
use neuromorph::mesh::io::MeshFormat;
use neuromorph::pipeline::stage::augment::*;

#[test]
fn spec_parses_every_pair_and_correspondence_form() {
    let s: AugmentSpec = toml::from_str("pairs = { nearest = 3 }\ncorrespondence = \"shared_topology\"").unwrap();
    assert_eq!(s.pairs, PairChoice::Nearest(3));
    assert_eq!(s.correspondence, CorrespondenceSpec::SharedTopology);
    assert_eq!(s.times, [0.25, 0.5, 0.75]);
    assert_eq!(s.formats, [MeshFormat::Ply]);
    let s: AugmentSpec = toml::from_str(
        "pairs = { list = [[\"a\", \"b\"]] }\ncorrespondence = { maps = { dir = \"maps\" } }\nformats = [\"obj\", \"off\"]\nigr = { points = 10 }",
    )
    .unwrap();
    assert!(matches!(&s.correspondence, CorrespondenceSpec::Maps(m) if m.pattern == "{source}_to_{target}"));
    assert_eq!(s.igr.as_ref().unwrap().class, "augment");
    assert!(s.clone().build().is_ok());
    let bad = |t: &str| {
        toml::from_str::<AugmentSpec>(t)
            .map_err(|e| e.to_string())
            .and_then(|s| s.build().map(|_| ()).map_err(|e| e.to_string()))
    };
    assert!(bad("times = [1.5]").unwrap_err().contains("[0, 1]"));
    assert!(bad("times = [0.5, 0.50001]").unwrap_err().contains("decimals"));
    assert!(bad("pairs = { nearest = 0 }").is_err());
    assert!(bad("out = \"../x\"").is_err());
    assert!(bad("colour = 1").is_err());
    assert!(bad("igr = { points = 0 }").is_err());
}

//! Unit tests of `src/pipeline/plan.rs`.

use neuromorph::pipeline::plan::*;
use neuromorph::pipeline::spec::PipelineFile;
use neuromorph::pipeline::PipelineError;
use std::path::Path;

fn plan(text: &str) -> Result<Plan, PipelineError> {
    Plan::from_file(PipelineFile::parse(text, Path::new("p.toml"))?, Path::new("p.toml"))
}

const HEAD: &str = "[pipeline]\nname = \"p\"\nseed = 1\n";

#[test]
fn validation() {
    let gen = "[[stage]]\nkind = \"generate\"\nfigure = \"humanoid\"\ncount = 2\n";
    let scan = "[[stage]]\nkind = \"scan\"\n";
    assert!(plan(&format!("{HEAD}{gen}{scan}")).is_ok());
    let e = plan(&format!("{HEAD}{scan}{gen}")).unwrap_err().to_string();
    assert!(e.contains("only read earlier"), "{e}");
    let e = plan(&format!("{HEAD}{gen}{gen}")).unwrap_err().to_string();
    assert!(e.contains("two stages are named"), "{e}");
    let e = plan(&format!("{HEAD}{gen}name = \"g2\"\n{gen}")).unwrap_err().to_string();
    assert!(e.contains("overlaps"), "{e}");
    let e = plan(&format!("{HEAD}{gen}out = \"../x\"\n")).unwrap_err().to_string();
    assert!(e.contains("inside the run folder"), "{e}");
    let e = plan(&format!("{HEAD}{}", gen.replace("count = 2", "count = 0"))).unwrap_err().to_string();
    assert!(e.contains("count must be at least 1"), "{e}");
    let e = plan(&format!("{HEAD}{scan}out = \"x.txt\"\n")).unwrap_err().to_string();
    assert!(e.contains(".csv or .json"), "{e}");
    let e = plan(HEAD).unwrap_err().to_string();
    assert!(e.contains("no [[stage]]"), "{e}");
    assert!(overlaps(Path::new("a/b"), Path::new("a")));
    assert!(!overlaps(Path::new("ab"), Path::new("a")));
}

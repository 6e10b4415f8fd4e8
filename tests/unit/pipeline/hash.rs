//! Unit tests of `src/pipeline/hash.rs`.

use neuromorph::pipeline::hash::*;
use neuromorph::pipeline::paths::PathBase;
use std::path::Path;

#[test]
fn resolve_folds_parent_components_lexically() {
    assert_eq!(resolve(Path::new("out/a"), Path::new("../b/c")), Path::new("out/b/c"));
    assert_eq!(resolve(Path::new("out/a"), Path::new("../../../s/d")), Path::new("../s/d"));
    assert_eq!(resolve(Path::new("/r/a"), Path::new("./x/../y")), Path::new("/r/a/y"));
    assert_eq!(resolve(Path::new("out"), Path::new("/abs")), Path::new("/abs"));
    assert_eq!(resolve(Path::new("a"), Path::new("..")), Path::new("."));
}

#[test]
fn folder_records_are_sorted_relative_and_skip_hidden() {
    let d = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(d.path().join("x/sub")).unwrap();
    std::fs::write(d.path().join("x/b.txt"), b"bb").unwrap();
    std::fs::write(d.path().join("x/a.txt"), b"a").unwrap();
    std::fs::write(d.path().join("x/sub/c.txt"), b"c").unwrap();
    std::fs::write(d.path().join("x/.hidden.tmp"), b"zz").unwrap();
    let base = PathBase::run_folder_only(d.path());
    let r = collect_files(&base, Path::new("x")).unwrap().unwrap();
    let paths: Vec<_> = r.iter().map(|f| f.path.as_str()).collect();
    assert_eq!(paths, ["x/a.txt", "x/b.txt", "x/sub/c.txt"]);
    assert_eq!(r[1].size, 2);
    assert_eq!(r[0].blake3, blake3::hash(b"a").to_hex().to_string());
    // A link to a file is hashed through it; a broken link and a link to a folder are not.
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink("a.txt", d.path().join("x/link.txt")).unwrap();
        std::os::unix::fs::symlink("gone.txt", d.path().join("x/dangling.txt")).unwrap();
        std::os::unix::fs::symlink("sub", d.path().join("x/subdir")).unwrap();
        let r = collect_files(&base, Path::new("x")).unwrap().unwrap();
        let paths: Vec<_> = r.iter().map(|f| f.path.as_str()).collect();
        assert_eq!(paths, ["x/a.txt", "x/b.txt", "x/link.txt", "x/sub/c.txt"]);
        assert_eq!(r[2].blake3, r[0].blake3);
        for l in ["link.txt", "dangling.txt", "subdir"] {
            std::fs::remove_file(d.path().join("x").join(l)).unwrap();
        }
    }
    let one = collect_files(&base, Path::new("x/a.txt")).unwrap().unwrap();
    assert_eq!(one[0].path, "x/a.txt");
    assert!(collect_files(&base, Path::new("nope")).unwrap().is_none());
}

#[test]
fn stage_seeds_differ_by_name_and_seed_and_are_stable() {
    assert_eq!(derive_seed(1, "generate"), derive_seed(1, "generate"));
    assert_ne!(derive_seed(1, "generate"), derive_seed(2, "generate"));
    assert_ne!(derive_seed(1, "generate"), derive_seed(1, "scan"));
}

#[test]
fn inside_relative() {
    assert!(is_inside_relative(Path::new("a/b")));
    assert!(!is_inside_relative(Path::new("../a")));
    assert!(!is_inside_relative(Path::new("/a")));
    assert!(!is_inside_relative(Path::new("")));
}

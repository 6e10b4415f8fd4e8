//! Unit tests of `src/pipeline/scan/mod.rs`.

mod stats;

use neuromorph::pipeline::scan::*;

const TET: &str = "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";

#[test]
fn sorted_rows_default_extensions_and_patterns() {
    let d = tempfile::tempdir().unwrap();
    std::fs::create_dir(d.path().join("sub")).unwrap();
    std::fs::write(d.path().join("b.OFF"), TET).unwrap();
    std::fs::write(d.path().join("a.off"), "garbage").unwrap();
    std::fs::write(d.path().join("sub/c.off"), TET).unwrap();
    std::fs::write(d.path().join("notes.txt"), "x").unwrap();
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink("b.OFF", d.path().join("link.off")).unwrap();
        std::os::unix::fs::symlink("nowhere.off", d.path().join("dangling.off")).unwrap();
        std::os::unix::fs::symlink("sub", d.path().join("subdir.off")).unwrap();
        let r = scan(d.path(), &ScanOptions::default()).unwrap();
        let rows: Vec<_> = r.rows.iter().map(|r| (r.path.as_str(), r.result.is_ok())).collect();
        assert_eq!(
            rows,
            [("a.off", false), ("b.OFF", true), ("dangling.off", false), ("link.off", true), ("sub/c.off", true)]
        );
        assert!(r.rows[2].result.as_ref().unwrap_err().starts_with("broken symbolic link"));
        for l in ["link.off", "dangling.off", "subdir.off"] {
            std::fs::remove_file(d.path().join(l)).unwrap();
        }
    }
    let r = scan(d.path(), &ScanOptions::default()).unwrap();
    let paths: Vec<_> = r.rows.iter().map(|r| r.path.as_str()).collect();
    assert_eq!(paths, ["a.off", "b.OFF", "sub/c.off"]);
    assert_eq!(r.n_ok(), 2);
    assert_eq!(r.rows[1].format, "off");
    assert_eq!(r.failures().count(), 1);
    assert!(!r.rows[0].result.as_ref().unwrap_err().contains(&d.path().display().to_string()));

    let r = scan(d.path(), &ScanOptions { patterns: vec!["sub/*".into(), "*.txt".into()] }).unwrap();
    let paths: Vec<_> = r.rows.iter().map(|r| r.path.as_str()).collect();
    assert_eq!(paths, ["notes.txt", "sub/c.off"]);
    assert!(r.rows[0].result.is_err());

    assert!(matches!(scan(&d.path().join("none"), &ScanOptions::default()), Err(ScanError::MissingRoot { .. })));
    assert!(matches!(scan(d.path(), &ScanOptions { patterns: vec!["a[".into()] }), Err(ScanError::Pattern { .. })));
    let single = scan(&d.path().join("b.OFF"), &ScanOptions::default()).unwrap();
    assert_eq!(single.rows[0].path, "b.OFF");
}

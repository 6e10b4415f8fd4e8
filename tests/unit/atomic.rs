//! Unit tests of `src/atomic.rs`.

use neuromorph::atomic::*;
use std::io::Write;

#[test]
fn stale_temp_files_are_found_by_name_and_removed() {
    let dir = tempfile::tempdir().unwrap();
    // A real temporary name, kept as a kill would keep it.
    let kept = tempfile::Builder::new().prefix(".a.csv.").suffix(".tmp").tempfile_in(dir.path()).unwrap();
    let (_, tmp_path) = kept.keep().unwrap();
    assert!(is_atomic_temp_name(&tmp_path.file_name().unwrap().to_string_lossy()));
    std::fs::create_dir(dir.path().join("sub")).unwrap();
    std::fs::write(dir.path().join("sub/.b.ply.Ab3dE9.tmp"), b"x").unwrap();
    for keep in ["a.tmp", ".a.tmp", ".x.toolong1.tmp", ".train_log.timing.csv", "b.Ab3dE9.tmp"] {
        assert!(!is_atomic_temp_name(keep), "{keep}");
        std::fs::write(dir.path().join(keep), b"y").unwrap();
    }
    assert_eq!(remove_stale_temp_files(dir.path()).unwrap(), 2);
    assert!(!tmp_path.exists() && !dir.path().join("sub/.b.ply.Ab3dE9.tmp").exists());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 6);
}

#[test]
fn writes_and_leaves_no_temp_on_error() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("a.txt");
    write_atomic(&p, b"hello").unwrap();
    assert_eq!(std::fs::read(&p).unwrap(), b"hello");
    let r = write_atomic_with(&p, |w| {
        w.write_all(b"partial")?;
        Err(std::io::Error::other("interrupted"))
    });
    assert!(r.is_err());
    assert_eq!(std::fs::read(&p).unwrap(), b"hello");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

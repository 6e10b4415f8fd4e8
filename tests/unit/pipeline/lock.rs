//! Unit tests of `src/pipeline/lock.rs`.

use neuromorph::pipeline::item::Shard;
use neuromorph::pipeline::lock::*;

#[test]
fn one_unsharded_writer_and_distinct_shards() {
    let d = tempfile::tempdir().unwrap();
    let a = RunLock::acquire(d.path(), None).unwrap();
    let e = RunLock::acquire(d.path(), None).unwrap_err().to_string();
    assert!(e.contains(&format!("pid {}", std::process::id())) && e.contains("another run"), "{e}");
    assert!(e.contains("the whole run"), "{e}");
    assert!(RunLock::acquire(d.path(), Shard::new(0, 2)).is_err());
    drop(a);
    let s0 = RunLock::acquire(d.path(), Shard::new(0, 2)).unwrap();
    let s1 = RunLock::acquire(d.path(), Shard::new(1, 2)).unwrap();
    let e = RunLock::acquire(d.path(), Shard::new(1, 2)).unwrap_err().to_string();
    assert!(e.contains("shard 1/2 running"), "{e}");
    let e = RunLock::acquire(d.path(), None).unwrap_err().to_string();
    assert!(e.contains("another run") && e.contains("shard 0/2") && e.contains("shard 1/2"), "{e}");
    drop((s0, s1));
    RunLock::acquire(d.path(), None).unwrap();
}

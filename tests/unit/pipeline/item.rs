//! Unit tests of `src/pipeline/item.rs`.

use neuromorph::pipeline::error::BoxError;
use neuromorph::pipeline::item::*;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

fn ctx(dir: &Path, shard: Option<Shard>, force: bool) -> ItemRun {
    ItemRun {
        run_dir: dir.to_path_buf(),
        stage: "work".into(),
        shard,
        force,
        progress: false,
        stop: neuromorph::interrupt::stop_flag(),
    }
}

fn items(n: usize) -> Vec<Item> {
    (0..n).map(|i| Item { id: format!("it{i:02}"), key: format!("key{i}") }).collect()
}

/// Writes `out/<id>.txt`, counting calls, failing for the ids in `fail`.
fn writer<'a>(
    dir: &'a Path,
    calls: &'a Mutex<Vec<String>>,
    fail: &'a [&'a str],
) -> impl Fn(usize, &Item) -> Result<ItemOutput, BoxError> + Sync + 'a {
    move |_, it| {
        calls.lock().unwrap().push(it.id.clone());
        if fail.contains(&it.id.as_str()) {
            return Err(format!("simulated interruption at {}", it.id).into());
        }
        let rel = PathBuf::from("out").join(format!("{}.txt", it.id));
        neuromorph::atomic::write_atomic(&dir.join(&rel), it.key.as_bytes())?;
        Ok(ItemOutput { files: vec![rel], data: serde_json::json!({"id": it.id}) })
    }
}

#[test]
fn shard_parse_and_partition() {
    assert_eq!("1/3".parse::<Shard>().unwrap(), Shard { index: 1, count: 3 });
    assert!("3/3".parse::<Shard>().is_err());
    assert!("0/0".parse::<Shard>().is_err());
    assert!("x".parse::<Shard>().is_err());
    let shards: Vec<Shard> = (0..3).map(|k| Shard::new(k, 3).unwrap()).collect();
    for i in 0..100 {
        assert_eq!(shards.iter().filter(|s| s.contains(i)).count(), 1, "item {i}");
    }
}

#[test]
fn interrupted_stage_resumes_only_unfinished_items() {
    let d = tempfile::tempdir().unwrap();
    let its = items(10);
    let calls = Mutex::new(Vec::new());
    let s = for_each_item(&ctx(d.path(), None, false), &its, writer(d.path(), &calls, &["it03", "it07"])).unwrap();
    assert_eq!((s.counts.done, s.counts.failed, s.counts.reused), (8, 2, 0));
    assert_eq!(s.failures.iter().map(|f| f.item.as_str()).collect::<Vec<_>>(), ["it03", "it07"]);
    assert!(s.failures[0].error.contains("simulated interruption at it03"));

    let ledger = ItemLedger::new(d.path(), "work");
    let failed_files = || {
        std::fs::read_dir(&ledger.dir)
            .unwrap()
            .filter_map(Result::ok)
            .filter(|e| e.file_name().to_string_lossy().ends_with(".failed.json"))
            .count()
    };
    assert_eq!(failed_files(), 2);
    let text = std::fs::read_to_string(ledger.failure_file_of("it03")).unwrap();
    assert!(text.contains("simulated interruption at it03"), "{text}");
    calls.lock().unwrap().clear();
    let s = for_each_item(&ctx(d.path(), None, false), &its, writer(d.path(), &calls, &[])).unwrap();
    assert_eq!((s.counts.done, s.counts.failed, s.counts.reused), (2, 0, 8));
    assert_eq!(failed_files(), 0, "a finished item's failure record is gone");
    let mut redone = calls.lock().unwrap().clone();
    redone.sort();
    assert_eq!(redone, ["it03", "it07"]);
    assert_eq!(s.records.len(), 10);
    assert_eq!(s.records[4].data["id"], "it04");

    // A changed key, a tampered output and a deleted output each redo exactly that item.
    let mut its2 = its.clone();
    its2[1].key = "changed".into();
    std::fs::write(d.path().join("out/it05.txt"), b"tampered").unwrap();
    std::fs::remove_file(d.path().join("out/it09.txt")).unwrap();
    calls.lock().unwrap().clear();
    let s = for_each_item(&ctx(d.path(), None, false), &its2, writer(d.path(), &calls, &[])).unwrap();
    assert_eq!((s.counts.done, s.counts.reused), (3, 7));
    let redone: BTreeSet<String> = calls.lock().unwrap().iter().cloned().collect();
    assert_eq!(redone, ["it01", "it05", "it09"].iter().map(|s| s.to_string()).collect());

    // --force redoes everything.
    let s = for_each_item(&ctx(d.path(), None, true), &its2, writer(d.path(), &calls, &[])).unwrap();
    assert_eq!((s.counts.done, s.counts.reused), (10, 0));
}

#[test]
fn shards_split_work_and_a_full_run_reuses_them() {
    let d = tempfile::tempdir().unwrap();
    let its = items(7);
    let calls = Mutex::new(Vec::new());
    let mut seen = BTreeSet::new();
    for k in 0..3 {
        calls.lock().unwrap().clear();
        let s = for_each_item(&ctx(d.path(), Shard::new(k, 3), false), &its, writer(d.path(), &calls, &[])).unwrap();
        assert_eq!(s.counts.total, 7);
        assert_eq!(s.counts.selected, [3, 2, 2][k]);
        for id in calls.lock().unwrap().iter() {
            assert!(seen.insert(id.clone()), "{id} computed by two shards");
        }
    }
    assert_eq!(seen.len(), 7);
    let s = for_each_item(&ctx(d.path(), None, false), &its, writer(d.path(), &calls, &[])).unwrap();
    assert_eq!((s.counts.done, s.counts.reused), (0, 7));
}

#[test]
fn a_panicking_item_is_a_failure_not_a_crash() {
    let d = tempfile::tempdir().unwrap();
    let n = AtomicUsize::new(0);
    let s = for_each_item(&ctx(d.path(), None, false), &items(4), |i, _| {
        n.fetch_add(1, Ordering::SeqCst);
        if i == 2 {
            panic!("boom");
        }
        Ok(ItemOutput::default())
    })
    .unwrap();
    assert_eq!(n.load(Ordering::SeqCst), 4);
    assert_eq!(s.counts.failed, 1);
    assert!(s.failures[0].error.contains("boom"));
}

//! Unit tests of `src/pipeline/runner.rs`.

use neuromorph::pipeline::error::error_chain;
use neuromorph::pipeline::item::{for_each_item, Item, ItemOutput};
use neuromorph::pipeline::manifest::{Manifest, StageStatus};
use neuromorph::pipeline::plan::Plan;
use neuromorph::pipeline::runner::*;
use neuromorph::pipeline::stage::{Stage, StageContext, StageReport};
use neuromorph::pipeline::PipelineError;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// Writes `work/<id>.txt` per item; fails the ids in `fail`, or the whole stage when `fatal`.
#[derive(Debug, Default)]
struct Flaky {
    fail: Mutex<BTreeSet<String>>,
    fatal: Mutex<bool>,
    calls: Mutex<Vec<String>>,
}

#[derive(Debug)]
struct FlakyStage(Arc<Flaky>);

impl Stage for FlakyStage {
    fn name(&self) -> &str {
        "flaky"
    }
    fn kind(&self) -> &'static str {
        "flaky"
    }
    fn params(&self) -> serde_json::Value {
        serde_json::json!({ "n": 6 })
    }
    fn inputs(&self) -> Vec<PathBuf> {
        Vec::new()
    }
    fn outputs(&self) -> Vec<PathBuf> {
        vec![PathBuf::from("work")]
    }
    fn run(&self, ctx: &StageContext) -> Result<StageReport, PipelineError> {
        if *self.0.fatal.lock().unwrap() {
            return Err(PipelineError::stage("flaky", "disk on fire"));
        }
        let items: Vec<Item> = (0..6)
            .map(|i| format!("i{i}"))
            .map(|id| Item { key: ctx.item_key(&id, &serde_json::Value::Null), id })
            .collect();
        let s = for_each_item(&ctx.item_run(), &items, |_, it| {
            self.0.calls.lock().unwrap().push(it.id.clone());
            if self.0.fail.lock().unwrap().contains(&it.id) {
                return Err(format!("{} failed", it.id).into());
            }
            let rel = PathBuf::from("work").join(format!("{}.txt", it.id));
            neuromorph::atomic::write_atomic(&ctx.path(&rel), it.id.as_bytes())?;
            Ok(ItemOutput { files: vec![rel], data: serde_json::Value::Null })
        })?;
        Ok(StageReport { items: Some(s.counts), failures: s.failures, ..Default::default() })
    }
}

fn plan(flaky: &Arc<Flaky>) -> Plan {
    Plan {
        path: "t.toml".into(),
        name: "t".into(),
        seed: 1,
        out: None,
        file_dir: ".".into(),
        stages: vec![Box::new(FlakyStage(flaky.clone()))],
    }
}

/// Writes `note.txt`.
#[derive(Debug)]
struct NoteStage;

impl Stage for NoteStage {
    fn name(&self) -> &str {
        "note"
    }
    fn kind(&self) -> &'static str {
        "note"
    }
    fn params(&self) -> serde_json::Value {
        serde_json::Value::Null
    }
    fn inputs(&self) -> Vec<PathBuf> {
        Vec::new()
    }
    fn outputs(&self) -> Vec<PathBuf> {
        vec![PathBuf::from("note.txt")]
    }
    fn run(&self, ctx: &StageContext) -> Result<StageReport, PipelineError> {
        neuromorph::atomic::write_atomic(&ctx.path(Path::new("note.txt")), b"n")
            .map_err(|e| PipelineError::io("note.txt", e))?;
        Ok(StageReport::default())
    }
}

fn calls(f: &Flaky) -> Vec<String> {
    let mut v = std::mem::take(&mut *f.calls.lock().unwrap());
    v.sort();
    v
}

#[test]
fn failed_items_leave_the_stage_partial_and_only_they_are_redone() {
    let d = tempfile::tempdir().unwrap();
    let opts = RunOptions { run_dir: d.path().to_path_buf(), ..Default::default() };
    let f = Arc::new(Flaky::default());
    f.fail.lock().unwrap().extend(["i1".to_string(), "i4".to_string()]);
    let s = run(&plan(&f), &opts).unwrap();
    assert!(s.has_failed_items());
    assert_eq!(calls(&f).len(), 6);
    let m = Manifest::load(&s.manifest).unwrap();
    assert_eq!(m.stages[0].status, StageStatus::Partial);
    assert_eq!(m.stages[0].failures.len(), 2);
    assert!(m.stages[0].failures[0].error.contains("i1 failed"));
    assert_eq!(m.stages[0].outputs.len(), 4);

    f.fail.lock().unwrap().clear();
    let s = run(&plan(&f), &opts).unwrap();
    assert!(!s.has_failed_items());
    assert!(matches!(&s.stages[0].action, StageAction::Ran { reason, .. } if reason == "last run partial"));
    assert_eq!(calls(&f), ["i1", "i4"]);
    let m = Manifest::load(&s.manifest).unwrap();
    assert_eq!(m.stages[0].status, StageStatus::Complete);
    assert_eq!(m.stages[0].items.as_ref().map(|c| (c.done, c.reused)), Some((2, 4)));

    assert_eq!(run(&plan(&f), &opts).unwrap().stages[0].action, StageAction::Cached);
    assert!(calls(&f).is_empty());
}

#[test]
fn an_interrupted_or_failed_stage_is_rerun_and_resumes_from_the_ledger() {
    let d = tempfile::tempdir().unwrap();
    let opts = RunOptions { run_dir: d.path().to_path_buf(), ..Default::default() };
    let f = Arc::new(Flaky::default());
    let s = run(&plan(&f), &opts).unwrap();
    calls(&f);
    // A kill during the stage leaves its record `running`.
    let mut m = Manifest::load(&s.manifest).unwrap();
    m.stages[0].status = StageStatus::Running;
    m.save(&s.manifest).unwrap();
    let s = run(&plan(&f), &opts).unwrap();
    assert!(matches!(&s.stages[0].action, StageAction::Ran { reason, .. } if reason == "last run interrupted"));
    assert!(calls(&f).is_empty(), "every item came from the ledger");

    *f.fatal.lock().unwrap() = true;
    let e = run(&plan(&f), &RunOptions { force: true, ..opts.clone() }).unwrap_err();
    assert!(error_chain(&e).contains("disk on fire"), "{}", error_chain(&e));
    let m = Manifest::load(&d.path().join("manifest.json")).unwrap();
    assert_eq!(m.stages[0].status, StageStatus::Failed);
    assert!(m.stages[0].error.as_deref().unwrap_or("").contains("disk on fire"));
    *f.fatal.lock().unwrap() = false;
    let s = run(&plan(&f), &opts).unwrap();
    assert!(matches!(&s.stages[0].action, StageAction::Ran { reason, .. } if reason == "last run failed"));
}

#[test]
fn until_ends_the_run_at_its_stage_and_failed_items_can_halt_it() {
    let d = tempfile::tempdir().unwrap();
    let f = Arc::new(Flaky::default());
    f.fail.lock().unwrap().insert("i1".to_string());
    let mut p = plan(&f);
    p.stages.push(Box::new(NoteStage));
    let opts = RunOptions { run_dir: d.path().to_path_buf(), ..Default::default() };
    let s = run(&p, &RunOptions { until: Some("flaky".into()), ..opts.clone() }).unwrap();
    assert!(matches!(s.stages[0].action, StageAction::Ran { failed_items: 1, .. }), "{:?}", s.stages[0]);
    assert_eq!(s.stages[1].action, StageAction::NotSelected);
    let s = run(&p, &RunOptions { halt_on_failed_items: true, ..opts.clone() }).unwrap();
    assert!(
        matches!(&s.stages[1].action, StageAction::Blocked(why) if why.contains("`flaky` has failed items")),
        "{:?}",
        s.stages[1]
    );
    let s = run(&p, &opts).unwrap();
    assert!(matches!(s.stages[1].action, StageAction::Ran { failed_items: 0, .. }), "{:?}", s.stages[1]);
    assert!(run(&p, &RunOptions { until: Some("nope".into()), ..opts }).is_err());
}

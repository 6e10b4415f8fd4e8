//! Runs a plan in order with per-stage caching by content hash: a stage is skipped when its
//! recorded key (code identity, kind, parameters, seed, input hashes) matches and its outputs
//! exist with the recorded hashes. `--force` re-runs, `--dry-run` only says what would run,
//! `--only` selects one stage, `--shard K/N` restricts per-item work to one shard.

use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::pipeline::error::error_chain;
use crate::pipeline::hash::{collect_files, derive_seed, hash_json, FileRecord};
use crate::pipeline::item::Shard;
use crate::pipeline::manifest::{Manifest, StageRecord, StageStatus, CODE_ID, TOOL_VERSION};
use crate::pipeline::plan::{overlaps, Plan};
use crate::pipeline::stage::{Stage, StageContext};
use crate::pipeline::PipelineError;

/// How to run a plan.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// The run folder (created if needed).
    pub run_dir: PathBuf,
    /// Re-run the selected stages and redo all their items even when up to date.
    pub force: bool,
    /// Report what would run; write nothing.
    pub dry_run: bool,
    /// Run only the stage with this name (its inputs must already exist).
    pub only: Option<String>,
    /// Do not run these stages (their outputs, when later stages read them, must already exist
    /// or the later stages' inputs must point elsewhere, e.g. with `--set`).
    pub skip: Vec<String>,
    /// Per-item shard.
    pub shard: Option<Shard>,
    /// Progress bars on stderr for per-item stages.
    pub progress: bool,
}

/// What happened to one stage.
#[derive(Debug, Clone, PartialEq)]
pub enum StageAction {
    /// It ran; its status and why it ran.
    Ran {
        /// Final status.
        status: StageStatus,
        /// Why it was not up to date.
        reason: String,
        /// Wall time, seconds.
        wall_s: f64,
        /// Failed items.
        failed_items: usize,
    },
    /// Up to date: not run.
    Cached,
    /// Dry run: it would run, and why.
    WouldRun(String),
    /// Dry run: up to date.
    UpToDate,
    /// Not selected by `--only`.
    NotSelected,
    /// Left out by `--skip`.
    Skipped,
    /// Not run: an earlier stage only processed one shard.
    Blocked(String),
}

/// The outcome of one stage of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct StageOutcome {
    /// Stage name.
    pub name: String,
    /// Stage kind.
    pub kind: String,
    /// What happened.
    pub action: StageAction,
}

/// The outcome of a run.
#[derive(Debug, Clone)]
pub struct RunSummary {
    /// Per stage, in order.
    pub stages: Vec<StageOutcome>,
    /// The manifest written (not written in a dry run).
    pub manifest: PathBuf,
}

impl RunSummary {
    /// True when some stage finished with failed items.
    pub fn has_failed_items(&self) -> bool {
        self.stages.iter().any(|s| matches!(s.action, StageAction::Ran { failed_items, .. } if failed_items > 0))
    }
}

/// Runs `plan` as `opts` says. A stage error stops the run (recorded as `failed` in the
/// manifest); failed items do not.
pub fn run(plan: &Plan, opts: &RunOptions) -> Result<RunSummary, PipelineError> {
    let run_dir = &opts.run_dir;
    for name in opts.only.iter().chain(&opts.skip) {
        plan.stage(name)?;
    }
    // One writer per run folder (shards of one run side by side): held until the run returns.
    let _lock = if opts.dry_run {
        None
    } else {
        std::fs::create_dir_all(run_dir).map_err(|e| PipelineError::io(run_dir, e))?;
        // A read-only folder fails here, not after the first stage's work.
        tempfile::tempfile_in(run_dir)
            .map_err(|source| PipelineError::NotWritable { run_dir: run_dir.clone(), source })?;
        let lock = crate::pipeline::lock::RunLock::acquire(run_dir, opts.shard)?;
        // The only writer now: what a killed run's atomic writes left is garbage. (Shards run side
        // by side, so a shard leaves the sweep to the next whole run.)
        if opts.shard.is_none() {
            match crate::atomic::remove_stale_temp_files(run_dir) {
                Ok(0) => {}
                Ok(n) => tracing::info!("removed {n} temporary files an interrupted run left"),
                Err(e) => return Err(PipelineError::io(run_dir, e)),
            }
        }
        Some(lock)
    };
    let paths = plan.path_base(run_dir);
    let manifest_path = run_dir.join(Manifest::file_name(opts.shard));
    let previous = Manifest::load(&run_dir.join(Manifest::file_name(None)));
    let mut manifest = Manifest {
        tool_version: TOOL_VERSION.into(),
        pipeline: plan.name.clone(),
        seed: plan.seed,
        shard: opts.shard,
        stages: Vec::new(),
    };
    // Stages not reached (or not selected) keep their previous records.
    let mut records: Vec<Option<StageRecord>> =
        plan.stages.iter().map(|s| previous.as_ref().and_then(|m| m.stage(s.name())).cloned()).collect();
    let mut outcomes = Vec::with_capacity(plan.stages.len());
    let mut will_change: Vec<(String, PathBuf)> = Vec::new();
    let mut blocked_by: Option<String> = None;

    for (i, stage) in plan.stages.iter().enumerate() {
        let name = stage.name().to_string();
        let outcome = |action| StageOutcome { name: name.clone(), kind: stage.kind().to_string(), action };
        if opts.skip.contains(&name) {
            outcomes.push(outcome(StageAction::Skipped));
            continue;
        }
        if opts.only.as_ref().is_some_and(|o| o != &name) {
            outcomes.push(outcome(StageAction::NotSelected));
            continue;
        }
        if let Some(b) = &blocked_by {
            outcomes.push(outcome(StageAction::Blocked(format!("stage `{b}` ran one shard only"))));
            continue;
        }
        let _span = tracing::info_span!("stage", name = %name).entered();
        let seed = derive_seed(plan.seed, &name);
        let params = stage.params();
        let params_key = hash_json(&serde_json::json!({
            "code": CODE_ID, "kind": stage.kind(), "params": params, "seed": seed,
        }));

        let mut inputs = Vec::new();
        let mut missing = None;
        for decl in stage.inputs() {
            match collect_files(&paths, &decl)? {
                Some(files) => inputs.extend(files),
                None => missing = missing.or(Some(decl)),
            }
        }
        let upstream_change = stage
            .inputs()
            .iter()
            .find_map(|inp| will_change.iter().find(|(_, out)| overlaps(out, inp)).map(|(s, _)| s.clone()));
        if let Some(path) = missing {
            if opts.dry_run && upstream_change.is_some() {
                will_change.extend(stage.outputs().into_iter().map(|o| (name.clone(), o)));
                outcomes.push(outcome(StageAction::WouldRun(format!("input {} not produced yet", path.display()))));
                continue;
            }
            return Err(PipelineError::MissingInput { stage: name, path });
        }
        let key = hash_json(&serde_json::json!({
            "stage": params_key,
            "inputs": inputs.iter().map(|f| [&f.path, &f.blake3]).collect::<Vec<_>>(),
        }));
        let reason = if opts.force {
            Some("forced".to_string())
        } else if stage.always_run() {
            Some("runs every time".to_string())
        } else {
            stale_reason(records[i].as_ref(), &key, &params, seed, &inputs, &paths, stage.as_ref())?
        };

        let ctx = StageContext {
            run_dir: run_dir.clone(),
            paths: paths.clone(),
            stage: name.clone(),
            seed,
            shard: opts.shard,
            force: opts.force,
            params_key,
            progress: opts.progress,
        };
        if opts.dry_run {
            let action = match (reason, upstream_change) {
                (Some(r), _) => StageAction::WouldRun(r),
                (None, Some(up)) => StageAction::WouldRun(format!("stage `{up}` will run and may change its inputs")),
                (None, None) => StageAction::UpToDate,
            };
            let action = match action {
                StageAction::WouldRun(r) => match stage.dry_run_note(&ctx) {
                    Some(note) => StageAction::WouldRun(format!("{r}; {note}")),
                    None => StageAction::WouldRun(r),
                },
                other => other,
            };
            if matches!(action, StageAction::WouldRun(_)) {
                will_change.extend(stage.outputs().into_iter().map(|o| (name.clone(), o)));
            }
            outcomes.push(outcome(action));
            continue;
        }
        let Some(reason) = reason else {
            tracing::info!("up to date");
            if let Some(r) = records[i].as_mut() {
                r.cached = true;
            }
            save_for(&name, "recording it as up to date", &mut manifest, &records, &manifest_path)?;
            outcomes.push(outcome(StageAction::Cached));
            continue;
        };

        tracing::info!("running ({reason})");
        let mut record = StageRecord {
            name: name.clone(),
            kind: stage.kind().to_string(),
            status: StageStatus::Running,
            cached: false,
            key,
            seed,
            tool_version: TOOL_VERSION.into(),
            code: CODE_ID.into(),
            params,
            inputs,
            outputs: Vec::new(),
            wall_s: 0.0,
            items: None,
            failures: Vec::new(),
            summary: serde_json::Value::Null,
            error: None,
        };
        records[i] = Some(record.clone());
        save_for(&name, "recording its start", &mut manifest, &records, &manifest_path)?;

        let t0 = Instant::now();
        let result = stage.run(&ctx).and_then(|report| {
            let mut outputs = Vec::new();
            for decl in stage.outputs() {
                match collect_files(&paths, &decl)? {
                    Some(files) => outputs.extend(files),
                    None => return Err(PipelineError::MissingOutput { stage: name.clone(), path: decl }),
                }
            }
            Ok((report, outputs))
        });
        record.wall_s = t0.elapsed().as_secs_f64();
        match result {
            Err(e) => {
                let e = match e {
                    // However a stage passed it on, Ctrl-C is what stopped it.
                    _ if crate::interrupt::stop_requested() => PipelineError::Interrupted { stage: name.clone() },
                    e @ (PipelineError::Stage { .. }
                    | PipelineError::MissingOutput { .. }
                    | PipelineError::Item { .. }) => e,
                    other => PipelineError::Stage { stage: name.clone(), source: Box::new(other) },
                };
                record.status = StageStatus::Failed;
                record.error = Some(error_chain(&e));
                records[i] = Some(record);
                // The stage's own error is the one to report, even when the disk that failed it
                // cannot take the record either (the stage then stays `running`: rerun next time).
                if let Err(se) = save(&mut manifest, &records, &manifest_path) {
                    tracing::warn!("could not record the failure of stage `{name}`: {}", error_chain(&se));
                }
                return Err(e);
            }
            Ok((report, outputs)) => {
                let partial = report.partial_shard || !report.failures.is_empty();
                record.status = if partial { StageStatus::Partial } else { StageStatus::Complete };
                record.outputs = outputs;
                record.items = report.items;
                let failed_items = report.failures.len();
                record.failures = report.failures;
                record.summary = report.summary;
                let status = record.status;
                let wall_s = record.wall_s;
                records[i] = Some(record);
                // Its outputs are written; a manifest that cannot say so (a full disk) leaves the
                // stage `running`, and the next run redoes it.
                save_for(&name, "recording its end", &mut manifest, &records, &manifest_path)?;
                if report.partial_shard {
                    blocked_by = Some(name.clone());
                }
                tracing::info!("{} in {wall_s:.2} s", status_name(status));
                outcomes.push(outcome(StageAction::Ran { status, reason, wall_s, failed_items }));
            }
        }
        // Ctrl-C during a stage that stops cleanly by itself (training writes a checkpoint and
        // returns): the run ends here rather than feeding later stages a half-trained model.
        if crate::interrupt::stop_requested() {
            return Err(PipelineError::Interrupted { stage: name });
        }
    }
    Ok(RunSummary { stages: outcomes, manifest: manifest_path })
}

fn save(manifest: &mut Manifest, records: &[Option<StageRecord>], path: &Path) -> Result<(), PipelineError> {
    manifest.stages = records.iter().flatten().cloned().collect();
    manifest.save(path)
}

/// [`save`] on behalf of stage `stage`, whose name the error then carries (a full disk shows
/// first as a manifest that cannot be written).
fn save_for(
    stage: &str,
    what: &str,
    manifest: &mut Manifest,
    records: &[Option<StageRecord>],
    path: &Path,
) -> Result<(), PipelineError> {
    save(manifest, records, path).map_err(|e| PipelineError::Stage {
        stage: stage.to_string(),
        source: format!("{what}: {}", error_chain(&e)).into(),
    })
}

/// Why a stage must run, or `None` when its record is current and its outputs are intact.
fn stale_reason(
    prev: Option<&StageRecord>,
    key: &str,
    params: &serde_json::Value,
    seed: u64,
    inputs: &[FileRecord],
    paths: &crate::pipeline::paths::PathBase,
    stage: &dyn Stage,
) -> Result<Option<String>, PipelineError> {
    let Some(prev) = prev else { return Ok(Some("never run".into())) };
    if prev.status != StageStatus::Complete {
        return Ok(Some(format!("last run {}", status_name(prev.status))));
    }
    if prev.key != key {
        let why = if &prev.params != params {
            "parameters changed".to_string()
        } else if prev.inputs != inputs {
            "inputs changed".to_string()
        } else if prev.seed != seed {
            "seed changed".to_string()
        } else if prev.code != CODE_ID {
            let short = crate::build_info::short;
            format!("code changed (outputs of build {}, this is {})", short(&prev.code), short(CODE_ID))
        } else {
            "cache key changed".to_string()
        };
        return Ok(Some(why));
    }
    let mut outputs = Vec::new();
    for decl in stage.outputs() {
        match collect_files(paths, &decl)? {
            Some(files) => outputs.extend(files),
            None => return Ok(Some(format!("output {} missing", decl.display()))),
        }
    }
    if outputs != prev.outputs {
        return Ok(Some("outputs changed since the last run".into()));
    }
    Ok(None)
}

/// Lower-case name of a status, as written in the manifest.
pub fn status_name(s: StageStatus) -> &'static str {
    match s {
        StageStatus::Running => "interrupted",
        StageStatus::Complete => "complete",
        StageStatus::Partial => "partial",
        StageStatus::Failed => "failed",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::item::{for_each_item, Item, ItemOutput};
    use crate::pipeline::stage::StageReport;
    use std::collections::BTreeSet;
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
                crate::atomic::write_atomic(&ctx.path(&rel), it.id.as_bytes())?;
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
}

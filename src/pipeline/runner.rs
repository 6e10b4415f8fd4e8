//! Runs a plan in order with per-stage caching by content hash: a stage is skipped when its
//! recorded key (code identity, kind, parameters, seed, input hashes) matches and its outputs
//! exist with the recorded hashes. `--force` re-runs, `--dry-run` only says what would run,
//! `--only` selects one stage, `--shard K/N` restricts per-item work to one shard.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use crate::infer::DeviceSpec;
use crate::pipeline::error::error_chain;
use crate::pipeline::hash::{collect_files, derive_seed, hash_json, FileRecord};
use crate::pipeline::item::Shard;
use crate::pipeline::manifest::{Manifest, StageRecord, StageStatus, CODE_ID, TOOL_VERSION};
use crate::pipeline::paths::PathBase;
use crate::pipeline::plan::{overlaps, Plan};
use crate::pipeline::stage::{Stage, StageContext, StageReport, StageSummary};
use crate::pipeline::PipelineError;

/// How to run a plan.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The run folder (created if needed).
    pub run_dir: PathBuf,
    /// Re-run the selected stages and redo all their items even when up to date.
    pub force: bool,
    /// Report what would run; write nothing.
    pub dry_run: bool,
    /// Run only the stage with this name (its inputs must already exist).
    pub only: Option<String>,
    /// Run the stages up to and including the one with this name (`train --pipeline`).
    pub until: Option<String>,
    /// Do not run these stages (their outputs, when later stages read them, must already exist
    /// or the later stages' inputs must point elsewhere, e.g. with `--set`).
    pub skip: Vec<String>,
    /// Run no stage after one that finished with failed items (they are then `Blocked`).
    pub halt_on_failed_items: bool,
    /// Per-item shard.
    pub shard: Option<Shard>,
    /// Progress bars on stderr for per-item stages.
    pub progress: bool,
    /// The device of the stages that build tensors.
    pub device: DeviceSpec,
    /// Set on Ctrl-C: the stage in progress stops cleanly and the run ends after it.
    pub stop: &'static AtomicBool,
}

impl Default for RunOptions {
    /// Every stage, on the CPU, stopped by Ctrl-C ([`crate::interrupt::stop_flag`]).
    fn default() -> Self {
        Self {
            run_dir: PathBuf::new(),
            force: false,
            dry_run: false,
            only: None,
            until: None,
            skip: Vec::new(),
            halt_on_failed_items: false,
            shard: None,
            progress: false,
            device: DeviceSpec::Cpu,
            stop: crate::interrupt::stop_flag(),
        }
    }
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
        /// What the stage reported.
        summary: StageSummary,
    },
    /// Up to date: not run.
    Cached,
    /// Dry run: it would run, and why.
    WouldRun(String),
    /// Dry run: up to date.
    UpToDate,
    /// Not selected by `--only` (or after the stage of `until`).
    NotSelected,
    /// Left out by `--skip`.
    Skipped,
    /// Not run: an earlier stage only processed one shard, or had failed items with
    /// `halt_on_failed_items`.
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
/// manifest); failed items do not, unless `opts.halt_on_failed_items`.
pub fn run(plan: &Plan, opts: &RunOptions) -> Result<RunSummary, PipelineError> {
    for name in opts.only.iter().chain(&opts.until).chain(&opts.skip) {
        plan.stage(name)?;
    }
    // One writer per run folder (shards of one run side by side): held until the run returns.
    let _lock = if opts.dry_run { None } else { Some(open_run_folder(opts)?) };
    let last = opts.until.as_ref().and_then(|u| plan.stages.iter().position(|s| s.name() == u));
    let mut state = RunState::new(plan, opts);
    let mut outcomes = Vec::with_capacity(plan.stages.len());
    for (i, stage) in plan.stages.iter().enumerate() {
        let name = stage.name().to_string();
        let action = match state.not_run(&name, last.is_some_and(|l| i > l)) {
            Some(action) => action,
            None => {
                let _span = tracing::info_span!("stage", name = %name).entered();
                state.stage(i, stage.as_ref())?
            }
        };
        let ran = matches!(action, StageAction::Ran { .. });
        outcomes.push(StageOutcome { name: name.clone(), kind: stage.kind().to_string(), action });
        // Ctrl-C during a stage that stops cleanly by itself (training writes a checkpoint and
        // returns): the run ends here rather than feeding later stages a half-trained model.
        if ran && opts.stop.load(Ordering::SeqCst) {
            return Err(PipelineError::Interrupted { stage: name });
        }
    }
    Ok(RunSummary { stages: outcomes, manifest: state.manifest_path })
}

/// Creates the run folder, checks that it is writable, takes its lock and (for a whole run)
/// sweeps what a killed run's atomic writes left.
fn open_run_folder(opts: &RunOptions) -> Result<crate::pipeline::lock::RunLock, PipelineError> {
    let run_dir = &opts.run_dir;
    std::fs::create_dir_all(run_dir).map_err(|e| PipelineError::io(run_dir, e))?;
    // A read-only folder fails here, not after the first stage's work.
    tempfile::tempfile_in(run_dir).map_err(|source| PipelineError::NotWritable { run_dir: run_dir.clone(), source })?;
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
    Ok(lock)
}

/// Runs one stage outside a pipeline (the `preprocess` command), with `run_dir` as its run
/// folder and the only folder its paths resolve in: its item ledger lets an interrupted run
/// resume. Its item keys hold the tool version, not the build, so a folder of artifacts stays
/// up to date across builds of one version.
pub fn run_alone(
    stage: &dyn Stage,
    run_dir: &Path,
    seed: u64,
    opts: &RunOptions,
) -> Result<StageReport, PipelineError> {
    let params_key = hash_json(&serde_json::json!({
        "tool_version": TOOL_VERSION, "kind": stage.kind(), "params": stage.params(), "seed": seed,
    }));
    let ctx = StageContext {
        run_dir: run_dir.to_path_buf(),
        paths: PathBase::run_folder_only(run_dir),
        stage: stage.name().to_string(),
        seed,
        shard: None,
        force: opts.force,
        params_key,
        progress: opts.progress,
        device: opts.device,
        stop: opts.stop,
    };
    stage.run(&ctx)
}

/// The records of a run in progress.
struct RunState<'a> {
    plan: &'a Plan,
    opts: &'a RunOptions,
    paths: PathBase,
    manifest: Manifest,
    manifest_path: PathBuf,
    /// Per stage of the plan: its record (stages not reached or not selected keep their
    /// previous ones).
    records: Vec<Option<StageRecord>>,
    /// Dry run: the outputs of stages that would run, and the stage.
    will_change: Vec<(String, PathBuf)>,
    /// The stage that only processed one shard: later stages wait.
    blocked_by: Option<String>,
    /// The stage that finished with failed items, with `halt_on_failed_items`.
    halted_by: Option<String>,
}

impl<'a> RunState<'a> {
    fn new(plan: &'a Plan, opts: &'a RunOptions) -> Self {
        let run_dir = &opts.run_dir;
        let previous = Manifest::load(&run_dir.join(Manifest::file_name(None)));
        let manifest = Manifest {
            tool_version: TOOL_VERSION.into(),
            pipeline: plan.name.clone(),
            seed: plan.seed,
            shard: opts.shard,
            stages: Vec::new(),
        };
        let records = plan.stages.iter().map(|s| previous.as_ref().and_then(|m| m.stage(s.name())).cloned()).collect();
        Self {
            plan,
            opts,
            paths: plan.path_base(run_dir),
            manifest,
            manifest_path: run_dir.join(Manifest::file_name(opts.shard)),
            records,
            will_change: Vec::new(),
            blocked_by: None,
            halted_by: None,
        }
    }

    /// Why stage `name` is not run at all (not selected, skipped, blocked), if it is not.
    fn not_run(&self, name: &str, after_until: bool) -> Option<StageAction> {
        let o = self.opts;
        if o.skip.iter().any(|s| s == name) {
            Some(StageAction::Skipped)
        } else if o.only.as_ref().is_some_and(|only| only != name) || after_until {
            Some(StageAction::NotSelected)
        } else if let Some(b) = &self.blocked_by {
            Some(StageAction::Blocked(format!("stage `{b}` ran one shard only")))
        } else {
            self.halted_by.as_ref().map(|b| StageAction::Blocked(format!("stage `{b}` has failed items")))
        }
    }

    /// Runs stage `i` if it is not up to date (or says whether it would, in a dry run).
    fn stage(&mut self, i: usize, stage: &dyn Stage) -> Result<StageAction, PipelineError> {
        let name = stage.name().to_string();
        let seed = derive_seed(self.plan.seed, &name);
        let params = stage.params();
        let params_key = hash_json(&serde_json::json!({
            "code": CODE_ID, "kind": stage.kind(), "params": params, "seed": seed,
        }));
        let (inputs, missing) = self.collect_inputs(stage)?;
        let upstream_change = stage
            .inputs()
            .iter()
            .find_map(|inp| self.will_change.iter().find(|(_, out)| overlaps(out, inp)).map(|(s, _)| s.clone()));
        if let Some(path) = missing {
            if self.opts.dry_run && upstream_change.is_some() {
                self.will_change.extend(stage.outputs().into_iter().map(|o| (name.clone(), o)));
                return Ok(StageAction::WouldRun(format!("input {} not produced yet", path.display())));
            }
            return Err(PipelineError::MissingInput { stage: name, path });
        }
        let key = hash_json(&serde_json::json!({
            "stage": params_key,
            "inputs": inputs.iter().map(|f| [&f.path, &f.blake3]).collect::<Vec<_>>(),
        }));
        let reason = if self.opts.force {
            Some("forced".to_string())
        } else if stage.always_run() {
            Some("runs every time".to_string())
        } else {
            stale_reason(self.records[i].as_ref(), &key, &params, seed, &inputs, &self.paths, stage)?
        };
        let ctx = StageContext {
            run_dir: self.opts.run_dir.clone(),
            paths: self.paths.clone(),
            stage: name.clone(),
            seed,
            shard: self.opts.shard,
            force: self.opts.force,
            params_key,
            progress: self.opts.progress,
            device: self.opts.device,
            stop: self.opts.stop,
        };
        if self.opts.dry_run {
            return Ok(self.dry_run_action(stage, &ctx, reason, upstream_change));
        }
        let Some(reason) = reason else {
            tracing::info!("up to date");
            if let Some(r) = self.records[i].as_mut() {
                r.cached = true;
            }
            self.save_for(&name, "recording it as up to date")?;
            return Ok(StageAction::Cached);
        };
        tracing::info!("running ({reason})");
        let record = StageRecord {
            name,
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
        self.execute(i, stage, &ctx, record, reason)
    }

    /// The files of the stage's declared inputs, and the first input that does not exist.
    fn collect_inputs(&self, stage: &dyn Stage) -> Result<(Vec<FileRecord>, Option<PathBuf>), PipelineError> {
        let mut inputs = Vec::new();
        let mut missing = None;
        for decl in stage.inputs() {
            match collect_files(&self.paths, &decl)? {
                Some(files) => inputs.extend(files),
                None => missing = missing.or(Some(decl)),
            }
        }
        Ok((inputs, missing))
    }

    /// Dry run: whether the stage would run, and why; its outputs then count as changing.
    fn dry_run_action(
        &mut self,
        stage: &dyn Stage,
        ctx: &StageContext,
        reason: Option<String>,
        upstream_change: Option<String>,
    ) -> StageAction {
        let reason = match (reason, upstream_change) {
            (Some(r), _) => r,
            (None, Some(up)) => format!("stage `{up}` will run and may change its inputs"),
            (None, None) => return StageAction::UpToDate,
        };
        self.will_change.extend(stage.outputs().into_iter().map(|o| (ctx.stage.clone(), o)));
        match stage.dry_run_note(ctx) {
            Some(note) => StageAction::WouldRun(format!("{reason}; {note}")),
            None => StageAction::WouldRun(reason),
        }
    }

    /// Runs the stage and records its start, its end or its failure in the manifest.
    fn execute(
        &mut self,
        i: usize,
        stage: &dyn Stage,
        ctx: &StageContext,
        mut record: StageRecord,
        reason: String,
    ) -> Result<StageAction, PipelineError> {
        let name = ctx.stage.clone();
        self.records[i] = Some(record.clone());
        self.save_for(&name, "recording its start")?;
        let t0 = Instant::now();
        let result = stage.run(ctx).and_then(|report| {
            let mut outputs = Vec::new();
            for decl in stage.outputs() {
                match collect_files(&self.paths, &decl)? {
                    Some(files) => outputs.extend(files),
                    None => return Err(PipelineError::MissingOutput { stage: name.clone(), path: decl }),
                }
            }
            Ok((report, outputs))
        });
        record.wall_s = t0.elapsed().as_secs_f64();
        let (report, outputs) = match result {
            Ok(done) => done,
            Err(e) => {
                let e = match e {
                    // However a stage passed it on, Ctrl-C is what stopped it.
                    _ if self.opts.stop.load(Ordering::SeqCst) => PipelineError::Interrupted { stage: name.clone() },
                    e @ (PipelineError::Stage { .. }
                    | PipelineError::MissingOutput { .. }
                    | PipelineError::Item { .. }) => e,
                    other => PipelineError::Stage { stage: name.clone(), source: Box::new(other) },
                };
                record.status = StageStatus::Failed;
                record.error = Some(error_chain(&e));
                self.records[i] = Some(record);
                // The stage's own error is the one to report, even when the disk that failed it
                // cannot take the record either (the stage then stays `running`: rerun next time).
                if let Err(se) = self.save() {
                    tracing::warn!("could not record the failure of stage `{name}`: {}", error_chain(&se));
                }
                return Err(e);
            }
        };
        let partial = report.partial_shard || !report.failures.is_empty();
        record.status = if partial { StageStatus::Partial } else { StageStatus::Complete };
        record.outputs = outputs;
        record.items = report.items;
        let failed_items = report.failures.len();
        record.failures = report.failures;
        record.summary = report.summary.to_json();
        let (status, wall_s) = (record.status, record.wall_s);
        self.records[i] = Some(record);
        // Its outputs are written; a manifest that cannot say so (a full disk) leaves the stage
        // `running`, and the next run redoes it.
        self.save_for(&name, "recording its end")?;
        if report.partial_shard {
            self.blocked_by = Some(name.clone());
        }
        if failed_items > 0 && self.opts.halt_on_failed_items {
            self.halted_by = Some(name.clone());
        }
        tracing::info!("{} in {wall_s:.2} s", status_name(status));
        Ok(StageAction::Ran { status, reason, wall_s, failed_items, summary: report.summary })
    }

    fn save(&mut self) -> Result<(), PipelineError> {
        save(&mut self.manifest, &self.records, &self.manifest_path)
    }

    fn save_for(&mut self, stage: &str, what: &str) -> Result<(), PipelineError> {
        save_for(stage, what, &mut self.manifest, &self.records, &self.manifest_path)
    }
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

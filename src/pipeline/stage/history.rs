//! `history` stage: appends one record of this run to a benchmark history file outside the run
//! folder, compares the run with the earlier records and flags regressions
//! ([`crate::report::history`]). It runs every time (a night whose stages all came from the cache
//! is still a night), and writes into its `out` folder:
//!
//! - `record.json`: this run's record;
//! - `history.jsonl`: every record of this benchmark so far, this one last (what the report's
//!   trend section draws, so the report reads only the run folder);
//! - `comparison.json`: this run against the previous (or best) record, with the regressions.
//!
//! ```toml
//! [[stage]]
//! kind = "history"
//! evaluations = ["evaluation.json"]       # evaluate stages' outputs (default)
//! file = "../benchmarks/faust.jsonl"      # beside the pipeline file, outside the run folder
//! regression = { mean_error_rel = 0.02, pair_mean_error_abs = 0.02 }
//! ```

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::eval::EvaluationResult;
use crate::pipeline::hash::{is_inside_relative, slash_path};
use crate::pipeline::manifest::{Manifest, CODE_ID, GIT_COMMIT, GIT_DIRTY, TOOL_VERSION};
use crate::pipeline::stage::{Stage, StageContext, StageReport, StageSummary};
use crate::pipeline::PipelineError;
use crate::report::history::{
    compare, evaluation_record, Comparison, DataHash, Machine, RunRecord, StageTime, Thresholds, RECORD_FORMAT,
};

/// This run's record, in the stage's `out` folder.
pub const RECORD_JSON: &str = "record.json";
/// The benchmark's records so far, in the stage's `out` folder.
pub const HISTORY_JSONL: &str = "history.jsonl";
/// The comparison, in the stage's `out` folder.
pub const COMPARISON_JSON: &str = "comparison.json";

fn default_evaluations() -> Vec<PathBuf> {
    vec![PathBuf::from(super::evaluate::DEFAULT_OUT)]
}
fn default_out() -> PathBuf {
    PathBuf::from("history")
}

/// Parameters of a `history` stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HistorySpec {
    /// Stage name (default `history`).
    #[serde(default)]
    pub name: Option<String>,
    /// Evaluation results to record (outputs of evaluate stages; default `evaluation.json`).
    #[serde(default = "default_evaluations")]
    pub evaluations: Vec<PathBuf>,
    /// The history file (JSON lines), outside the run folder: relative to the pipeline file's
    /// folder, or absolute. Records of other benchmarks in the same file are kept and ignored.
    pub file: PathBuf,
    /// When a change is a regression.
    #[serde(default)]
    pub regression: Thresholds,
    /// Output folder in the run folder (default `history`).
    #[serde(default = "default_out")]
    pub out: PathBuf,
}

impl HistorySpec {
    /// Validates the parameters into a stage.
    pub fn build(self) -> Result<HistoryStage, PipelineError> {
        let name = self.name.clone().unwrap_or_else(|| "history".into());
        let invalid = |message: String| PipelineError::InvalidStage { stage: name.clone(), message };
        if !is_inside_relative(&self.out) {
            return Err(invalid(format!("out {:?} must be a relative path inside the run folder", self.out)));
        }
        if self.evaluations.is_empty() {
            return Err(invalid("evaluations: name at least one evaluation result".into()));
        }
        let t = &self.regression;
        if ![t.mean_error_rel, t.pair_mean_error_abs, t.under_abs, t.auc_abs, t.keypoint_score_abs]
            .iter()
            .all(|v| v.is_finite() && *v >= 0.0)
        {
            return Err(invalid("regression thresholds must be finite and ≥ 0".into()));
        }
        Ok(HistoryStage { name, spec: self })
    }
}

/// A validated `history` stage.
#[derive(Debug, Clone)]
pub struct HistoryStage {
    name: String,
    spec: HistorySpec,
}

impl Stage for HistoryStage {
    fn name(&self) -> &str {
        &self.name
    }
    fn kind(&self) -> &'static str {
        "history"
    }
    fn params(&self) -> serde_json::Value {
        serde_json::to_value(&self.spec).unwrap_or_default()
    }
    fn inputs(&self) -> Vec<PathBuf> {
        self.spec.evaluations.clone()
    }
    fn outputs(&self) -> Vec<PathBuf> {
        vec![self.spec.out.clone()]
    }
    fn always_run(&self) -> bool {
        true
    }

    fn run(&self, ctx: &StageContext) -> Result<StageReport, PipelineError> {
        let fail = |e: String| PipelineError::stage(&self.name, e);
        if self.spec.file.is_relative() && ctx.paths.is_run_path(&self.spec.file) {
            return Err(fail(format!(
                "file {:?} is inside a stage output: the history must live outside the run folder",
                self.spec.file
            )));
        }
        let manifest_path = ctx.run_dir.join(Manifest::file_name(None));
        let manifest = Manifest::load(&manifest_path)
            .ok_or_else(|| fail(format!("{}: no readable manifest", manifest_path.display())))?;
        let mut evaluations = Vec::new();
        for e in &self.spec.evaluations {
            let result = EvaluationResult::read_json(&ctx.path(e)).map_err(|err| fail(err.to_string()))?;
            evaluations.push(evaluation_record(&result, &slash_path(e)));
        }
        let record = RunRecord {
            format: RECORD_FORMAT.into(),
            benchmark: manifest.pipeline.clone(),
            run_id: run_id(&ctx.run_dir),
            date: humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string(),
            tool_version: TOOL_VERSION.into(),
            git_commit: GIT_COMMIT.into(),
            git_dirty: GIT_DIRTY.into(),
            code: CODE_ID.into(),
            config_hash: config_hash(&manifest, &self.name),
            inputs: data_hashes(&manifest, ctx),
            machine: machine(),
            stages: manifest
                .stages
                .iter()
                .filter(|s| s.name != self.name)
                .map(|s| StageTime { name: s.name.clone(), kind: s.kind.clone(), wall_s: s.wall_s, cached: s.cached })
                .collect(),
            evaluations,
        };

        let file = ctx.path(&self.spec.file);
        let (comparison, records) = append_locked(&file, &record, &self.spec.regression)
            .map_err(|e| fail(format!("{}: {e}", file.display())))?;

        let out = ctx.path(&self.spec.out);
        std::fs::create_dir_all(&out).map_err(|e| PipelineError::io(&out, e))?;
        let write = |name: &str, bytes: Vec<u8>| {
            let p = out.join(name);
            crate::atomic::write_atomic(&p, &bytes).map_err(|e| PipelineError::io(&p, e))
        };
        write(RECORD_JSON, to_json(&record)?)?;
        write(COMPARISON_JSON, to_json(&comparison)?)?;
        let mut lines = Vec::new();
        for r in &records {
            lines.extend(serde_json::to_vec(r).map_err(|e| fail(e.to_string()))?);
            lines.push(b'\n');
        }
        write(HISTORY_JSONL, lines)?;

        let regressions = comparison.regression_lines();
        for l in &regressions {
            tracing::warn!("regression: {l}");
        }
        Ok(StageReport {
            summary: StageSummary::History(HistorySummary {
                records: records.len(),
                baseline: comparison.baseline.as_ref().map(|b| b.date.clone()),
                regressed: comparison.regressed,
                regressions,
            }),
            ..Default::default()
        })
    }
}

/// What a `history` stage reports (`run --fail-on-regression` reads `regressed`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HistorySummary {
    /// Records in the history file, this one included.
    pub records: usize,
    /// Date of the record compared with, if any.
    pub baseline: Option<String>,
    /// True when some metric regressed against it.
    pub regressed: bool,
    /// One line per regressed metric.
    pub regressions: Vec<String>,
}

fn to_json<T: Serialize>(v: &T) -> Result<Vec<u8>, PipelineError> {
    let mut b = serde_json::to_vec_pretty(v).map_err(|e| PipelineError::stage("history", e.to_string()))?;
    b.push(b'\n');
    Ok(b)
}

/// Reads the benchmark's earlier records, compares, and appends `record`, all under an
/// exclusive lock of the history file (two benchmarks sharing one file never interleave). The
/// line is written with one `write` and synced; a torn last line from a crash is skipped with a
/// warning when read back, never silently merged.
fn append_locked(file: &Path, record: &RunRecord, t: &Thresholds) -> Result<(Comparison, Vec<RunRecord>), String> {
    if let Some(dir) = file.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| format!("creating {}: {e}", dir.display()))?;
    }
    let mut f =
        std::fs::OpenOptions::new().create(true).read(true).append(true).open(file).map_err(|e| e.to_string())?;
    f.lock().map_err(|e| format!("locking: {e}"))?;
    let earlier = read_tolerant(file)?;
    let earlier: Vec<RunRecord> = earlier.into_iter().filter(|r| r.benchmark == record.benchmark).collect();
    let comparison = compare(record, &earlier, t);
    let mut line = serde_json::to_vec(record).map_err(|e| e.to_string())?;
    line.push(b'\n');
    // A torn line (a crash mid-write) must not swallow this record: start it on a line of its own.
    let len = f.metadata().map_err(|e| e.to_string())?.len();
    if len > 0 && !ends_with_newline(file) {
        line.insert(0, b'\n');
    }
    f.write_all(&line).map_err(|e| format!("appending: {e}"))?;
    f.sync_all().map_err(|e| format!("syncing: {e}"))?;
    let mut records = earlier;
    records.push(record.clone());
    Ok((comparison, records))
}

fn ends_with_newline(file: &Path) -> bool {
    use std::io::{Read, Seek, SeekFrom};
    let Ok(mut f) = std::fs::File::open(file) else { return true };
    let mut b = [0u8; 1];
    f.seek(SeekFrom::End(-1)).is_ok() && f.read_exact(&mut b).is_ok() && b[0] == b'\n'
}

/// The records of a history file with unreadable lines skipped (each named in a warning).
fn read_tolerant(file: &Path) -> Result<Vec<RunRecord>, String> {
    let text = std::fs::read_to_string(file).map_err(|e| e.to_string())?;
    let mut v = Vec::new();
    for (i, l) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        match serde_json::from_str(l) {
            Ok(r) => v.push(r),
            Err(e) => tracing::warn!("{}:{}: skipping an unreadable history line: {e}", file.display(), i + 1),
        }
    }
    Ok(v)
}

/// Unique per run: the time, the process and the run folder.
fn run_id(run_dir: &Path) -> String {
    let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
    let mut h = blake3::Hasher::new();
    h.update(&now.as_nanos().to_le_bytes());
    h.update(&std::process::id().to_le_bytes());
    h.update(run_dir.as_os_str().as_encoded_bytes());
    h.finalize().to_hex()[..16].to_string()
}

/// blake3 over every other stage's name, kind, parameters and seed, in pipeline order.
fn config_hash(m: &Manifest, own: &str) -> String {
    let stages: Vec<_> = m
        .stages
        .iter()
        .filter(|s| s.name != own)
        .map(|s| serde_json::json!([s.name, s.kind, s.params, s.seed]))
        .collect();
    crate::pipeline::hash::hash_json(&serde_json::json!({ "seed": m.seed, "stages": stages }))
}

/// The files the stages read from outside the run folder, grouped by folder.
fn data_hashes(m: &Manifest, ctx: &StageContext) -> BTreeMap<String, DataHash> {
    let mut by_dir: BTreeMap<String, BTreeMap<String, String>> = BTreeMap::new();
    for f in m.stages.iter().flat_map(|s| s.inputs.iter()) {
        let p = Path::new(&f.path);
        if p.is_relative() && ctx.paths.is_run_path(p) {
            continue;
        }
        let dir = p.parent().map(slash_path).unwrap_or_default();
        by_dir.entry(dir).or_default().insert(f.path.clone(), f.blake3.clone());
    }
    by_dir
        .into_iter()
        .map(|(dir, files)| {
            let mut h = blake3::Hasher::new();
            for (p, b) in &files {
                h.update(p.as_bytes());
                h.update(b"\0");
                h.update(b.as_bytes());
                h.update(b"\n");
            }
            (dir, DataHash { files: files.len(), blake3: h.finalize().to_hex().to_string() })
        })
        .collect()
}

/// This machine: CPU model (from /proc/cpuinfo on Linux), CPUs, worker threads, OS.
pub fn machine() -> Machine {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into());
    Machine {
        cpu,
        logical_cpus: std::thread::available_parallelism().map_or(0, |n| n.get()),
        threads: rayon::current_num_threads(),
        os: format!("{} {}", std::env::consts::OS, std::env::consts::ARCH),
    }
}

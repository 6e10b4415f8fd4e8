//! The training log: a CSV file with one row per Adam step (`kind = train`: mean loss terms over
//! the step's pairs) and one per validation (`kind = val`). Rows are appended and flushed as they
//! come (a log is read while it grows); on resume the rows after the checkpoint are dropped first
//! (one atomic rewrite), so the log of a resumed run equals that of an uninterrupted one byte for
//! byte. Times are not in it (they differ between identical runs) but in a hidden sidecar,
//! `.train_log.timing.csv` ([`timing_path`]: kind, step, epoch, wall_s, cpu_s per row), which
//! [`TrainLog::read`] joins back and the pipeline does not hash.

use std::fs::{File, OpenOptions};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::error::{Result, TrainError};

/// What a row of the log records; written as `train` or `val`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LogKind {
    /// The mean loss terms of one Adam step.
    Train,
    /// One validation.
    Val,
}

impl LogKind {
    /// The name written in the log.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Train => "train",
            Self::Val => "val",
        }
    }
}

impl std::fmt::Display for LogKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// `row.kind == "val"`, as readers of the log write it.
impl PartialEq<&str> for LogKind {
    fn eq(&self, other: &&str) -> bool {
        self.as_str() == *other
    }
}

/// One line of the log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LogRow {
    /// What the row records.
    pub kind: LogKind,
    /// Adam steps taken (after this step for `train`).
    pub step: u64,
    /// Epoch (0-based).
    pub epoch: u64,
    /// Training pairs processed so far.
    pub pairs: u64,
    /// Intermediate time steps in force.
    pub num_timesteps: usize,
    /// λ_geo in force.
    pub lambda_geo: f64,
    /// Mean ℓ − ℓ_align − ℓ_geo over the step's pairs (the official "arap" column).
    pub arap: Option<f64>,
    /// Mean ℓ_align ("reg").
    pub reg: Option<f64>,
    /// Mean ℓ_geo.
    pub geo: Option<f64>,
    /// Mean total loss.
    pub total: Option<f64>,
    /// Mean total loss over the validation pairs (`val` rows).
    pub val_loss: Option<f64>,
    /// Mean normalised geodesic error of the hard correspondences on the fixed test-error pairs
    /// (`val` rows, when the validation set has ground truth; see `val_error.rs`).
    #[serde(default)]
    pub val_error: Option<f64>,
    /// Fraction of those points with error ≤ 0.05.
    #[serde(default)]
    pub val_error_005: Option<f64>,
    /// Training wall time so far, seconds (all sessions): written to the timing sidecar, read
    /// from it (or from the log itself, for logs written before the sidecar existed).
    #[serde(default, skip_serializing)]
    pub wall_s: f64,
    /// Process CPU time of training so far, seconds (all sessions); kept as `wall_s` is.
    #[serde(default, skip_serializing)]
    pub cpu_s: f64,
}

/// One line of the timing sidecar.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct TimingRow {
    kind: LogKind,
    step: u64,
    epoch: u64,
    wall_s: f64,
    cpu_s: f64,
}

impl TimingRow {
    fn of(row: &LogRow) -> Self {
        Self { kind: row.kind, step: row.step, epoch: row.epoch, wall_s: row.wall_s, cpu_s: row.cpu_s }
    }
}

/// The timing sidecar of a log: `.<log file name minus .csv>.timing.csv` beside it.
pub fn timing_path(log: &Path) -> PathBuf {
    let stem = log.file_stem().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    log.with_file_name(format!(".{stem}.timing.csv"))
}

/// An open training log.
#[derive(Debug)]
pub struct TrainLog {
    path: PathBuf,
    writer: csv::Writer<File>,
    timing_path: PathBuf,
    timing: csv::Writer<File>,
}

fn log_err(path: &Path, e: impl std::fmt::Display) -> TrainError {
    TrainError::Log { path: path.to_path_buf(), message: e.to_string() }
}

impl TrainLog {
    /// Opens `path`: a fresh log when `resume` is `None` (an old file is replaced), otherwise,
    /// for a checkpoint at `(step, epoch)`, the rows written before it are kept (training rows with
    /// a step ≤ `step`, validation rows of epochs before `epoch`) and new rows appended.
    pub fn open(path: &Path, resume: Option<(u64, u64)>) -> Result<Self> {
        let keep_row = |kind: LogKind, step: u64, epoch: u64| match resume {
            Some((s, e)) => match kind {
                LogKind::Val => epoch < e,
                LogKind::Train => step <= s,
            },
            None => false,
        };
        let keep: Vec<LogRow> = match resume {
            Some(_) if path.exists() => {
                let mut r = csv::Reader::from_path(path).map_err(|e| log_err(path, e))?;
                let mut rows = Vec::new();
                for row in r.deserialize::<LogRow>() {
                    match row {
                        Ok(row) if keep_row(row.kind, row.step, row.epoch) => rows.push(row),
                        Ok(_) => {}
                        // A row cut short by a kill or a full disk: the rows before it are the
                        // log, and the resumed run writes the rest again.
                        Err(e) => {
                            tracing::warn!("{}: dropping the rows from a damaged one on: {e}", path.display());
                            break;
                        }
                    }
                }
                rows
            }
            _ => Vec::new(),
        };
        // The sidecar's kept rows; an unreadable sidecar only loses times.
        let tpath = timing_path(path);
        let keep_timing: Vec<TimingRow> = match resume {
            Some(_) if tpath.exists() => read_timing_rows(&tpath)
                .unwrap_or_default()
                .into_iter()
                .filter(|t| keep_row(t.kind, t.step, t.epoch))
                .collect(),
            _ => Vec::new(),
        };
        let writer = rewrite_then_append(path, write_header, &keep)?;
        let timing = rewrite_then_append(&tpath, write_timing_header, &keep_timing)?;
        Ok(Self { path: path.to_path_buf(), writer, timing_path: tpath, timing })
    }

    /// Appends a row and flushes it.
    pub fn write(&mut self, row: &LogRow) -> Result<()> {
        self.writer.serialize(row).map_err(|e| log_err(&self.path, e))?;
        self.writer.flush().map_err(|e| TrainError::io(&self.path, e))?;
        self.timing.serialize(TimingRow::of(row)).map_err(|e| log_err(&self.timing_path, e))?;
        self.timing.flush().map_err(|e| TrainError::io(&self.timing_path, e))
    }

    /// Reads every row of a log file, with the times of its sidecar where it has them.
    pub fn read(path: &Path) -> Result<Vec<LogRow>> {
        let mut r = csv::Reader::from_path(path).map_err(|e| log_err(path, e))?;
        let mut rows: Vec<LogRow> =
            r.deserialize::<LogRow>().map(|row| row.map_err(|e| log_err(path, e))).collect::<Result<_>>()?;
        let tpath = timing_path(path);
        if let Ok(times) = read_timing_rows(&tpath) {
            let by_key: std::collections::HashMap<(LogKind, u64, u64), (f64, f64)> =
                times.into_iter().map(|t| ((t.kind, t.step, t.epoch), (t.wall_s, t.cpu_s))).collect();
            for row in &mut rows {
                if let Some(&(w, c)) = by_key.get(&(row.kind, row.step, row.epoch)) {
                    (row.wall_s, row.cpu_s) = (w, c);
                }
            }
        }
        Ok(rows)
    }
}

/// Rewrites `path` as the header and `rows` (one atomic write), then opens it for appending.
fn rewrite_then_append<R: Serialize>(
    path: &Path,
    header: fn(&mut csv::Writer<Vec<u8>>) -> csv::Result<()>,
    rows: &[R],
) -> Result<csv::Writer<File>> {
    let mut buf = csv::WriterBuilder::new().has_headers(false).from_writer(Vec::new());
    header(&mut buf).map_err(|e| log_err(path, e))?;
    for row in rows {
        buf.serialize(row).map_err(|e| log_err(path, e))?;
    }
    let bytes = buf.into_inner().map_err(|e| log_err(path, e))?;
    crate::atomic::write_atomic(path, &bytes).map_err(|e| TrainError::io(path, e))?;
    let file = OpenOptions::new().append(true).open(path).map_err(|e| TrainError::io(path, e))?;
    Ok(csv::WriterBuilder::new().has_headers(false).from_writer(file))
}

/// The rows of a timing sidecar (a torn last line, from a kill, is dropped).
fn read_timing_rows(path: &Path) -> Result<Vec<TimingRow>> {
    let mut r = csv::Reader::from_path(path).map_err(|e| log_err(path, e))?;
    Ok(r.deserialize::<TimingRow>().map_while(|row| row.ok()).collect())
}

fn write_timing_header<W: std::io::Write>(w: &mut csv::Writer<W>) -> csv::Result<()> {
    w.write_record(["kind", "step", "epoch", "wall_s", "cpu_s"])
}

fn write_header<W: std::io::Write>(w: &mut csv::Writer<W>) -> csv::Result<()> {
    w.write_record([
        "kind",
        "step",
        "epoch",
        "pairs",
        "num_timesteps",
        "lambda_geo",
        "arap",
        "reg",
        "geo",
        "total",
        "val_loss",
        "val_error",
        "val_error_005",
    ])
}

//! The training log: a CSV file with one row per Adam step (`kind = train`: mean loss terms over
//! the step's pairs) and one per validation (`kind = val`). Rows are appended and flushed as they
//! come (a log is read while it grows); on resume the rows after the checkpoint are dropped first
//! (one atomic rewrite), so the log of a resumed run equals that of an uninterrupted one apart
//! from wall times.

use std::fs::{File, OpenOptions};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::error::{Result, TrainError};

/// One line of the log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LogRow {
    /// `train` or `val`.
    pub kind: String,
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
    /// Training wall time so far, seconds (all sessions).
    pub wall_s: f64,
    /// Process CPU time of training so far, seconds (all sessions).
    #[serde(default)]
    pub cpu_s: f64,
}

/// An open training log.
#[derive(Debug)]
pub struct TrainLog {
    path: PathBuf,
    writer: csv::Writer<File>,
}

fn log_err(path: &Path, e: impl std::fmt::Display) -> TrainError {
    TrainError::Log { path: path.to_path_buf(), message: e.to_string() }
}

impl TrainLog {
    /// Opens `path`: a fresh log when `resume` is `None` (an old file is replaced), otherwise,
    /// for a checkpoint at `(step, epoch)`, the rows written before it are kept (training rows with
    /// a step ≤ `step`, validation rows of epochs before `epoch`) and new rows appended.
    pub fn open(path: &Path, resume: Option<(u64, u64)>) -> Result<Self> {
        let keep: Vec<LogRow> = match resume {
            Some((s, e)) if path.exists() => {
                let mut r = csv::Reader::from_path(path).map_err(|e| log_err(path, e))?;
                let mut rows = Vec::new();
                for row in r.deserialize::<LogRow>() {
                    let row = row.map_err(|e| log_err(path, e))?;
                    if (row.kind == "val" && row.epoch < e) || (row.kind != "val" && row.step <= s) {
                        rows.push(row);
                    }
                }
                rows
            }
            _ => Vec::new(),
        };
        // Rewrite (header + kept rows) atomically, then append.
        let mut buf = csv::WriterBuilder::new().has_headers(false).from_writer(Vec::new());
        write_header(&mut buf).map_err(|e| log_err(path, e))?;
        for row in &keep {
            buf.serialize(row).map_err(|e| log_err(path, e))?;
        }
        let bytes = buf.into_inner().map_err(|e| log_err(path, e))?;
        crate::atomic::write_atomic(path, &bytes).map_err(|e| TrainError::io(path, e))?;
        let file = OpenOptions::new().append(true).open(path).map_err(|e| TrainError::io(path, e))?;
        let writer = csv::WriterBuilder::new().has_headers(false).from_writer(file);
        Ok(Self { path: path.to_path_buf(), writer })
    }

    /// Appends a row and flushes it.
    pub fn write(&mut self, row: &LogRow) -> Result<()> {
        self.writer.serialize(row).map_err(|e| log_err(&self.path, e))?;
        self.writer.flush().map_err(|e| TrainError::io(&self.path, e))
    }

    /// Reads every row of a log file.
    pub fn read(path: &Path) -> Result<Vec<LogRow>> {
        let mut r = csv::Reader::from_path(path).map_err(|e| log_err(path, e))?;
        r.deserialize::<LogRow>().map(|row| row.map_err(|e| log_err(path, e))).collect()
    }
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
        "wall_s",
        "cpu_s",
    ])
}

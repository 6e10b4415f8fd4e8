//! Scan reports: CSV or JSON files (written atomically) and a plain-text table for terminals.

use std::io::Write;
use std::path::Path;

use serde::Serialize;

use super::{ScanError, ScanReport, ScanRow};

/// File format of a scan report, chosen by extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReportFormat {
    /// One header line, one line per file; empty cells where a value does not apply.
    Csv,
    /// `{root, n_files, n_ok, n_failed, files: [row, …]}` with the same row fields as the CSV.
    Json,
}

impl ReportFormat {
    /// Format from the extension of `path` (`.csv`, `.json`, case-insensitive).
    pub fn from_path(path: &Path) -> Option<Self> {
        match path.extension()?.to_str()?.to_ascii_lowercase().as_str() {
            "csv" => Some(Self::Csv),
            "json" => Some(Self::Json),
            _ => None,
        }
    }
}

/// One flat report row (CSV cannot nest).
#[derive(Debug, Serialize)]
struct FlatRow<'a> {
    path: &'a str,
    format: &'a str,
    status: &'a str,
    vertices: Option<usize>,
    faces: Option<usize>,
    components: Option<usize>,
    boundary_edges: Option<usize>,
    non_manifold_edges: Option<usize>,
    unreferenced_vertices: Option<usize>,
    degenerate_faces: Option<usize>,
    total_area: Option<f64>,
    bbox_min_x: Option<f64>,
    bbox_min_y: Option<f64>,
    bbox_min_z: Option<f64>,
    bbox_max_x: Option<f64>,
    bbox_max_y: Option<f64>,
    bbox_max_z: Option<f64>,
    genus: Option<i64>,
}

fn flat(r: &ScanRow) -> FlatRow<'_> {
    let s = r.result.as_ref().ok();
    let lo = s.and_then(|s| s.bbox_min);
    let hi = s.and_then(|s| s.bbox_max);
    FlatRow {
        path: &r.path,
        format: &r.format,
        status: match &r.result {
            Ok(_) => "ok",
            Err(e) => e,
        },
        vertices: s.map(|s| s.vertices),
        faces: s.map(|s| s.faces),
        components: s.map(|s| s.components),
        boundary_edges: s.map(|s| s.boundary_edges),
        non_manifold_edges: s.map(|s| s.non_manifold_edges),
        unreferenced_vertices: s.map(|s| s.unreferenced_vertices),
        degenerate_faces: s.map(|s| s.degenerate_faces),
        total_area: s.map(|s| s.total_area),
        bbox_min_x: lo.map(|b| b[0]),
        bbox_min_y: lo.map(|b| b[1]),
        bbox_min_z: lo.map(|b| b[2]),
        bbox_max_x: hi.map(|b| b[0]),
        bbox_max_y: hi.map(|b| b[1]),
        bbox_max_z: hi.map(|b| b[2]),
        genus: s.and_then(|s| s.genus),
    }
}

#[derive(Serialize)]
struct JsonReport<'a> {
    root: String,
    n_files: usize,
    n_ok: usize,
    n_failed: usize,
    files: Vec<FlatRow<'a>>,
}

/// Writes `report` to `path` (format by extension) atomically.
pub fn write_report(path: &Path, report: &ScanReport) -> Result<(), ScanError> {
    let format = ReportFormat::from_path(path).ok_or_else(|| ScanError::ReportFormat { path: path.to_path_buf() })?;
    let werr = |source| ScanError::Write { path: path.to_path_buf(), source };
    crate::atomic::write_atomic_with(path, |w| match format {
        ReportFormat::Csv => {
            let mut c = csv::Writer::from_writer(w);
            for r in &report.rows {
                c.serialize(flat(r)).map_err(std::io::Error::other)?;
            }
            c.flush()
        }
        ReportFormat::Json => {
            let n_ok = report.n_ok();
            let j = JsonReport {
                root: crate::pipeline::hash::slash_path(&report.root),
                n_files: report.rows.len(),
                n_ok,
                n_failed: report.rows.len() - n_ok,
                files: report.rows.iter().map(flat).collect(),
            };
            serde_json::to_writer_pretty(&mut *w, &j).map_err(std::io::Error::other)?;
            w.write_all(b"\n")
        }
    })
    .map_err(werr)
}

/// Writes a readable, column-aligned table of `report` to `w`.
pub fn write_table(w: &mut dyn Write, report: &ScanReport) -> std::io::Result<()> {
    let header =
        ["path", "fmt", "verts", "faces", "comp", "bound", "nonman", "unref", "degen", "area", "genus", "status"];
    let opt = |x: Option<String>| x.unwrap_or_else(|| "-".into());
    let mut cells: Vec<Vec<String>> = vec![header.iter().map(|s| s.to_string()).collect()];
    for r in &report.rows {
        let s = r.result.as_ref().ok();
        let n = |f: fn(&super::MeshStats) -> usize| opt(s.map(|s| f(s).to_string()));
        cells.push(vec![
            super::shown_path(&r.path).into_owned(),
            r.format.clone(),
            n(|s| s.vertices),
            n(|s| s.faces),
            n(|s| s.components),
            n(|s| s.boundary_edges),
            n(|s| s.non_manifold_edges),
            n(|s| s.unreferenced_vertices),
            n(|s| s.degenerate_faces),
            opt(s.map(|s| format!("{:.6}", s.total_area))),
            opt(s.and_then(|s| s.genus).map(|g| g.to_string())),
            match &r.result {
                Ok(_) => "ok".into(),
                Err(e) => e.clone(),
            },
        ]);
    }
    let last = header.len() - 1;
    let mut width = vec![0usize; header.len()];
    for row in &cells {
        for (i, c) in row.iter().enumerate().take(last) {
            width[i] = width[i].max(c.chars().count());
        }
    }
    for row in &cells {
        let mut line = String::new();
        for (i, c) in row.iter().enumerate() {
            if i == last {
                line.push_str(c);
            } else if i <= 1 {
                line.push_str(&format!("{c:<w$}  ", w = width[i]));
            } else {
                line.push_str(&format!("{c:>w$}  ", w = width[i]));
            }
        }
        writeln!(w, "{}", line.trim_end())?;
    }
    Ok(())
}

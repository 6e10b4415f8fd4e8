//! Reports of an evaluation: the per-pair CSV, the summary JSON and one self-contained HTML page
//! (inline SVG: cumulative error curves, per-vertex error heat map, conformal distortion per
//! frame, a strip of interpolation frames). Renders eval outputs and nothing else.

pub mod augment;
pub mod colormap;
pub mod error;
pub mod history;
pub mod html;
pub mod mesh_svg;
pub mod plots;
pub mod tables;
pub mod training;

use std::path::{Path, PathBuf};

pub use error::ReportError;

use crate::eval::EvaluationResult;

/// File names [`write_report`] writes inside its folder.
pub const PAIRS_CSV: &str = "pairs.csv";
/// See [`PAIRS_CSV`].
pub const SUMMARY_JSON: &str = "summary.json";
/// See [`PAIRS_CSV`].
pub const REPORT_HTML: &str = "report.html";

/// What [`write_report`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReportFiles {
    /// Per-pair CSV.
    pub pairs_csv: PathBuf,
    /// Summary JSON.
    pub summary_json: PathBuf,
    /// HTML page.
    pub html: PathBuf,
}

/// Writes `pairs.csv`, `summary.json` and `report.html` into `out_dir` (created if needed), each
/// atomically.
pub fn write_report(result: &EvaluationResult, out_dir: &Path) -> Result<ReportFiles, ReportError> {
    write_report_with(Some(result), &[], out_dir)
}

/// The extra sections of a report, in page order: training runs, then augment stages.
pub fn extra_sections(
    training: &[training::TrainingRun],
    augments: &[augment::AugmentOutputs],
) -> Result<Vec<String>, ReportError> {
    let mut v = Vec::new();
    if !training.is_empty() {
        v.push(training::training_section(training)?);
    }
    for a in augments {
        v.push(augment::augment_section(a)?);
    }
    Ok(v)
}

/// As [`write_report`], with extra sections ([`extra_sections`]) after the evaluation's; with no
/// evaluation, `report.html` holds the extra sections only (no `pairs.csv`, `summary.json`).
pub fn write_report_with(
    result: Option<&EvaluationResult>,
    sections: &[String],
    out_dir: &Path,
) -> Result<ReportFiles, ReportError> {
    write_report_sections(result, &[], sections, out_dir)
}

/// As [`write_report_with`], with `lead` sections (the benchmark trend) right under the title.
pub fn write_report_sections(
    result: Option<&EvaluationResult>,
    lead: &[String],
    sections: &[String],
    out_dir: &Path,
) -> Result<ReportFiles, ReportError> {
    std::fs::create_dir_all(out_dir).map_err(|e| ReportError::io(out_dir, e))?;
    let files = ReportFiles {
        pairs_csv: out_dir.join(PAIRS_CSV),
        summary_json: out_dir.join(SUMMARY_JSON),
        html: out_dir.join(REPORT_HTML),
    };
    let write = |p: &Path, bytes: &[u8]| crate::atomic::write_atomic(p, bytes).map_err(|e| ReportError::io(p, e));
    let page = match result {
        Some(result) => {
            write(&files.pairs_csv, &tables::pairs_csv(result)?)?;
            let json = serde_json::to_vec_pretty(&tables::summary(result))
                .map_err(|e| ReportError::Result(format!("summary json: {e}")))?;
            write(&files.summary_json, &json)?;
            html::with_sections(html::report_html(result)?, sections)
        }
        None => html::sections_page("NeuroMorph report", sections),
    };
    let page = html::with_lead_sections(page, lead);
    write(&files.html, page.as_bytes())?;
    Ok(files)
}

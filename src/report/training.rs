//! The report's training section: learning curves read from `train_log.csv` files — the test
//! error (when the validation set has ground truth) against training pairs and, when the report
//! asks for times, CPU minutes, and the validation loss, one line per run — and a table of where
//! each run ended.

use std::fmt::Write;
use std::path::Path;

use crate::train::log::{LogKind, LogRow, TrainLog};

use super::error::ReportError;
use super::html::escape;
use super::plots::{line_plot_svg, Line, PlotSpec};

/// One training run, as the report reads it.
#[derive(Debug, Clone)]
pub struct TrainingRun {
    /// Label (the folder as given).
    pub label: String,
    /// The log's rows.
    pub rows: Vec<LogRow>,
}

/// Reads `<dir>/train_log.csv` of a train stage's output folder; with `timings`, joined with the
/// wall and CPU times of its sidecar (which make a report differ between identical runs),
/// otherwise with every time left at zero.
pub fn read_training(dir: &Path, label: &str, timings: bool) -> Result<TrainingRun, ReportError> {
    let path = dir.join(crate::train::LOG_FILE);
    let mut rows = TrainLog::read(&path).map_err(|e| ReportError::Result(e.to_string()))?;
    if !timings {
        for r in &mut rows {
            (r.wall_s, r.cpu_s) = (0.0, 0.0);
        }
    }
    Ok(TrainingRun { label: label.to_string(), rows })
}

/// True when some run has times (see [`read_training`]).
fn has_times(runs: &[TrainingRun]) -> bool {
    runs.iter().any(|r| r.rows.iter().any(|x| x.cpu_s > 0.0 || x.wall_s > 0.0))
}

/// Learning-curve plots of several runs: test error ×100 against training CPU minutes (runs that
/// logged CPU time) and against training pairs (all runs, machine-independent), and the
/// validation loss against training pairs. Plots without any point are left out.
pub fn learning_curves_svg(runs: &[TrainingRun]) -> Result<Vec<String>, ReportError> {
    type Pick = dyn Fn(&LogRow) -> Option<(f64, f64)>;
    let lines = |pick: &Pick| -> Vec<Line> {
        runs.iter()
            .map(|r| Line {
                label: r.label.clone(),
                points: r.rows.iter().filter(|x| x.kind == LogKind::Val).filter_map(pick).collect(),
            })
            .filter(|l| !l.points.is_empty())
            .collect()
    };
    let err_cpu: &Pick = &|x| Some((x.cpu_s / 60.0, 100.0 * x.val_error?)).filter(|_| x.cpu_s > 0.0);
    let err_pairs: &Pick = &|x| Some((x.pairs as f64, 100.0 * x.val_error?));
    let loss_pairs: &Pick = &|x| Some((x.pairs as f64, x.val_loss?));
    let mut out = Vec::new();
    for (title, x_label, y_label, pick) in [
        ("Test error against CPU time", "training CPU minutes", "mean geodesic error ×100", err_cpu),
        ("Test error against training pairs", "training pairs", "mean geodesic error ×100", err_pairs),
        ("Validation loss", "training pairs", "mean total loss", loss_pairs),
    ] {
        let lines = lines(pick);
        if lines.is_empty() {
            continue;
        }
        let pts = lines.iter().flat_map(|l| l.points.iter());
        let x1 = pts.clone().map(|p| p.0).fold(0.0f64, f64::max);
        let y1 = pts.map(|p| p.1).filter(|v| v.is_finite()).fold(0.0f64, f64::max);
        let spec = PlotSpec {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            x_range: (0.0, x1 * 1.02),
            y_range: (0.0, y1 * 1.05),
            size: (640, 380),
            markers: true,
        };
        out.push(line_plot_svg(&spec, &lines)?);
    }
    Ok(out)
}

/// The section: the curves and a table of each run's last validation (with CPU and wall minutes
/// when the runs were read with their times).
pub fn training_section(runs: &[TrainingRun]) -> Result<String, ReportError> {
    let times = has_times(runs);
    let mut h = String::from("<section><h2>Training</h2>\n");
    let time_heads = if times { "<th>CPU min</th><th>wall min</th>" } else { "" };
    let _ = writeln!(
        h,
        "<table><tr><th>run</th><th>steps</th><th>pairs</th>{time_heads}\
         <th>last validation loss</th><th>last test error ×100</th><th>≤ 0.05</th></tr>"
    );
    for r in runs {
        let last = r.rows.last();
        let last_val = r.rows.iter().rev().find(|x| x.kind == LogKind::Val);
        let f = |v: Option<f64>, d: usize| v.map_or("–".to_string(), |v| format!("{v:.d$}"));
        let time_cells = if times {
            format!("<td>{}</td><td>{}</td>", f(last.map(|x| x.cpu_s / 60.0), 1), f(last.map(|x| x.wall_s / 60.0), 1))
        } else {
            String::new()
        };
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td>{}</td><td>{}</td>{time_cells}<td>{}</td><td>{}</td><td>{}</td></tr>",
            escape(&r.label),
            last.map_or(0, |x| x.step),
            last.map_or(0, |x| x.pairs),
            f(last_val.and_then(|x| x.val_loss), 4),
            f(last_val.and_then(|x| x.val_error).map(|e| 100.0 * e), 2),
            last_val.and_then(|x| x.val_error_005).map_or("–".to_string(), |e| format!("{:.1} %", 100.0 * e)),
        );
    }
    h.push_str("</table>\n");
    for svg in learning_curves_svg(runs)? {
        h.push_str("<figure>");
        h.push_str(&svg);
        h.push_str("</figure>\n");
    }
    h.push_str(
        "<p>Test error: the hard correspondences of fixed validation pairs scored on the training \
         sub-meshes (train/val_error.rs); the full-resolution figure is the evaluation's.",
    );
    h.push_str(if times {
        " CPU time is the training process's (all threads): on an idle machine, wall time ≈ CPU \
         time / threads.</p></section>\n"
    } else {
        " Times are left out (the report stage's <code>timings = true</code> adds them, and makes \
         the report differ between identical runs).</p></section>\n"
    });
    Ok(h)
}

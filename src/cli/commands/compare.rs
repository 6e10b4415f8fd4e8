//! `neuromorph compare RUN_A RUN_B`: the evaluations of two run folders side by side — every
//! method's metrics before (A) and after (B), the regressions of B against A by the same
//! thresholds as the `history` stage, the pairs that moved most — printed, and written as an
//! HTML page with both runs' cumulative curves on one plot.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;

use crate::cli::{ExitStatus, GlobalArgs};
use crate::eval::EvaluationResult;
use crate::pipeline::Manifest;
use crate::report::history::{
    compare, comparison_html, comparison_table, evaluation_record, NamedCurve, RunRecord, Thresholds,
};

/// Arguments of `compare`.
#[derive(Debug, clap::Args)]
pub struct CompareArgs {
    /// The earlier run folder (holding `manifest.json`).
    pub run_a: PathBuf,
    /// The later run folder, compared against A.
    pub run_b: PathBuf,
    /// Where to write the HTML comparison.
    #[arg(long, value_name = "FILE", default_value = "compare.html")]
    pub html: PathBuf,
    /// Mean error up by more than this fraction is a regression.
    #[arg(long, default_value_t = Thresholds::default().mean_error_rel)]
    pub mean_error_rel: f64,
    /// A pair's mean error up by more than this (√area units) is a regression.
    #[arg(long, default_value_t = Thresholds::default().pair_mean_error_abs)]
    pub pair_mean_error_abs: f64,
    /// Exit with status 3 when B regressed against A.
    #[arg(long)]
    pub fail_on_regression: bool,
}

/// Evaluation files of a run folder: the outputs of its complete evaluate stages, as declared.
fn evaluations(run: &Path) -> anyhow::Result<Vec<(String, EvaluationResult)>> {
    let m = Manifest::load(&run.join(Manifest::file_name(None)))
        .with_context(|| format!("{}: no readable manifest.json (not a run folder?)", run.display()))?;
    let mut v = Vec::new();
    for s in m.stages.iter().filter(|s| s.kind == "evaluate" && s.status == crate::pipeline::StageStatus::Complete) {
        for f in s.outputs.iter().filter(|f| f.path.ends_with(".json")) {
            let p = run.join(&f.path);
            let r = EvaluationResult::read_json(&p).with_context(|| format!("reading {}", p.display()))?;
            v.push((f.path.clone(), r));
        }
    }
    anyhow::ensure!(!v.is_empty(), "{}: no complete evaluate stage in its manifest", run.display());
    Ok(v)
}

/// Prints the comparison on stdout and writes the HTML page.
pub fn run(args: CompareArgs, _global: &GlobalArgs) -> anyhow::Result<ExitStatus> {
    let (a, b) = (evaluations(&args.run_a)?, evaluations(&args.run_b)?);
    let record = |evs: &[(String, EvaluationResult)], id: &str| {
        RunRecord::of_evaluations("compare", id, evs.iter().map(|(f, r)| evaluation_record(r, f)).collect())
    };
    let (ra, rb) = (record(&a, "A"), record(&b, "B"));
    let t = Thresholds {
        mean_error_rel: args.mean_error_rel,
        pair_mean_error_abs: args.pair_mean_error_abs,
        ..Default::default()
    };
    let c = compare(&rb, std::slice::from_ref(&ra), &t);
    let (la, lb) = (args.run_a.display().to_string(), args.run_b.display().to_string());
    let mut out = std::io::stdout().lock();
    writeln!(out, "A = {la}\nB = {lb}")?;
    write!(out, "{}", comparison_table(&c, "A", "B"))?;

    let mut curves = Vec::new();
    for (file, _) in &b {
        let mut list = Vec::new();
        for (tag, runs) in [("A", &a), ("B", &b)] {
            if let Some((_, r)) = runs.iter().find(|(f, _)| f == file) {
                list.extend(r.methods.iter().map(|m| NamedCurve {
                    label: format!("{tag}: {}", m.label),
                    thresholds: r.thresholds.clone(),
                    curve: m.summary.curve.clone(),
                }));
            }
        }
        curves.push((file.clone(), list));
    }
    let page = comparison_html(&format!("Comparison: {la} → {lb}"), &c, "A", "B", &curves)?;
    crate::atomic::write_atomic(&args.html, page.as_bytes())
        .with_context(|| format!("writing {}", args.html.display()))?;
    tracing::info!("comparison: {}", args.html.display());
    Ok(if c.regressed && args.fail_on_regression { ExitStatus::Regressed } else { ExitStatus::Success })
}

//! `neuromorph report`: re-renders the report (CSV, summary JSON, HTML) of a saved evaluation.

use std::io::Write;
use std::path::PathBuf;

use crate::cli::{ExitStatus, GlobalArgs};
use crate::eval::EvaluationResult;

/// Arguments of `report`.
#[derive(Debug, clap::Args)]
pub struct ReportArgs {
    /// Folder holding `evaluation.json` (as written by `neuromorph evaluate`), or the file itself.
    pub dir: PathBuf,
    /// Where to write `pairs.csv`, `summary.json` and `report.html` (default: beside
    /// `evaluation.json`).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// Reads the result, writes the report, prints the written paths. Failed pairs of the
/// evaluation are listed on stderr (and in the report); rendering them is a success.
pub fn run(args: ReportArgs, global: &GlobalArgs) -> anyhow::Result<ExitStatus> {
    let (json, folder) = if args.dir.is_file() {
        let parent = args.dir.parent().map(PathBuf::from).unwrap_or_default();
        (args.dir.clone(), parent)
    } else {
        (args.dir.join(crate::pipeline::stage::evaluate::DEFAULT_OUT), args.dir.clone())
    };
    let result = EvaluationResult::read_json(&json)?;
    let out = args.out.unwrap_or(folder);
    let files = crate::report::write_report(&result, &out)?;
    let mut stdout = std::io::stdout().lock();
    super::evaluate::print_table(&mut stdout, &result)?;
    for p in [&files.pairs_csv, &files.summary_json, &files.html] {
        writeln!(stdout, "{}", p.display())?;
    }
    stdout.flush()?;
    super::evaluate::report_failures(&result, global)?;
    Ok(ExitStatus::Success)
}

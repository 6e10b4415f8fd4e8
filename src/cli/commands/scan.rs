//! `neuromorph scan`: per-file statistics of a mesh folder. A bad file is a row with its error,
//! never the end of the scan.

use std::io::Write;
use std::path::PathBuf;

use anyhow::bail;

use crate::cli::{ExitStatus, GlobalArgs};
use crate::pipeline::scan::{scan, write_report, write_table, ReportFormat, ScanOptions};

/// Arguments of `scan`.
#[derive(Debug, clap::Args)]
pub struct ScanArgs {
    /// Folder to scan recursively (links to files are read through, links to folders are not
    /// walked, a broken link is a failed row), or a single mesh file.
    pub dir: PathBuf,
    /// Glob selecting files by their path relative to DIR, e.g. `*.off` or `shapes_test/*`
    /// (repeatable: a file is scanned when any glob matches). Default: every `.off`, `.obj`
    /// and `.ply` file, extension case-insensitive.
    #[arg(long = "pattern", value_name = "GLOB")]
    pub patterns: Vec<String>,
    /// Write the report to FILE instead of printing a table: `.csv` (one row per file) or
    /// `.json`. Columns: path, format, status (`ok` or the error), vertices, faces, components,
    /// boundary/non-manifold edges, unreferenced vertices, degenerate faces, total area,
    /// bounding box, genus (closed connected meshes only).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
}

/// Scans, prints or writes the report, and summarises on stderr. Exit 1 when no file could be read.
pub fn run(args: ScanArgs, global: &GlobalArgs) -> anyhow::Result<ExitStatus> {
    if let Some(out) = &args.out {
        if ReportFormat::from_path(out).is_none() {
            bail!("--out {}: the report must end in .csv or .json", out.display());
        }
    }
    let report = scan(&args.dir, &ScanOptions { patterns: args.patterns.clone() })?;
    match &args.out {
        Some(out) => write_report(out, &report)?,
        None => {
            let mut stdout = std::io::stdout().lock();
            write_table(&mut stdout, &report)?;
            stdout.flush()?;
        }
    }
    let n_ok = report.n_ok();
    let n_failed = report.rows.len() - n_ok;
    let mut stderr = std::io::stderr().lock();
    if report.rows.is_empty() {
        writeln!(stderr, "no matching files in {}", args.dir.display())?;
        return Ok(ExitStatus::Failure);
    }
    if global.quiet == 0 {
        writeln!(
            stderr,
            "scanned {} files in {}: {n_ok} ok, {n_failed} failed",
            report.rows.len(),
            args.dir.display()
        )?;
    }
    for (path, error) in report.failures() {
        writeln!(stderr, "failed: {}: {error}", crate::pipeline::scan::shown_path(path))?;
    }
    Ok(if n_ok == 0 { ExitStatus::Failure } else { ExitStatus::Success })
}

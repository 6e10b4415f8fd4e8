//! `neuromorph run`: execute a pipeline file with per-stage caching.

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;

use crate::cli::{ExitStatus, GlobalArgs};
use crate::infer::DeviceSpec;
use crate::pipeline::overrides::Override;
use crate::pipeline::stage::StageSummary;
use crate::pipeline::{Plan, RunOptions, Shard, StageAction};

/// Arguments of `run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Pipeline file (TOML): a `[pipeline]` table (name, seed, out) and `[[stage]]` tables.
    pub pipeline: PathBuf,
    /// Run folder holding every stage output and `manifest.json` (default: the pipeline's
    /// `out`, relative to the pipeline file's folder).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Re-run the stages even when up to date, and redo their finished items.
    #[arg(long)]
    pub force: bool,
    /// Only print which stages would run and why; write nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// Run only the stage with this name; its inputs must already exist.
    #[arg(long, value_name = "STAGE")]
    pub only: Option<String>,
    /// Do only shard K of N of each per-item stage (items with index % N == K). Each shard
    /// writes `manifest.shard-K-of-N.json`; later stages wait until a run without `--shard`
    /// finds every item done.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<Shard>,
    /// Do not run this stage (repeatable); a later stage that reads its outputs needs them from
    /// an earlier run, or pointed elsewhere with --set.
    #[arg(long, value_name = "STAGE")]
    pub skip: Vec<String>,
    /// Change a key of the pipeline file for this run, as if written in the file (repeatable):
    /// `STAGE.KEY=VALUE` (the stage's name), or `pipeline.KEY=VALUE`. VALUE is a TOML value or
    /// else a string; a relative path in it is relative to the pipeline file, like the file's own.
    #[arg(long = "set", value_name = "STAGE.KEY=VALUE")]
    pub set: Vec<Override>,
    /// Exit with status 3 when a `history` stage flags a regression (the run itself completes
    /// and records the night first).
    #[arg(long)]
    pub fail_on_regression: bool,
    /// Tensor device of the stages that build tensors (train, match, augment): cpu, cuda or
    /// cuda:N (needs a build with the `cuda` feature). Not part of any cache key.
    #[arg(long, value_name = "DEVICE", default_value = "cpu")]
    pub device: DeviceSpec,
}

/// Runs the pipeline and prints one line per stage on stdout.
pub fn run(args: RunArgs, global: &GlobalArgs) -> anyhow::Result<ExitStatus> {
    let plan = Plan::load_with(&args.pipeline, &args.set)?;
    let run_dir = args.out.clone().or_else(|| plan.out.clone()).with_context(|| {
        format!("{}: no run folder: give --out DIR or set `out` in [pipeline]", args.pipeline.display())
    })?;
    let opts = RunOptions {
        run_dir,
        force: args.force,
        dry_run: args.dry_run,
        only: args.only.clone(),
        skip: args.skip.clone(),
        shard: args.shard,
        progress: global.quiet == 0 && std::io::IsTerminal::is_terminal(&std::io::stderr()),
        stop: crate::interrupt::stop_flag(),
        device: args.device,
        ..RunOptions::default()
    };
    let summary = crate::pipeline::run(&plan, &opts)?;
    print_stages(&summary)?;
    if !opts.dry_run {
        tracing::info!("manifest: {}", summary.manifest.display());
    }
    if !opts.dry_run && regressed(&summary) {
        if args.fail_on_regression {
            return Ok(ExitStatus::Regressed);
        }
        tracing::warn!("a benchmark metric regressed (see the history stage's comparison.json)");
    }
    Ok(if summary.has_failed_items() { ExitStatus::Failure } else { ExitStatus::Success })
}

/// True when a `history` stage that ran in this run flagged a regression.
fn regressed(summary: &crate::pipeline::RunSummary) -> bool {
    summary
        .stages
        .iter()
        .any(|s| matches!(&s.action, StageAction::Ran { summary: StageSummary::History(h), .. } if h.regressed))
}

/// One line per stage on stdout: name, kind, and what happened.
pub(crate) fn print_stages(summary: &crate::pipeline::RunSummary) -> std::io::Result<()> {
    let width = summary.stages.iter().map(|s| s.name.len()).max().unwrap_or(0);
    let mut stdout = std::io::stdout().lock();
    for s in &summary.stages {
        let what = match &s.action {
            StageAction::Ran { status, reason, wall_s, failed_items, .. } => {
                let status = crate::pipeline::runner::status_name(*status);
                let failed = if *failed_items > 0 { format!(", {failed_items} items failed") } else { String::new() };
                format!("ran ({reason}): {status} in {wall_s:.2} s{failed}")
            }
            StageAction::Cached => "cached".into(),
            StageAction::WouldRun(reason) => format!("would run ({reason})"),
            StageAction::UpToDate => "up to date".into(),
            StageAction::NotSelected => "not selected".into(),
            StageAction::Skipped => "skipped (--skip)".into(),
            StageAction::Blocked(why) => format!("waiting ({why})"),
        };
        writeln!(stdout, "{:<width$}  {:<10}  {what}", s.name, s.kind)?;
    }
    Ok(())
}

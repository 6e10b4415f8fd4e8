//! The command line as typed by the user (clap derive).

use clap::{Args, Parser, Subcommand};

use crate::cli::commands::{
    augment::AugmentArgs, compare::CompareArgs, evaluate::EvaluateArgs, generate::GenerateArgs,
    interpolate::InterpolateArgs, match_pair::MatchArgs, preprocess::PreprocessArgs, refine::RefineArgs,
    report::ReportArgs, run::RunArgs, scan::ScanArgs, train::TrainArgs,
};

/// NeuroMorph shape correspondence and interpolation as a batch pipeline: generate or scan mesh
/// collections and run TOML-defined pipelines with per-stage caching.
///
/// Exit status: 0 success, 1 some items failed (or nothing could be read), 2 fatal or
/// configuration error, 3 a benchmark regressed (`run` and `compare` with --fail-on-regression),
/// 130 stopped by Ctrl-C (`run`, `train`, `augment` save their finished work first; the same
/// command continues).
/// `--version`: the version, the commit and the code identity the run folders' cache keys hold.
const LONG_VERSION: &str = concat!(
    env!("CARGO_PKG_VERSION"),
    "\ncommit: ",
    env!("NEUROMORPH_GIT_COMMIT"),
    " (uncommitted changes: ",
    env!("NEUROMORPH_GIT_DIRTY"),
    ")\nsource hash: ",
    env!("NEUROMORPH_SOURCE_HASH"),
    "\ncode id: ",
    env!("NEUROMORPH_CODE_ID"),
);

// No doc comment: clap would print it as the long --help text in place of the crate description.
#[allow(missing_docs)]
#[derive(Debug, Parser)]
#[command(name = "neuromorph", version, long_version = LONG_VERSION, about, long_about, propagate_version = true)]
pub struct Cli {
    /// Options shared by every subcommand.
    #[command(flatten)]
    pub global: GlobalArgs,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Options shared by every subcommand.
#[derive(Debug, Clone, Default, Args)]
pub struct GlobalArgs {
    /// More log output on stderr (-v debug, -vv trace).
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub verbose: u8,
    /// Less log output on stderr (-q warnings only, -qq errors only, -qqq nothing); also hides
    /// the scan summary's totals line.
    #[arg(short, long, action = clap::ArgAction::Count, global = true, conflicts_with = "verbose")]
    pub quiet: u8,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Generate a collection of posed figures (humanoids or quadrupeds), one mesh file per shape.
    Generate(GenerateArgs),
    /// Read every mesh under a folder and report per-file statistics and errors.
    Scan(ScanArgs),
    /// Run a pipeline file: each stage in order, skipping stages whose inputs, parameters and
    /// outputs are unchanged since the last run.
    Run(RunArgs),
    /// Preprocess a folder of meshes: decimate, remesh and compute geodesics, one artifact per
    /// shape; shapes already done with the same parameters are skipped.
    Preprocess(PreprocessArgs),
    /// Score correspondences (baselines, predicted map files) by the geodesic error and write
    /// `evaluation.json` and the report (CSV, summary JSON, HTML).
    Evaluate(EvaluateArgs),
    /// Re-render the report of a saved evaluation (`DIR/evaluation.json`).
    Report(ReportArgs),
    /// Compare the evaluations of two run folders: metrics, regressions, the pairs that moved
    /// most, and an HTML page with both runs' curves.
    Compare(CompareArgs),
    /// Train NeuroMorph on a folder of shapes (or a pipeline's train stage); Ctrl-C stops after
    /// writing a checkpoint, and the same command resumes it.
    Train(TrainArgs),
    /// Correspondence of two meshes with a trained checkpoint: a full-resolution map file (and JSON).
    Match(MatchArgs),
    /// Refine a map file with ZoomOut (spectral upsampling of the functional map it induces).
    Refine(RefineArgs),
    /// New training shapes: intermediate poses of shape pairs at full resolution (mesh files,
    /// `poses.csv` with their metrics, IGR point clouds), resumable and shardable.
    Augment(AugmentArgs),
    /// Interpolation frames between two meshes with a trained checkpoint, one mesh file per time.
    Interpolate(InterpolateArgs),
    /// Run model weights on one pair and write Π's argmax both ways, every loss term and the
    /// predicted frames to JSON (for debugging and cross-implementation checks).
    InspectPair(crate::cli::commands::inspect_pair::InspectPairArgs),
}

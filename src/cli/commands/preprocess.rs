//! `neuromorph preprocess`: one artifact per mesh of a folder, as the `preprocess` stage makes
//! them, with the output folder as run folder (so its item ledger lets an interrupted run resume).

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;

use crate::cli::{ExitStatus, GlobalArgs};
use crate::geometry::geodesic::GeodesicMethod;
use crate::pipeline::runner::{run_alone, RunOptions};
use crate::pipeline::stage::preprocess::PreprocessSpec;
use crate::pipeline::stage::StageSummary;
use crate::preprocess::RemeshConfig;

/// Geodesic method on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
#[value(rename_all = "snake_case")]
pub enum GeodesicArg {
    /// Fast marching with obtuse-triangle unfolding.
    FastMarching,
    /// Shortest paths along edges (a baseline; overestimates).
    Dijkstra,
}

impl From<GeodesicArg> for GeodesicMethod {
    fn from(g: GeodesicArg) -> Self {
        match g {
            GeodesicArg::FastMarching => Self::FastMarching,
            GeodesicArg::Dijkstra => Self::Dijkstra,
        }
    }
}

/// Arguments of `preprocess`.
#[derive(Debug, clap::Args)]
pub struct PreprocessArgs {
    /// Folder of meshes, walked recursively in sorted order (hidden names skipped).
    pub input_dir: PathBuf,
    /// Output folder: `<stem>.safetensors` per shape (format: docs/preprocess-format.md), and
    /// `.neuromorph/` (what is finished). Other files there are left alone.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Glob on the path relative to INPUT_DIR (repeatable). Default: `.off`, `.obj`, `.ply`.
    #[arg(long = "pattern", value_name = "GLOB")]
    pub patterns: Vec<String>,
    /// Vertices of the decimated sub-mesh.
    #[arg(long, default_value_t = crate::infer::DEFAULT_RESOLUTION)]
    pub vertices: usize,
    /// Number of random remeshings per shape.
    #[arg(long, default_value_t = 64)]
    pub remeshings: usize,
    /// Smallest remeshing resolution (vertices).
    #[arg(long, default_value_t = 200)]
    pub r_min: usize,
    /// Largest remeshing resolution (default: the sub-mesh size).
    #[arg(long)]
    pub r_max: Option<usize>,
    /// Geodesic method of the distance matrix.
    #[arg(long, value_enum, default_value_t = GeodesicArg::FastMarching)]
    pub geodesic: GeodesicArg,
    /// Skip the official normalisation (centre, total area 0.44).
    #[arg(long)]
    pub no_normalize: bool,
    /// Seed; each shape's seed derives from it and the shape name.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Redo every shape, even those whose artifact is up to date.
    #[arg(long)]
    pub force: bool,
}

/// Preprocesses the folder; prints each artifact path on stdout, a summary and the failed shapes
/// on stderr. Exit 1 when some shape failed or none matched.
pub fn run(args: PreprocessArgs, global: &GlobalArgs) -> anyhow::Result<ExitStatus> {
    let input =
        std::fs::canonicalize(&args.input_dir).with_context(|| format!("input folder {}", args.input_dir.display()))?;
    anyhow::ensure!(input.is_dir(), "{}: not a folder", args.input_dir.display());
    let spec = PreprocessSpec {
        name: None,
        input,
        patterns: args.patterns.clone(),
        out: PathBuf::from("."),
        normalize: !args.no_normalize,
        target_vertices: args.vertices,
        remeshings: RemeshConfig { count: args.remeshings, r_min: args.r_min, r_max: args.r_max },
        geodesic: args.geodesic.into(),
    };
    let stage = spec.build_unowned()?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let opts = RunOptions {
        force: args.force,
        progress: global.quiet == 0 && std::io::IsTerminal::is_terminal(&std::io::stderr()),
        stop: crate::interrupt::stop_flag(),
        ..RunOptions::default()
    };
    let t0 = std::time::Instant::now();
    let report = match run_alone(&stage, &args.out, args.seed, &opts) {
        Ok(r) => r,
        Err(crate::pipeline::PipelineError::Stage { source, .. }) => {
            // "no mesh files" or "every shape failed": nothing usable, but not a usage error.
            writeln!(std::io::stderr(), "error: {}", crate::pipeline::error_chain(source.as_ref()))?;
            return Ok(ExitStatus::Failure);
        }
        Err(e) => return Err(e.into()),
    };
    let StageSummary::Preprocess(s) = &report.summary else {
        anyhow::bail!("the preprocess stage reported no preprocessing summary");
    };
    let mut stdout = std::io::stdout().lock();
    for a in &s.artifacts {
        writeln!(stdout, "{}", args.out.join(a).display())?;
    }
    stdout.flush()?;
    let mut stderr = std::io::stderr().lock();
    if global.quiet == 0 {
        writeln!(
            stderr,
            "preprocessed {} shapes into {} in {:.1} s: {} done, {} up to date, {} failed",
            s.shapes,
            args.out.display(),
            t0.elapsed().as_secs_f64(),
            s.done,
            s.reused,
            report.failures.len()
        )?;
        for h in &s.handled {
            for n in &h.notes {
                writeln!(stderr, "handled: {}: {n}", h.shape)?;
            }
        }
    }
    for f in &report.failures {
        writeln!(stderr, "failed: {}", f.error)?;
    }
    Ok(if report.failures.is_empty() { ExitStatus::Success } else { ExitStatus::Failure })
}

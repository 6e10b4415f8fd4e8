//! `neuromorph generate`: posed figures written as mesh files.

use std::io::Write;
use std::path::PathBuf;

use anyhow::{bail, Context};

use crate::cli::{ExitStatus, GlobalArgs};
use crate::mesh::io::MeshFormat;
use crate::pipeline::stage::generate::write_shape;
use crate::shapes::{FigureKind, GenerateConfig};

/// Arguments of `generate`.
#[derive(Debug, clap::Args)]
pub struct GenerateArgs {
    /// Which figure to generate.
    #[arg(long, value_enum)]
    pub kind: FigureKind,
    /// Number of posed shapes (at least 1).
    #[arg(long, default_value_t = 8)]
    pub count: usize,
    /// Seed of every random choice (poses, proportions): the same seed writes the same files.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output folder (created if needed). Files are named `<kind>_<index>.<format>`, e.g.
    /// `humanoid_000.off`; existing files of the same names are replaced.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Mesh file format.
    #[arg(long, value_enum, default_value_t = MeshFormat::Off)]
    pub format: MeshFormat,
}

/// Generates the shapes and prints the written paths on stdout, one per line.
pub fn run(args: GenerateArgs, _global: &GlobalArgs) -> anyhow::Result<ExitStatus> {
    if args.count == 0 {
        bail!("--count must be at least 1");
    }
    let cfg = GenerateConfig { kind: args.kind, count: args.count, seed: args.seed };
    let shapes = crate::shapes::generate(&cfg).context("generating shapes")?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let mut stdout = std::io::stdout().lock();
    for shape in &shapes {
        let path = write_shape(&args.out, shape, args.format).map_err(|e| anyhow::anyhow!(e))?;
        writeln!(stdout, "{}", path.display())?;
    }
    tracing::info!("wrote {} shapes to {}", shapes.len(), args.out.display());
    Ok(ExitStatus::Success)
}

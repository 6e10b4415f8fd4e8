//! `neuromorph interpolate`: interpolation frames X(t) between two raw meshes with a trained
//! checkpoint, one mesh file per time.

use std::path::PathBuf;

use anyhow::{bail, Context};

use crate::cli::commands::match_pair::read_prepared;
use crate::cli::{ExitStatus, GlobalArgs};
use crate::infer::{frames, predict, DeviceSpec, FrameSpace};
use crate::mesh::io::{MeshFormat, Precision, WriteOptions};
use crate::train::load_model;

/// Arguments of `interpolate`.
#[derive(Debug, clap::Args)]
pub struct InterpolateArgs {
    /// Checkpoint written by training (`ckpt_last.safetensors`).
    #[arg(long, value_name = "FILE")]
    pub checkpoint: PathBuf,
    /// Source mesh X (frames use its sub-mesh triangulation).
    pub x: PathBuf,
    /// Target mesh Y.
    pub y: PathBuf,
    /// Times, comma-separated, any reals (t = 0 is X itself, t = 1 the registration to Y).
    #[arg(long, value_delimiter = ',', default_value = "0,0.25,0.5,0.75,1")]
    pub t: Vec<f64>,
    /// Output folder: `frame_<k>_t<time>.<format>`, k in the order of --t.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Mesh format of the frames.
    #[arg(long, value_enum, default_value_t = MeshFormat::Ply)]
    pub format: MeshFormat,
    /// Coordinates: X's original ones, or the normalised ones the network uses.
    #[arg(long, value_enum, default_value_t = FrameSpace::Original)]
    pub space: FrameSpace,
    /// Write 64-bit coordinates (read back bit for bit; frame t = 0 then equals X's sub-mesh
    /// exactly) instead of 32-bit ones.
    #[arg(long)]
    pub f64: bool,
    /// Sub-mesh resolution (default: the checkpoint's training resolution, else 2000).
    #[arg(long)]
    pub resolution: Option<usize>,
    /// Tensor device: cpu, cuda or cuda:N (needs a build with the `cuda` feature).
    #[arg(long, default_value = "cpu")]
    pub device: DeviceSpec,
}

/// Writes one mesh per time and prints each path.
pub fn run(args: InterpolateArgs, _global: &GlobalArgs) -> anyhow::Result<ExitStatus> {
    if args.t.is_empty() {
        bail!("--t needs at least one time");
    }
    let device = args.device.open()?;
    let loaded =
        load_model(&args.checkpoint, &device).with_context(|| format!("loading {}", args.checkpoint.display()))?;
    let res = crate::infer::resolution(args.resolution, loaded.meta.resolution);
    let x = read_prepared(&args.x, res)?;
    let y = read_prepared(&args.y, res)?;
    let pred = predict(&loaded.model, &x, &y, &device)?;
    let meshes = frames(&loaded.model, &x, &pred, &args.t, args.space)?;
    let precision = if args.f64 { Precision::F64 } else { Precision::F32 };
    let options = WriteOptions { precision, ..WriteOptions::default() };
    for (k, (t, m)) in args.t.iter().zip(&meshes).enumerate() {
        let path = args.out.join(format!("frame_{k:03}_t{t:.4}.{}", args.format.extension()));
        crate::mesh::io::write_mesh_with(&path, m, &options).with_context(|| format!("writing {}", path.display()))?;
        println!("{}", path.display());
    }
    Ok(ExitStatus::Success)
}

//! `neuromorph match`: correspondences of a pair of raw meshes with a trained checkpoint.

use std::path::{Path, PathBuf};

use anyhow::Context;

use crate::cli::{ExitStatus, GlobalArgs};
use crate::infer::{
    lift_x_to_y, lift_y_to_x, predict, prepare_mesh, write_point_map, Assignment, DeviceSpec, PreparedShape,
};
use crate::train::load_model;

/// Arguments of `match`.
#[derive(Debug, clap::Args)]
pub struct MatchArgs {
    /// Checkpoint written by training (`ckpt_last.safetensors`).
    #[arg(long, value_name = "FILE")]
    pub checkpoint: PathBuf,
    /// Source mesh X.
    pub x: PathBuf,
    /// Target mesh Y.
    pub y: PathBuf,
    /// Map file: line i holds the 0-based X vertex matched to Y vertex i (full resolution; the
    /// map T_{Y→X} that the geodesic-error evaluation reads). A JSON with both directions, at full
    /// and sub-mesh resolution, is written beside it (`<out>.json`).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Sub-mesh resolution (default: the checkpoint's training resolution, else 2000).
    #[arg(long)]
    pub resolution: Option<usize>,
    /// Y → X assignment: the official column argmax of Π, or the row argmax of Π_inv.
    #[arg(long, value_enum, default_value_t = Assignment::Official)]
    pub assignment: Assignment,
    /// Tensor device: cpu, cuda or cuda:N (needs a build with the `cuda` feature).
    #[arg(long, default_value = "cpu")]
    pub device: DeviceSpec,
}

pub(crate) fn read_prepared(path: &Path, resolution: usize) -> anyhow::Result<PreparedShape> {
    let mesh = crate::mesh::io::read_mesh(path)?;
    let name = path.file_stem().and_then(|s| s.to_str()).unwrap_or("shape").to_string();
    // Named by the file, as the read errors are (the message starts with the shape name).
    prepare_mesh(&name, &mesh, resolution).map_err(|e| {
        let msg = e.to_string();
        let cause = msg.strip_prefix(&format!("{name}: ")).unwrap_or(&msg);
        anyhow::anyhow!("{}: {cause}", path.display())
    })
}

/// Writes the map and its JSON; prints the map's path.
pub fn run(args: MatchArgs, _global: &GlobalArgs) -> anyhow::Result<ExitStatus> {
    let device = args.device.open()?;
    let loaded =
        load_model(&args.checkpoint, &device).with_context(|| format!("loading {}", args.checkpoint.display()))?;
    let res = crate::infer::resolution(args.resolution, loaded.meta.resolution);
    let x = read_prepared(&args.x, res)?;
    let y = read_prepared(&args.y, res)?;
    let pred = predict(&loaded.model, &x, &y, &device)?;
    let y_to_x_full = lift_y_to_x(&x, &y, pred.y_to_x(args.assignment))?;
    let x_to_y_full = lift_x_to_y(&x, &y, &pred.x_to_y)?;
    write_point_map(&args.out, &y_to_x_full)?;
    let json = serde_json::json!({
        "x": args.x, "y": args.y, "checkpoint": args.checkpoint, "resolution": res,
        "assignment": args.assignment, "index_base": 0,
        "x_sub_vertices": x.sub.n_vertices(), "y_sub_vertices": y.sub.n_vertices(),
        "x_samples": x.samples, "y_samples": y.samples,
        "sub": { "x_to_y": pred.x_to_y, "assignmentinv": pred.assignmentinv, "y_to_x_pi_inv": pred.y_to_x_pi_inv },
        "full": { "y_to_x": y_to_x_full, "x_to_y": x_to_y_full },
    });
    let mut json_path = args.out.clone().into_os_string();
    json_path.push(".json");
    let json_path = PathBuf::from(json_path);
    crate::atomic::write_atomic(&json_path, serde_json::to_string(&json)?.as_bytes())
        .with_context(|| format!("writing {}", json_path.display()))?;
    println!("{}", args.out.display());
    tracing::info!(
        "{} → {}: {} Y vertices mapped; details in {}",
        x.name,
        y.name,
        y_to_x_full.len(),
        json_path.display()
    );
    Ok(ExitStatus::Success)
}

//! `neuromorph inspect-pair`: runs a model checkpoint on one pair and writes everything a
//! comparison with another implementation needs — Π's argmax both ways, every loss term and the
//! predicted frames — as one JSON file.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use candle_core::{DType, Device, Tensor};
use candle_nn::VarBuilder;
use serde::Serialize;

use crate::cli::{ExitStatus, GlobalArgs};
use crate::geometry::geodesic::{distance_matrix, GeodesicMethod};
use crate::infer::DeviceSpec;
use crate::model::loss::{neuromorph_loss, ArapGraph, LossConfig, LossInputs, N_NORMALIZE};
use crate::model::{NeuroMorph, NeuroMorphConfig, PairInput, ShapeInput};

/// Arguments of `inspect-pair`.
#[derive(Debug, clap::Args)]
pub struct InspectPairArgs {
    /// Model weights (safetensors) with the official state-dict names (`feat_module.*`,
    /// `rn_ec.*`); a `weights.` prefix on every name is accepted too.
    #[arg(long, value_name = "FILE")]
    pub weights: PathBuf,
    /// Source shape X (.off/.obj/.ply), used as stored (no normalisation).
    #[arg(long, value_name = "MESH")]
    pub x: PathBuf,
    /// Target shape Y.
    #[arg(long, value_name = "MESH")]
    pub y: PathBuf,
    /// num_timesteps: the model predicts T = K + 1 frames t = 1/T, …, 1.
    #[arg(long, default_value_t = 0, value_name = "K")]
    pub timesteps: usize,
    /// λ_geo of the geodesic loss term; when > 0 both shapes' geodesic distance matrices are
    /// computed by fast marching (clamped by the official loader rule).
    #[arg(long, default_value_t = 0.0, value_name = "L")]
    pub lambda_geo: f64,
    /// Output JSON file.
    #[arg(long, value_name = "FILE")]
    pub json: PathBuf,
    /// Tensor device: cpu, cuda or cuda:N (needs a build with the `cuda` feature). The report is
    /// the same on every device up to float summation order: the GPU check compares the two.
    #[arg(long, default_value = "cpu")]
    pub device: DeviceSpec,
}

/// The written report.
#[derive(Debug, Serialize)]
struct Report {
    weights: String,
    /// The tensor device it ran on (`cpu`, `cuda:0`, …).
    device: String,
    x: String,
    y: String,
    n_x: usize,
    n_y: usize,
    num_timesteps: usize,
    lambda_geo: f64,
    n_normalize: f64,
    /// How the geodesic distances were obtained (`null` when λ_geo = 0).
    geodesics: Option<String>,
    /// argmax_j Π[i, j] for every vertex i of X (0-based indices into Y).
    argmax_pi: Vec<u32>,
    /// argmax_i Π_inv[j, i] for every vertex j of Y (0-based indices into X).
    argmax_pi_inv: Vec<u32>,
    loss: Losses,
    /// The time of every predicted frame.
    times: Vec<f64>,
    /// ΠY [n_x][3].
    pi_y: Vec<Vec<f32>>,
    /// X(t_k) [T][n_x][3].
    frames: Vec<Vec<Vec<f32>>>,
}

#[derive(Debug, Serialize)]
struct Losses {
    total: f64,
    arap: f64,
    align: f64,
    geo: f64,
    /// The official logged components [ℓ − ℓ_align − ℓ_geo, ℓ_align, ℓ_geo].
    logged: [f64; 3],
}

fn shape(path: &Path, device: &Device) -> anyhow::Result<(ShapeInput, crate::mesh::Mesh)> {
    let mesh = crate::mesh::io::read_mesh(path).with_context(|| format!("reading {}", path.display()))?;
    let v = mesh.vertices_f32();
    let normals = crate::geometry::vertex_normals_neuromorph(&v, mesh.faces());
    let s = ShapeInput::from_arrays(&v, &normals, mesh.faces(), DType::F32, device)
        .with_context(|| format!("model input from {}", path.display()))?;
    Ok((s, mesh))
}

/// Loads official-name weights, accepting a `weights.` prefix (the parity fixture's layout).
fn load_model(path: &Path, device: &Device) -> anyhow::Result<NeuroMorph> {
    let raw =
        candle_core::safetensors::load(path, device).with_context(|| format!("reading weights {}", path.display()))?;
    let mut w: HashMap<String, Tensor> = HashMap::new();
    for (k, v) in raw {
        let name = k.strip_prefix("weights.").unwrap_or(&k).to_string();
        if name.starts_with("feat_module.") || name.starts_with("rn_ec.") {
            w.insert(name, v.to_dtype(DType::F32)?);
        }
    }
    if w.is_empty() {
        bail!("{}: no feat_module.* / rn_ec.* tensors", path.display());
    }
    NeuroMorph::new(NeuroMorphConfig::default(), VarBuilder::from_tensors(w, DType::F32, device))
        .with_context(|| format!("weights {} do not fit the NeuroMorph network", path.display()))
}

fn argmax_rows(t: &Tensor) -> anyhow::Result<Vec<u32>> {
    Ok(t.argmax(1)?.to_vec1::<u32>()?)
}

fn distances(mesh: &crate::mesh::Mesh, what: &Path, device: &Device) -> anyhow::Result<Tensor> {
    let d = distance_matrix(mesh, GeodesicMethod::FastMarching)
        .with_context(|| format!("geodesic distances of {}", what.display()))?
        .clamped();
    Ok(Tensor::from_vec(d.data, (d.n, d.n), device)?)
}

/// Runs the model on the pair, writes the JSON report.
pub fn run(args: InspectPairArgs, global: &GlobalArgs) -> anyhow::Result<ExitStatus> {
    if !(args.lambda_geo.is_finite() && args.lambda_geo >= 0.0) {
        bail!("--lambda-geo {}: must be a finite number ≥ 0", args.lambda_geo);
    }
    let device = args.device.open()?;
    let model = load_model(&args.weights, &device)?;
    let (x, mesh_x) = shape(&args.x, &device)?;
    let (y, mesh_y) = shape(&args.y, &device)?;
    let graph = ArapGraph::from_faces(mesh_x.vertices().len(), mesh_x.faces())?;
    let d = if args.lambda_geo > 0.0 {
        Some((distances(&mesh_x, &args.x, &device)?, distances(&mesh_y, &args.y, &device)?))
    } else {
        None
    };
    let out = model.forward(&PairInput { x: x.clone(), y: y.clone(), num_timesteps: args.timesteps })?;
    let inputs = LossInputs {
        x: &x.vert,
        y: &y.vert,
        frames: &out.frames,
        pi_y: &out.pi_y,
        pi: &out.pi,
        pi_inv: &out.pi_inv,
        graph: &graph,
        distances: d.as_ref().map(|(a, b)| (a, b)),
    };
    let cfg = LossConfig { lambda_geo: args.lambda_geo, ..LossConfig::default() };
    let terms = neuromorph_loss(&inputs, &cfg)?;
    let f = |t: &Tensor| -> anyhow::Result<f64> { Ok(t.to_dtype(DType::F64)?.to_scalar::<f64>()?) };
    let report = Report {
        weights: args.weights.display().to_string(),
        device: args.device.to_string(),
        x: args.x.display().to_string(),
        y: args.y.display().to_string(),
        n_x: mesh_x.vertices().len(),
        n_y: mesh_y.vertices().len(),
        num_timesteps: args.timesteps,
        lambda_geo: args.lambda_geo,
        n_normalize: N_NORMALIZE,
        geodesics: d.as_ref().map(|_| "fast_marching, entries > 1e2 set to 2".to_string()),
        argmax_pi: argmax_rows(&out.pi)?,
        argmax_pi_inv: argmax_rows(&out.pi_inv)?,
        loss: Losses {
            total: f(&terms.total)?,
            arap: f(&terms.arap)?,
            align: f(&terms.align)?,
            geo: f(&terms.geo)?,
            logged: terms.logged()?,
        },
        times: out.times.clone(),
        pi_y: out.pi_y.to_dtype(DType::F32)?.to_vec2::<f32>()?,
        frames: out.frames.to_dtype(DType::F32)?.to_vec3::<f32>()?,
    };
    let json = serde_json::to_vec_pretty(&report)?;
    crate::atomic::write_atomic(&args.json, &json).with_context(|| format!("writing {}", args.json.display()))?;
    if global.quiet == 0 {
        eprintln!(
            "{} → {}: loss {:.6} (arap {:.6}, align {:.6}, geo {:.6}); wrote {}",
            args.x.display(),
            args.y.display(),
            report.loss.total,
            report.loss.arap,
            report.loss.align,
            report.loss.geo,
            args.json.display()
        );
    }
    Ok(ExitStatus::Success)
}

//! NeuroMorph (spec §2.5, §3): feature network Φ (`feat_module`), soft correspondence Π, and the
//! interpolator Ψ (`rn_ec`) producing the frames X(t) = X + t·Ψ([X, ΠY − X, t]).

use std::collections::HashMap;

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{VarBuilder, VarMap};
use rand::{Rng, SeedableRng};

use super::config::NeuroMorphConfig;
use super::error::{ModelError, Result};
use super::graph::MeshGraph;
use super::layers::{GraphTensors, ResnetECPos};
use super::matcher;

/// Input width of Φ: [vertex, normal].
pub const FEAT_IN: usize = 6;
/// Input width of Ψ: [X, ΠY − X, t].
pub const INTERP_IN: usize = 7;

/// The time grid t_k = k/T, k = 1..T, T = `num_timesteps` + 1 (spec §3), computed as k/T.
pub fn timesteps(num_timesteps: usize) -> Vec<f64> {
    let t = num_timesteps + 1;
    (1..=t).map(|k| k as f64 / t as f64).collect()
}

/// One shape as the network sees it.
#[derive(Debug, Clone)]
pub struct ShapeInput {
    /// Vertex positions [n, 3] (f32 for parity with the official code).
    pub vert: Tensor,
    /// Vertex normals [n, 3] (spec §2.1; not differentiated).
    pub normal: Tensor,
    /// Deduplicated directed 1-ring graph.
    pub graph: MeshGraph,
}

impl ShapeInput {
    /// From plain arrays on `device` in `dtype`.
    pub fn from_arrays(
        vert: &[[f32; 3]],
        normal: &[[f32; 3]],
        faces: &[[u32; 3]],
        dtype: DType,
        device: &Device,
    ) -> Result<Self> {
        if vert.len() != normal.len() {
            return Err(ModelError::Input(format!("{} vertices but {} normals", vert.len(), normal.len())));
        }
        let n = vert.len();
        let flat = |a: &[[f32; 3]]| a.iter().flatten().copied().collect::<Vec<f32>>();
        Ok(Self {
            vert: Tensor::from_vec(flat(vert), (n, 3), device)?.to_dtype(dtype)?,
            normal: Tensor::from_vec(flat(normal), (n, 3), device)?.to_dtype(dtype)?,
            graph: MeshGraph::from_faces(n, faces)?,
        })
    }

    fn check(&self, what: &str) -> Result<usize> {
        let (n, c) = self.vert.dims2()?;
        if c != 3 || self.normal.dims2()? != (n, 3) || self.graph.n != n {
            return Err(ModelError::Input(format!(
                "{what}: vertices {:?}, normals {:?}, graph of {} vertices do not fit",
                self.vert.dims(),
                self.normal.dims(),
                self.graph.n
            )));
        }
        Ok(n)
    }
}

/// A training or test pair.
#[derive(Debug, Clone)]
pub struct PairInput {
    /// Source shape X.
    pub x: ShapeInput,
    /// Target shape Y.
    pub y: ShapeInput,
    /// Intermediate time steps: T = num_timesteps + 1 frames t = 1/T, …, 1.
    pub num_timesteps: usize,
}

/// Everything the losses need, all in the autograd graph.
#[derive(Debug, Clone)]
pub struct PairOutput {
    /// Π [n, m], row-stochastic (X → Y).
    pub pi: Tensor,
    /// Π_inv [m, n], row-stochastic (Y → X).
    pub pi_inv: Tensor,
    /// ΠY [n, 3].
    pub pi_y: Tensor,
    /// X(t_k) for k = 1..T: [T, n, 3] (frame first; the t = 0 frame X is not included).
    pub frames: Tensor,
    /// The time of every frame, [T].
    pub times: Vec<f64>,
    /// Raw Φ features of X [n, H] (before row normalisation).
    pub feat_x: Tensor,
    /// Raw Φ features of Y [m, H].
    pub feat_y: Tensor,
}

/// Which evaluation of the network to run: the fused kernels, or the reference (the official
/// computation in candle ops).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Path {
    Fast,
    Reference,
}

/// The fused kernels are CPU-only: on another device (or on the portable path,
/// `kernels::portable`) the reference path (candle ops plus `ops::segment_max_reference`) runs
/// instead, with the same results and gradients.
fn path_on(path: Path, t: &Tensor) -> Path {
    if crate::model::kernels::portable::kernels_serve(t.device()) {
        path
    } else {
        Path::Reference
    }
}

/// The whole model: parameters `feat_module.*` (Φ) and `rn_ec.*` (Ψ), the official state-dict names.
#[derive(Debug, Clone)]
pub struct NeuroMorph {
    /// Φ: the feature network (coordinates → features for the matcher).
    pub feat_module: ResnetECPos,
    /// Ψ: the interpolator (coordinates, target offsets and time → displacements).
    pub rn_ec: ResnetECPos,
    /// Widths and options the model was built with.
    pub config: NeuroMorphConfig,
}

impl NeuroMorph {
    /// Builds the model from `vb` (a `VarMap` for training, or loaded tensors).
    pub fn new(config: NeuroMorphConfig, vb: VarBuilder) -> Result<Self> {
        let h = config.hidden;
        let feat_module =
            ResnetECPos::new(FEAT_IN, h, h, config.global_pool, config.zero_init_fc1, vb.pp("feat_module"))?;
        let rn_ec = ResnetECPos::new(INTERP_IN, 3, h, config.global_pool, config.zero_init_fc1, vb.pp("rn_ec"))?;
        Ok(Self { feat_module, rn_ec, config })
    }

    /// A freshly initialised trainable model: PyTorch's default U(±1/√fan_in) for every weight
    /// and bias (spec §2.6), drawn from ChaCha8(seed) in sorted parameter-name order.
    pub fn init(config: NeuroMorphConfig, seed: u64, dtype: DType, device: &Device) -> Result<(VarMap, Self)> {
        let varmap = VarMap::new();
        let model = Self::new(config.clone(), VarBuilder::from_varmap(&varmap, dtype, device))?;
        {
            let data = varmap.data().lock().map_err(|_| ModelError::Input("parameter map lock poisoned".into()))?;
            let shapes: HashMap<String, Vec<usize>> =
                data.iter().map(|(k, v)| (k.clone(), v.dims().to_vec())).collect();
            let mut names: Vec<&String> = data.keys().collect();
            names.sort();
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            for name in names {
                let var: &Var = &data[name];
                let fan_in = match name.strip_suffix(".bias") {
                    Some(prefix) => shapes.get(&format!("{prefix}.weight")).and_then(|s| s.get(1).copied()),
                    None => var.dims().get(1).copied(),
                }
                .ok_or_else(|| ModelError::Input(format!("cannot find the fan-in of parameter {name}")))?;
                let zero = config.zero_init_fc1 && name.ends_with("fc_1.weight");
                let k = 1.0 / (fan_in as f64).sqrt();
                let vals: Vec<f64> =
                    (0..var.elem_count()).map(|_| if zero { 0.0 } else { rng.gen_range(-k..k) }).collect();
                var.set(&Tensor::from_vec(vals, var.shape(), device)?.to_dtype(dtype)?)?;
            }
        }
        Ok((varmap, model))
    }

    /// Raw features Φ([V, N]) [n, H] of one shape.
    pub fn features(&self, s: &ShapeInput) -> Result<Tensor> {
        self.features_on(s, Path::Fast)
    }

    /// As [`Self::features`], by the reference evaluation.
    pub fn features_reference(&self, s: &ShapeInput) -> Result<Tensor> {
        self.features_on(s, Path::Reference)
    }

    fn features_on(&self, s: &ShapeInput, path: Path) -> Result<Tensor> {
        let path = path_on(path, &s.vert);
        s.check("features")?;
        let g = GraphTensors::new(&s.graph, s.vert.device())?;
        let p = Tensor::cat(&[&s.vert, &s.normal], 1)?;
        match path {
            Path::Fast => self.feat_module.forward(&p, &g, &g, 1, false),
            Path::Reference => self.feat_module.forward_reference(&p, &g, 1),
        }
    }

    /// Frames X(t) = X + t·Ψ([X, ΠY − X, t]) for every t in `times` (any reals), all batched as
    /// one (T·n)-vertex problem. `pi_y`: [n, 3]; returns [T, n, 3].
    pub fn interpolate(&self, x: &ShapeInput, pi_y: &Tensor, times: &[f64]) -> Result<Tensor> {
        self.interpolate_on(x, pi_y, times, Path::Fast)
    }

    /// As [`Self::interpolate`], by the reference evaluation.
    pub fn interpolate_reference(&self, x: &ShapeInput, pi_y: &Tensor, times: &[f64]) -> Result<Tensor> {
        self.interpolate_on(x, pi_y, times, Path::Reference)
    }

    fn interpolate_on(&self, x: &ShapeInput, pi_y: &Tensor, times: &[f64], path: Path) -> Result<Tensor> {
        let path = path_on(path, &x.vert);
        let n = x.check("interpolate")?;
        let nt = times.len();
        if nt == 0 || pi_y.dims2()? != (n, 3) {
            return Err(ModelError::Input(format!("interpolate: {nt} times, ΠY {:?} for {n} vertices", pi_y.dims())));
        }
        let dev = x.vert.device();
        let dtype = x.vert.dtype();
        let base = Tensor::cat(&[&x.vert, &(pi_y - &x.vert)?], 1)?;
        let tcol: Vec<f32> = times.iter().flat_map(|&t| std::iter::repeat_n(t as f32, n)).collect();
        let tcol = Tensor::from_vec(tcol, (nt * n, 1), dev)?.to_dtype(dtype)?;
        let p = Tensor::cat(&[&base.repeat((nt, 1))?, &tcol], 1)?;
        let g1 = GraphTensors::new(&x.graph, dev)?;
        let gt = if nt == 1 { g1.clone() } else { GraphTensors::new(&x.graph.replicate(nt), dev)? };
        let v = match path {
            Path::Fast => self.rn_ec.forward(&p, &gt, &g1, nt, true)?,
            Path::Reference => self.rn_ec.forward_reference(&p, &gt, nt)?,
        };
        let v = v.reshape((nt, n, 3))?;
        let tt = Tensor::from_vec(times.iter().map(|&t| t as f32).collect::<Vec<f32>>(), (nt, 1, 1), dev)?
            .to_dtype(dtype)?;
        Ok(v.broadcast_mul(&tt)?.broadcast_add(&x.vert.unsqueeze(0)?)?)
    }

    /// The full forward pass of a pair (fast path).
    pub fn forward(&self, input: &PairInput) -> Result<PairOutput> {
        self.forward_on(input, Path::Fast)
    }

    /// The full forward pass by the reference evaluation (slow; for tests).
    pub fn forward_reference(&self, input: &PairInput) -> Result<PairOutput> {
        self.forward_on(input, Path::Reference)
    }

    /// As [`Self::forward`], with Φ's features detached from the graph: the same outputs, but
    /// gradients reach Ψ only (training the interpolator on a fixed matcher, whose backward
    /// pass is then never computed).
    pub fn forward_fixed_matcher(&self, input: &PairInput) -> Result<PairOutput> {
        self.forward_with(input, Path::Fast, true)
    }

    /// Φ of X and Y. The fast path with channel pooling runs both as one block-diagonal problem
    /// (fewer, larger GEMMs); global pooling needs each shape on its own.
    fn features_pair(&self, x: &ShapeInput, y: &ShapeInput, path: Path) -> Result<(Tensor, Tensor)> {
        if path == Path::Reference || self.config.global_pool {
            return Ok((self.features_on(x, path)?, self.features_on(y, path)?));
        }
        let (n, m) = (x.check("features of X")?, y.check("features of Y")?);
        let g = GraphTensors::new(&MeshGraph::union(&[&x.graph, &y.graph]), x.vert.device())?;
        let p = Tensor::cat(&[&Tensor::cat(&[&x.vert, &x.normal], 1)?, &Tensor::cat(&[&y.vert, &y.normal], 1)?], 0)?;
        let f = self.feat_module.forward(&p, &g, &g, 1, false)?;
        Ok((f.narrow(0, 0, n)?, f.narrow(0, n, m)?))
    }

    fn forward_on(&self, input: &PairInput, path: Path) -> Result<PairOutput> {
        self.forward_with(input, path, false)
    }

    fn forward_with(&self, input: &PairInput, path: Path, fixed_matcher: bool) -> Result<PairOutput> {
        let path = path_on(path, &input.x.vert);
        let (feat_x, feat_y) = self.features_pair(&input.x, &input.y, path)?;
        let (feat_x, feat_y) = if fixed_matcher { (feat_x.detach(), feat_y.detach()) } else { (feat_x, feat_y) };
        let (pi, pi_inv) = match path {
            Path::Fast => matcher::soft_correspondence(&feat_x, &feat_y, self.config.sigma)?,
            Path::Reference => matcher::soft_correspondence_reference(&feat_x, &feat_y, self.config.sigma)?,
        };
        let pi_y = pi.matmul(&input.y.vert)?;
        let times = timesteps(input.num_timesteps);
        let frames = self.interpolate_on(&input.x, &pi_y, &times, path)?;
        Ok(PairOutput { pi, pi_inv, pi_y, frames, times, feat_x, feat_y })
    }
}

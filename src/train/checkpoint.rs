//! Checkpoints: one safetensors file holding the weights under the official state-dict names
//! (`feat_module.*`, `rn_ec.*`), the Adam moments (`optim.exp_avg.<name>`, `optim.exp_avg_sq.<name>`),
//! the partial gradient sum of an unfinished step (`accum.<name>`), and a JSON [`CheckpointMeta`]
//! in the header (`__metadata__["neuromorph.checkpoint"]`). Written atomically, so a kill never
//! leaves a half checkpoint; one file, so weights and optimiser state can never disagree.
//!
//! The same training gives the same checkpoint bytes: the time it took is not in the file but in
//! a hidden sidecar beside it (`.<file>.timing.json`, see [`timing_path`]), which the pipeline does
//! not hash and which a lost sidecar only costs the time totals of.

use std::collections::BTreeMap;
use std::path::Path;

use candle_core::{DType, Device, Tensor};
use candle_nn::VarMap;
use serde::{Deserialize, Serialize};

use crate::model::{NeuroMorph, NeuroMorphConfig};
use crate::tensor_file::{safetensors_bytes, sort_for_alignment, TensorBytes};

use super::error::{Result, TrainError};

/// Value of the `format` metadata key.
pub const CHECKPOINT_FORMAT: &str = "neuromorph.checkpoint";
/// Version written by this build (and the only one it reads).
pub const CHECKPOINT_VERSION: u32 = 1;
const META_KEY: &str = "neuromorph.checkpoint";

/// Everything about a run except the tensors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointMeta {
    /// [`CHECKPOINT_VERSION`].
    pub format_version: u32,
    /// Network hyper-parameters.
    pub model: NeuroMorphConfig,
    /// Parameter names in optimiser order (sorted).
    pub params: Vec<String>,
    /// Epoch in progress (0-based); equals the number of epochs when the run is finished.
    pub epoch: u64,
    /// Pairs of `epoch` already processed (its order is regenerated from `(seed, epoch)`).
    pub pos_in_epoch: usize,
    /// Adam steps taken so far.
    pub step: u64,
    /// Training pairs processed so far (all epochs).
    pub pairs_seen: u64,
    /// Pairs whose gradients are in the `accum.*` tensors (not yet applied).
    pub accum_pairs: usize,
    /// Sums of the logged loss terms over those pairs (stored as `[arap, reg, geo, total]`).
    #[serde(default)]
    pub accum_terms: crate::train::LossTerms,
    /// Adam step count of every parameter (order of `params`).
    pub adam_steps: Vec<u64>,
    /// The run seed.
    pub seed: u64,
    /// How every random choice derives from the seed.
    pub rng: String,
    /// Hash of everything that determines the trajectory (see `TrainConfig::trajectory_hash`).
    pub config_hash: String,
    /// The full training configuration (for humans and for inference defaults).
    pub train_config: serde_json::Value,
    /// Time steps and λ_geo in force at `epoch`.
    pub num_timesteps: usize,
    /// λ_geo in force at `epoch`.
    pub lambda_geo: f64,
    /// Training wall time so far (all sessions), seconds. Kept in the timing sidecar, not in the
    /// file (read from the file's metadata for checkpoints written before the sidecar existed).
    #[serde(default, skip_serializing)]
    pub wall_s: f64,
    /// Process CPU time of training so far (all sessions), seconds; in the sidecar as `wall_s`.
    #[serde(default, skip_serializing)]
    pub cpu_s: f64,
    /// Latest validation loss, if any.
    pub last_val_loss: Option<f64>,
    /// True once all epochs are done.
    pub finished: bool,
    /// Sub-mesh resolution the shapes were preprocessed at (inference preprocesses to it).
    pub resolution: Option<usize>,
    /// Code identity of the binary that wrote it ([`crate::build_info::CODE_ID`]; empty in older
    /// checkpoints). The pipeline's train stage resumes only its own build's checkpoints.
    #[serde(default)]
    pub code: String,
}

/// A checkpoint in memory.
#[derive(Debug, Clone)]
pub struct Checkpoint {
    /// Metadata.
    pub meta: CheckpointMeta,
    /// Parameter values, order of `meta.params`.
    pub weights: Vec<Tensor>,
    /// Adam first moments, order of `meta.params`.
    pub exp_avg: Vec<Tensor>,
    /// Adam second moments.
    pub exp_avg_sq: Vec<Tensor>,
    /// Partial gradient sums of the unfinished step (`None` where absent).
    pub accum: Vec<Option<Tensor>>,
}

fn st_dtype(t: &Tensor) -> Option<safetensors::Dtype> {
    match t.dtype() {
        DType::F32 => Some(safetensors::Dtype::F32),
        DType::F64 => Some(safetensors::Dtype::F64),
        _ => None,
    }
}

fn tensor_bytes(t: &Tensor) -> candle_core::Result<Vec<u8>> {
    let flat = t.flatten_all()?;
    Ok(match t.dtype() {
        DType::F64 => flat.to_vec1::<f64>()?.iter().flat_map(|v| v.to_le_bytes()).collect(),
        _ => flat.to_dtype(DType::F32)?.to_vec1::<f32>()?.iter().flat_map(|v| v.to_le_bytes()).collect(),
    })
}

impl Checkpoint {
    /// Writes the checkpoint to `path` atomically.
    pub fn save(&self, path: &Path) -> Result<()> {
        let n = self.meta.params.len();
        if [self.weights.len(), self.exp_avg.len(), self.exp_avg_sq.len(), self.accum.len()].iter().any(|&l| l != n) {
            return Err(TrainError::ckpt(path, "tensor lists do not match the parameter list"));
        }
        let mut owned: Vec<(String, TensorBytes)> = Vec::with_capacity(4 * n);
        let mut push = |name: String, t: &Tensor| -> Result<()> {
            let dtype = st_dtype(t).ok_or_else(|| TrainError::ckpt(path, format!("{name}: dtype {:?}", t.dtype())))?;
            owned.push((name, TensorBytes { dtype, shape: t.dims().to_vec(), bytes: tensor_bytes(t)? }));
            Ok(())
        };
        for (k, name) in self.meta.params.iter().enumerate() {
            push(name.clone(), &self.weights[k])?;
            push(format!("optim.exp_avg.{name}"), &self.exp_avg[k])?;
            push(format!("optim.exp_avg_sq.{name}"), &self.exp_avg_sq[k])?;
            if let Some(a) = &self.accum[k] {
                push(format!("accum.{name}"), a)?;
            }
        }
        // The layout safetensors itself would choose, with the metadata in sorted order: the same
        // checkpoint is the same bytes.
        sort_for_alignment(&mut owned);
        let meta_json = serde_json::to_string(&self.meta).map_err(|e| TrainError::ckpt(path, e.to_string()))?;
        let header = BTreeMap::from([
            ("format".to_string(), CHECKPOINT_FORMAT.to_string()),
            ("format_version".to_string(), CHECKPOINT_VERSION.to_string()),
            (META_KEY.to_string(), meta_json),
        ]);
        let bytes = safetensors_bytes(&owned, &header);
        crate::atomic::write_atomic(path, &bytes).map_err(|e| TrainError::io(path, e))?;
        // After the checkpoint: a kill in between leaves the previous totals, an undercount.
        let timing = CheckpointTiming { step: self.meta.step, wall_s: self.meta.wall_s, cpu_s: self.meta.cpu_s };
        let tpath = timing_path(path);
        let json = serde_json::to_vec_pretty(&timing).map_err(|e| TrainError::ckpt(&tpath, e.to_string()))?;
        crate::atomic::write_atomic(&tpath, &json).map_err(|e| TrainError::io(&tpath, e))
    }

    /// Reads a checkpoint (weights, optimiser state, metadata) onto `device`.
    pub fn load(path: &Path, device: &Device) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(|e| TrainError::io(path, e))?;
        let meta = read_meta_and_timing(&bytes, path)?;
        crate::tensor_file::verify_checksum(&bytes).map_err(|e| TrainError::ckpt(path, e))?;
        let st = safetensors::SafeTensors::deserialize(&bytes).map_err(|e| TrainError::ckpt(path, e.to_string()))?;
        let get = |name: &str| -> Result<Option<Tensor>> {
            match st.tensor(name) {
                Ok(v) => {
                    let dt = match v.dtype() {
                        safetensors::Dtype::F32 => DType::F32,
                        safetensors::Dtype::F64 => DType::F64,
                        other => return Err(TrainError::ckpt(path, format!("tensor {name}: dtype {other:?}"))),
                    };
                    Ok(Some(Tensor::from_raw_buffer(v.data(), dt, v.shape(), device)?))
                }
                Err(safetensors::SafeTensorError::TensorNotFound(_)) => Ok(None),
                Err(e) => Err(TrainError::ckpt(path, format!("tensor {name}: {e}"))),
            }
        };
        let need = |name: String| -> Result<Tensor> {
            get(&name)?.ok_or_else(|| TrainError::ckpt(path, format!("tensor {name:?} is missing")))
        };
        let mut ck =
            Checkpoint { meta: meta.clone(), weights: vec![], exp_avg: vec![], exp_avg_sq: vec![], accum: vec![] };
        for name in &meta.params {
            let w = need(name.clone())?;
            for (what, t) in [
                ("exp_avg", need(format!("optim.exp_avg.{name}"))?),
                ("exp_avg_sq", need(format!("optim.exp_avg_sq.{name}"))?),
            ] {
                if t.dims() != w.dims() {
                    return Err(TrainError::ckpt(
                        path,
                        format!("optim.{what}.{name}: shape {:?}, weight {:?}", t.dims(), w.dims()),
                    ));
                }
                if what == "exp_avg" {
                    ck.exp_avg.push(t);
                } else {
                    ck.exp_avg_sq.push(t);
                }
            }
            ck.accum.push(get(&format!("accum.{name}"))?);
            ck.weights.push(w);
        }
        if meta.adam_steps.len() != meta.params.len() {
            return Err(TrainError::ckpt(path, "adam_steps and params differ in length"));
        }
        Ok(ck)
    }
}

/// Time totals of the training behind a checkpoint, in its sidecar.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CheckpointTiming {
    /// Adam steps of the checkpoint the totals were written with.
    pub step: u64,
    /// Training wall time so far (all sessions), seconds.
    pub wall_s: f64,
    /// Process CPU time of training so far (all sessions), seconds.
    pub cpu_s: f64,
}

/// The timing sidecar of a checkpoint: `.<file name>.timing.json` in its folder (hidden, so the
/// pipeline's output hashes leave it out).
pub fn timing_path(checkpoint: &Path) -> std::path::PathBuf {
    let name = checkpoint.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    checkpoint.with_file_name(format!(".{name}.timing.json"))
}

/// The sidecar's totals; `None` when it is missing or unreadable (the totals then start from the
/// checkpoint's own metadata, zero for current files).
pub fn read_timing(checkpoint: &Path) -> Option<CheckpointTiming> {
    let bytes = std::fs::read(timing_path(checkpoint)).ok()?;
    serde_json::from_slice(&bytes).ok()
}

/// Reads only the metadata of a checkpoint file's bytes.
fn read_meta(bytes: &[u8], path: &Path) -> Result<CheckpointMeta> {
    let (_, md) = safetensors::SafeTensors::read_metadata(bytes).map_err(|e| TrainError::ckpt(path, e.to_string()))?;
    let header =
        md.metadata().as_ref().ok_or_else(|| TrainError::ckpt(path, "no metadata (not a neuromorph checkpoint)"))?;
    match header.get("format").map(String::as_str) {
        Some(CHECKPOINT_FORMAT) => {}
        other => return Err(TrainError::ckpt(path, format!("format {other:?}, expected {CHECKPOINT_FORMAT:?}"))),
    }
    let version = header.get("format_version").and_then(|v| v.parse::<u32>().ok());
    if version != Some(CHECKPOINT_VERSION) {
        return Err(TrainError::ckpt(
            path,
            format!("format version {version:?}, this build reads {CHECKPOINT_VERSION}"),
        ));
    }
    let json =
        header.get(META_KEY).ok_or_else(|| TrainError::ckpt(path, format!("metadata key {META_KEY:?} missing")))?;
    serde_json::from_str(json).map_err(|e| TrainError::ckpt(path, format!("metadata: {e}")))
}

/// Reads the metadata of a checkpoint file without loading its tensors' values.
pub fn read_checkpoint_meta(path: &Path) -> Result<CheckpointMeta> {
    let bytes = std::fs::read(path).map_err(|e| TrainError::io(path, e))?;
    read_meta_and_timing(&bytes, path)
}

/// [`read_meta`], with the time totals of the sidecar where there is one.
fn read_meta_and_timing(bytes: &[u8], path: &Path) -> Result<CheckpointMeta> {
    let mut meta = read_meta(bytes, path)?;
    if let Some(t) = read_timing(path) {
        (meta.wall_s, meta.cpu_s) = (t.wall_s, t.cpu_s);
    }
    Ok(meta)
}

/// A trained model ready for inference.
pub struct LoadedModel {
    /// The network.
    pub model: NeuroMorph,
    /// Its variables.
    pub varmap: VarMap,
    /// The checkpoint's metadata.
    pub meta: CheckpointMeta,
}

/// Loads the weights of a checkpoint into a fresh model on `device` (f32).
pub fn load_model(path: &Path, device: &Device) -> Result<LoadedModel> {
    let ck = Checkpoint::load(path, device)?;
    let (varmap, model) = NeuroMorph::init(ck.meta.model.clone(), 0, DType::F32, device)?;
    set_vars(&varmap, &ck.meta.params, &ck.weights, path)?;
    Ok(LoadedModel { model, varmap, meta: ck.meta })
}

/// The variables of `varmap` sorted by name (the optimiser and checkpoint order).
pub fn sorted_vars(varmap: &VarMap) -> Result<Vec<(String, candle_core::Var)>> {
    let data = varmap.data().lock().map_err(|_| TrainError::Config("parameter map lock poisoned".into()))?;
    let mut v: Vec<(String, candle_core::Var)> = data.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    Ok(v)
}

/// Sets every variable of `varmap` from `(names, values)`; the name sets must be equal.
pub fn set_vars(varmap: &VarMap, names: &[String], values: &[Tensor], path: &Path) -> Result<()> {
    let vars = sorted_vars(varmap)?;
    let have: Vec<&String> = vars.iter().map(|(n, _)| n).collect();
    let want: Vec<&String> = names.iter().collect();
    if have != want {
        let missing: Vec<_> = have.iter().filter(|n| !names.contains(n)).take(3).collect();
        let extra: Vec<_> = want.iter().filter(|n| !have.contains(n)).take(3).collect();
        return Err(TrainError::ckpt(
            path,
            format!("parameters do not match the model: missing {missing:?}, unexpected {extra:?}"),
        ));
    }
    for ((name, var), t) in vars.iter().zip(values) {
        if var.dims() != t.dims() {
            return Err(TrainError::ckpt(path, format!("{name}: shape {:?}, model {:?}", t.dims(), var.dims())));
        }
        var.set(&t.to_dtype(var.dtype())?)?;
    }
    Ok(())
}

//! A whole training job as the pipeline's `train` stage and `neuromorph train` describe it: where
//! the shapes are, a preset with optional overrides, and optional interpolation frames written
//! after training. Resolved against a seed into a [`PreprocessConfig`] and a [`TrainConfig`].

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use candle_core::Device;
use serde::{Deserialize, Serialize};

use crate::mesh::io::{write_mesh, MeshFormat};
use crate::preprocess::{PreprocessConfig, RemeshConfig};

use super::collection::{list_shape_files, load_shapes};
use super::dataset::{DatasetConfig, PairDataset, TrainShape};
use super::error::{Result, TrainError};
use super::preset::Preset;
use super::schedule::{LrSchedule, Schedule};
use super::trainer::{
    InitWeights, ResumePolicy, RunControl, TrainConfig, TrainOutcome, Trainable, Trainer, INTERPOLATOR_NEEDS_INIT,
};
use super::val_error::{as_prepared, ShapeTruth, ValErrorSet, ValTruthSpec};

fn default_out() -> PathBuf {
    PathBuf::from("train")
}

/// Interpolation frames written after training, for the first `pairs` validation pairs
/// (training pairs when there are fewer than two validation shapes), X ≠ Y.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FramesSpec {
    /// Number of pairs.
    pub pairs: usize,
    /// Times in [0, 1].
    pub t: Vec<f64>,
    /// Mesh format of the frames (`ply`, `obj`, `off`).
    #[serde(default = "default_format")]
    pub format: MeshFormat,
}

fn default_format() -> MeshFormat {
    MeshFormat::Ply
}

/// A training job. Every `Option` left out takes the preset's value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainJobSpec {
    /// Stage name (pipeline only; default `train`).
    #[serde(default)]
    pub name: Option<String>,
    /// Output folder: checkpoints, `train_log.csv`, `frames/` (default `train`).
    #[serde(default = "default_out")]
    pub out: PathBuf,
    /// Preset supplying every default.
    #[serde(default = "default_preset")]
    pub preset: Preset,
    /// Folder of artifacts (`*.safetensors`) or meshes for training.
    pub data: PathBuf,
    /// Positions `[a, b)` of the sorted files to train on.
    #[serde(default)]
    pub range: Option<[usize; 2]>,
    /// Folder of validation shapes (default: none).
    #[serde(default)]
    pub val_data: Option<PathBuf>,
    /// Positions `[a, b)` of the validation files.
    #[serde(default)]
    pub val_range: Option<[usize; 2]>,
    /// Sub-mesh resolution when meshes are preprocessed (and for inference).
    #[serde(default)]
    pub resolution: Option<usize>,
    /// Remeshings per shape.
    #[serde(default)]
    pub remesh_count: Option<usize>,
    /// Smallest remeshing resolution.
    #[serde(default)]
    pub remesh_min: Option<usize>,
    /// Epochs.
    #[serde(default)]
    pub epochs: Option<u64>,
    /// Random pairs per epoch.
    #[serde(default)]
    pub pairs_per_epoch: Option<usize>,
    /// Pairs summed per Adam step.
    #[serde(default)]
    pub pairs_per_step: Option<usize>,
    /// Learning rate.
    #[serde(default)]
    pub lr: Option<f64>,
    /// Warm-up and cosine decay of the learning rate.
    #[serde(default)]
    pub lr_schedule: Option<LrSchedule>,
    /// Hidden width H.
    #[serde(default)]
    pub hidden: Option<usize>,
    /// Validation cadence (epochs).
    #[serde(default)]
    pub validate_every: Option<u64>,
    /// Validation pairs.
    #[serde(default)]
    pub val_pairs: Option<usize>,
    /// Ground truth of the validation meshes: with it, every validation also measures the mean
    /// geodesic error of the hard correspondences (`val_error` in the log; `val_error.rs`).
    #[serde(default)]
    pub val_truth: Option<ValTruthSpec>,
    /// Pairs of distinct validation shapes the test error is measured on (default 20).
    #[serde(default)]
    pub val_error_pairs: Option<usize>,
    /// Points per pair of the test error, evenly strided over the sub-mesh (default 1000).
    #[serde(default)]
    pub val_error_points: Option<usize>,
    /// Checkpoint cadence (epochs).
    #[serde(default)]
    pub checkpoint_every: Option<u64>,
    /// Checkpoint cadence (steps).
    #[serde(default)]
    pub checkpoint_every_steps: Option<u64>,
    /// The schedule table.
    #[serde(default)]
    pub schedule: Option<Schedule>,
    /// Pairing and augmentation (self-pairs, remeshing, rotation, up-axis).
    #[serde(default)]
    pub dataset: Option<DatasetConfig>,
    /// Stop this session after this many minutes (a checkpoint is written; the next run resumes).
    #[serde(default)]
    pub max_minutes: Option<f64>,
    /// Pairs of a step trained side by side (default: twice the thread count, at most 4). The weights
    /// are the same bytes for any value (`TrainConfig::concurrent_pairs`); not in the cache key.
    #[serde(default)]
    pub concurrent_pairs: Option<usize>,
    /// Fine-tuning: start from this checkpoint's weights (a fresh optimiser and schedule; the
    /// model widths must match). In a pipeline, a path like any other input (an earlier run's
    /// `train/ckpt_last.safetensors`); its bytes enter the trajectory hash and the cache key.
    #[serde(default)]
    pub init: Option<PathBuf>,
    /// What the optimiser updates: `all` (default) or `interpolator` (Ψ only, on the fixed
    /// matcher of `init`).
    #[serde(default)]
    pub trainable: Option<Trainable>,
    /// Frames to write after training.
    #[serde(default)]
    pub frames: Option<FramesSpec>,
}

fn default_preset() -> Preset {
    Preset::Cpu
}

/// A resolved job.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedJob {
    /// Preprocessing of mesh inputs.
    pub preprocess: PreprocessConfig,
    /// Training.
    pub train: TrainConfig,
}

impl TrainJobSpec {
    /// A job on `data` with the preset's settings.
    pub fn new(data: PathBuf, preset: Preset) -> Self {
        Self {
            name: None,
            out: default_out(),
            preset,
            data,
            range: None,
            val_data: None,
            val_range: None,
            resolution: None,
            remesh_count: None,
            remesh_min: None,
            epochs: None,
            pairs_per_epoch: None,
            pairs_per_step: None,
            lr: None,
            lr_schedule: None,
            hidden: None,
            validate_every: None,
            val_pairs: None,
            val_truth: None,
            val_error_pairs: None,
            val_error_points: None,
            checkpoint_every: None,
            checkpoint_every_steps: None,
            schedule: None,
            dataset: None,
            max_minutes: None,
            concurrent_pairs: None,
            init: None,
            trainable: None,
            frames: None,
        }
    }

    /// The folder of the validation ground truth's template files, if any.
    pub fn val_truth_dir(&self) -> Option<&Path> {
        match &self.val_truth {
            Some(ValTruthSpec::Template { dir, .. }) => Some(dir),
            _ => None,
        }
    }

    /// The spec with the ground truth's folder and the `init` checkpoint resolved by `resolve`
    /// (the data folders are passed to [`run_job`] resolved already).
    pub fn with_resolved_paths(&self, resolve: impl Fn(&Path) -> PathBuf) -> Self {
        let mut s = self.clone();
        if let Some(ValTruthSpec::Template { dir, .. }) = &mut s.val_truth {
            *dir = resolve(dir);
        }
        if let Some(init) = &mut s.init {
            *init = resolve(init);
        }
        s
    }

    /// Preset values with the overrides applied, seeded by `seed`; validated.
    pub fn resolve(&self, seed: u64) -> Result<ResolvedJob> {
        let p = self.preset.values();
        let mut t = p.train;
        t.seed = seed;
        macro_rules! set {
            ($field:ident) => {
                if let Some(v) = self.$field.clone() {
                    t.$field = v;
                }
            };
        }
        set!(epochs);
        set!(pairs_per_step);
        set!(lr);
        set!(lr_schedule);
        set!(validate_every);
        set!(checkpoint_every);
        set!(checkpoint_every_steps);
        set!(schedule);
        set!(dataset);
        if self.pairs_per_epoch.is_some() {
            t.pairs_per_epoch = self.pairs_per_epoch;
        }
        if self.val_pairs.is_some() {
            t.val_pairs = self.val_pairs;
        }
        if self.concurrent_pairs.is_some() {
            t.concurrent_pairs = self.concurrent_pairs;
        }
        if let Some(h) = self.hidden {
            t.model.hidden = h;
        }
        if let Some(tr) = self.trainable {
            t.trainable = tr;
        }
        t.validate()?;
        // `init` is read (and its digest taken) only when the job runs: check its presence here.
        if t.trainable == Trainable::Interpolator && self.init.is_none() {
            return Err(TrainError::Config(INTERPOLATOR_NEEDS_INIT.into()));
        }
        let preprocess = PreprocessConfig {
            target_vertices: self.resolution.unwrap_or(p.resolution),
            remeshings: RemeshConfig {
                count: self.remesh_count.unwrap_or(p.remesh_count),
                r_min: self.remesh_min.unwrap_or(p.remesh_min),
                r_max: p.remesh_max,
            },
            seed,
            ..PreprocessConfig::default()
        };
        preprocess.validate().map_err(TrainError::Config)?;
        if let Some(f) = &self.frames {
            if f.t.iter().any(|t| !t.is_finite()) {
                return Err(TrainError::Config(format!("frames: times {:?} must be finite", f.t)));
            }
        }
        if let Some(m) = self.max_minutes {
            if !(m.is_finite() && m > 0.0) {
                return Err(TrainError::Config(format!("max_minutes = {m} (need > 0)")));
            }
        }
        Ok(ResolvedJob { preprocess, train: t })
    }
}

/// What a finished (or stopped) job reports.
#[derive(Debug, Clone, Serialize)]
pub struct JobReport {
    /// The trainer's outcome.
    pub outcome: TrainOutcome,
    /// Training and validation shape counts.
    pub shapes: (usize, usize),
    /// Frame files written.
    pub frames: Vec<PathBuf>,
    /// Training pairs per second of this session.
    pub pairs_per_s: f64,
}

/// Where and how a job runs: the spec's folders resolved, the output folder, the device.
#[derive(Debug, Clone, Copy)]
pub struct JobRun<'a> {
    /// The seed of every random choice.
    pub seed: u64,
    /// The spec's `data` folder, resolved.
    pub data: &'a Path,
    /// The spec's `val_data` folder, resolved.
    pub val_data: Option<&'a Path>,
    /// Checkpoints, log and frames go here.
    pub out_dir: &'a Path,
    /// Tensor device.
    pub device: &'a Device,
    /// Draw a progress bar on stderr.
    pub progress: bool,
    /// Start over even when `out_dir` holds a checkpoint of the same run.
    pub fresh: bool,
    /// When set (Ctrl-C), training writes a checkpoint and returns.
    pub stop: &'a AtomicBool,
}

/// Loads the data, trains into `run.out_dir` (resuming a compatible checkpoint unless
/// `run.fresh`), and writes the frames.
pub fn run_job(spec: &TrainJobSpec, run: &JobRun<'_>) -> Result<JobReport> {
    let mut job = spec.resolve(run.seed)?;
    job.train.init = spec.init.as_deref().map(InitWeights::of).transpose()?;
    let range = spec.range.map(|[a, b]| (a, b));
    let train_shapes = load_shapes(&list_shape_files(run.data, range)?, &job.preprocess)?;
    let val_files = match run.val_data {
        Some(v) => Some(list_shape_files(v, spec.val_range.map(|[a, b]| (a, b)))?),
        None => None,
    };
    let val_shapes = val_files.as_deref().map(|f| load_shapes(f, &job.preprocess)).transpose()?;
    let counts = (train_shapes.len(), val_shapes.as_ref().map_or(0, Vec::len));
    tracing::info!("training on {} shapes, validating on {}", counts.0, counts.1);
    let ds = job.train.dataset.clone();
    let train = PairDataset::new(train_shapes, ds.clone(), run.seed, "train")?;
    let val = val_shapes.map(|s| PairDataset::new(s, ds, run.seed, "val")).transpose()?;
    let policy = if run.fresh { ResumePolicy::Never } else { ResumePolicy::Auto };
    let resolution = Some(job.preprocess.target_vertices);
    // The trainer owns the data sets (every shape's distance matrix): the frames and the test
    // error read them back from it.
    let mut trainer = Trainer::new(job.train, train, val, run.out_dir, run.device, resolution, policy)?;
    if let Some(truth) = &spec.val_truth {
        let (Some(val), Some(files)) = (trainer.val_set(), &val_files) else {
            return Err(TrainError::Config("val_truth needs validation data (val_data)".into()));
        };
        let truths = load_truths(files, val.shapes(), truth)?;
        let pairs = spec.val_error_pairs.unwrap_or(DEFAULT_VAL_ERROR_PAIRS);
        let points = spec.val_error_points.unwrap_or(DEFAULT_VAL_ERROR_POINTS);
        let set = ValErrorSet::new(val, truths, pairs, points)?;
        trainer.set_val_error(set);
    }
    let ctl = RunControl {
        stop: run.stop,
        max_pairs: None,
        max_duration: spec.max_minutes.map(|m| Duration::from_secs_f64(m * 60.0)),
        progress: run.progress,
    };
    let outcome = trainer.run(&ctl)?;
    let mut frames = Vec::new();
    if let (Some(f), None) = (&spec.frames, outcome.stopped) {
        let set = trainer.val_set().filter(|v| v.shapes().len() >= 2).unwrap_or(trainer.train_set());
        frames = write_frames(&trainer, set.shapes(), f, &run.out_dir.join("frames"), run.device)?;
    }
    let pairs_per_s =
        if outcome.session_train_s > 0.0 { outcome.session_pairs as f64 / outcome.session_train_s } else { 0.0 };
    Ok(JobReport { outcome, shapes: counts, frames, pairs_per_s })
}

/// Test-error pairs when `val_error_pairs` is not given.
pub const DEFAULT_VAL_ERROR_PAIRS: usize = 20;
/// Test-error points per pair when `val_error_points` is not given.
pub const DEFAULT_VAL_ERROR_POINTS: usize = 1000;

/// The ground truth of every validation shape (`files[i]` gave `shapes[i]`); needs mesh files,
/// whose vertices the template files index.
fn load_truths(files: &[PathBuf], shapes: &[TrainShape], spec: &ValTruthSpec) -> Result<Vec<ShapeTruth>> {
    use rayon::prelude::*;
    files
        .par_iter()
        .zip(shapes)
        .map(|(f, s)| {
            if MeshFormat::from_path(f).is_none() {
                return Err(TrainError::Dataset(format!(
                    "{}: val_truth needs the validation meshes (.off/.obj/.ply), not preprocessing artifacts",
                    f.display()
                )));
            }
            ShapeTruth::load(f, &s.samples, &s.sub, spec).map_err(|e| e.in_file(f))
        })
        .collect()
}

/// Writes `spec.pairs` interpolation sequences between distinct shapes of `shapes` (pairs in the
/// official order, self-pairs skipped) as `dir/<X>_to_<Y>/t<time>.<format>` on X's sub-mesh
/// (normalised coordinates).
fn write_frames(
    trainer: &Trainer,
    shapes: &[TrainShape],
    spec: &FramesSpec,
    dir: &Path,
    device: &Device,
) -> Result<Vec<PathBuf>> {
    let n = shapes.len();
    let pairs = (0..n * n).map(|k| (k / n, k % n)).filter(|(i, j)| i != j).take(spec.pairs);
    let mut written = Vec::new();
    for (i, j) in pairs {
        let (x, y) = (as_prepared(&shapes[i]), as_prepared(&shapes[j]));
        let pred = crate::infer::predict(trainer.model(), &x, &y, device).map_err(infer_err)?;
        let meshes = crate::infer::frames(trainer.model(), &x, &pred, &spec.t, crate::infer::FrameSpace::Normalized)
            .map_err(infer_err)?;
        let sub = dir.join(format!("{}_to_{}", x.name, y.name));
        for (t, m) in spec.t.iter().zip(&meshes) {
            let path = sub.join(format!("t{t:.3}.{}", spec.format.extension()));
            write_mesh(&path, m).map_err(|e| TrainError::dataset("", e))?;
            written.push(path);
        }
    }
    Ok(written)
}

fn infer_err(e: crate::infer::InferError) -> TrainError {
    TrainError::dataset("frames", e)
}

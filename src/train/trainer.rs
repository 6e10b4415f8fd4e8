//! The training loop (spec §5): Adam (torch-exact, lr 1e-4, no weight decay), gradients summed
//! over `pairs_per_step` pairs (the official 16: a step when (i+1) mod 16 = 0 and once more at
//! the end of the epoch), the epoch schedule, validation every k epochs, checkpoints, and exact
//! resume at any pair.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{Optimizer, VarMap};
use serde::{Deserialize, Serialize};

use crate::model::loss::{neuromorph_loss, LossConfig, LossInputs, N_NORMALIZE};
use crate::model::optim::{Adam, AdamState, ParamsAdam};
use crate::model::{NeuroMorph, NeuroMorphConfig};

use super::checkpoint::{set_vars, sorted_vars, Checkpoint, CheckpointMeta, CHECKPOINT_VERSION};
use super::dataset::{DatasetConfig, PairDataset, PairSample};
use super::error::{Result, TrainError};
use super::log::{LogKind, LogRow, TrainLog};
use super::loss_terms::LossTerms;
use super::rng::DERIVATION;
use super::schedule::{LrSchedule, Phase, Schedule};
use super::val_error::{ValError, ValErrorSet};

/// File name of the latest checkpoint in the output folder.
pub const LAST_CHECKPOINT: &str = "ckpt_last.safetensors";
/// File name of the training log in the output folder.
pub const LOG_FILE: &str = "train_log.csv";

/// Training hyper-parameters. `Default` is the official FAUST run (600 epochs of all pairs,
/// 16 pairs a step, lr 1e-4, the official schedule, validation and checkpoints every 10 epochs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Network hyper-parameters.
    pub model: NeuroMorphConfig,
    /// Number of epochs.
    pub epochs: u64,
    /// Pairs whose gradients are summed per Adam step (official 16).
    pub pairs_per_step: usize,
    /// Pairs per epoch: a random subset of this size per epoch (`None`: all pairs).
    pub pairs_per_epoch: Option<usize>,
    /// Adam learning rate (the peak, with a learning-rate schedule).
    pub lr: f64,
    /// Warm-up and decay of the learning rate over the run (default: constant, the official).
    pub lr_schedule: LrSchedule,
    /// Time steps and λ_geo by epoch.
    pub schedule: Schedule,
    /// Validate every this many epochs (after epochs e with (e+1) mod k = 0; 0 = never).
    pub validate_every: u64,
    /// Validation pairs (a fixed random subset; `None`: all).
    pub val_pairs: Option<usize>,
    /// Checkpoint every this many epochs (0 = only at the end and on interruption).
    pub checkpoint_every: u64,
    /// Also checkpoint every this many Adam steps (0 = off).
    pub checkpoint_every_steps: u64,
    /// Keep `ckpt_ep{e}.safetensors` of every epoch checkpoint besides `ckpt_last`.
    pub keep_epoch_checkpoints: bool,
    /// Pair formation and augmentation.
    pub dataset: DatasetConfig,
    /// n_normalize of the alignment loss (official 201).
    pub n_normalize: f64,
    /// The seed of every random choice (initial weights, orders, draws).
    pub seed: u64,
    /// Pairs of one Adam step whose forward and backward passes run side by side (`None`: twice
    /// the thread count, at most 4 and at most `pairs_per_step`, on a CPU; 1 on a GPU). Their
    /// gradients are summed in pair order, so the weights are the same bytes for any value: it
    /// only trades memory (one pair's graph per concurrent pair) for the cores that one pair's
    /// single-threaded tensor ops leave idle. Not part of the trajectory hash.
    pub concurrent_pairs: Option<usize>,
    /// Start from the weights of this checkpoint instead of the seeded initialisation
    /// (fine-tuning; the model widths must match). A fresh optimiser, schedule and epoch count.
    pub init: Option<InitWeights>,
    /// Which network the optimiser updates (default both).
    pub trainable: Trainable,
}

/// The starting weights of a fine-tuning run: a checkpoint file and the blake3 of its bytes (what
/// enters the trajectory hash, so a changed file is another run and the path is not).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitWeights {
    /// The checkpoint.
    pub checkpoint: PathBuf,
    /// blake3 of the checkpoint's bytes (hex).
    pub digest: String,
}

impl InitWeights {
    /// Reads `checkpoint` to take its digest.
    pub fn of(checkpoint: &Path) -> Result<Self> {
        let bytes = std::fs::read(checkpoint).map_err(|e| TrainError::io(checkpoint, e))?;
        Ok(Self { checkpoint: checkpoint.to_path_buf(), digest: blake3::hash(&bytes).to_hex().to_string() })
    }
}

/// Why a `trainable = "interpolator"` run without `init` is refused.
pub const INTERPOLATOR_NEEDS_INIT: &str = "trainable = \"interpolator\" needs init (the trained matcher to keep)";

/// The parameters a run trains.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Trainable {
    /// Φ and Ψ (the official).
    #[default]
    All,
    /// Ψ only: Φ's features are constants of the graph, so the correspondences stay exactly those
    /// of the starting weights, the geodesic loss (no gradient left) is skipped, and neither it
    /// nor Φ's backward pass is computed. For a longer interpolator phase on a trained matcher.
    Interpolator,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            model: NeuroMorphConfig::default(),
            epochs: 600,
            pairs_per_step: 16,
            pairs_per_epoch: None,
            lr: 1e-4,
            lr_schedule: LrSchedule::default(),
            schedule: Schedule::official_faust(),
            validate_every: 10,
            val_pairs: None,
            checkpoint_every: 10,
            checkpoint_every_steps: 0,
            keep_epoch_checkpoints: false,
            dataset: DatasetConfig::default(),
            n_normalize: N_NORMALIZE,
            seed: 0,
            concurrent_pairs: None,
            init: None,
            trainable: Trainable::All,
        }
    }
}

impl TrainConfig {
    /// Checks ranges.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(TrainError::Config(m));
        if self.epochs == 0 {
            return bad("epochs must be at least 1".into());
        }
        if self.pairs_per_step == 0 {
            return bad("pairs_per_step must be at least 1".into());
        }
        if self.pairs_per_epoch == Some(0) || self.val_pairs == Some(0) || self.concurrent_pairs == Some(0) {
            return bad("pairs_per_epoch, val_pairs and concurrent_pairs must be at least 1 when given".into());
        }
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return bad(format!("lr = {} (need > 0)", self.lr));
        }
        self.lr_schedule.validate().map_err(TrainError::Config)?;
        if self.model.hidden == 0 {
            return bad("model.hidden must be at least 1".into());
        }
        Ok(())
    }

    /// The learning rate of Adam step `step` (0-based) of a run of `total` steps.
    pub fn lr_at(&self, step: u64, total: u64) -> f64 {
        self.lr_schedule.factor(step, total) * self.lr
    }

    /// blake3 of everything that determines the sequence of weights: changing any of it makes a
    /// checkpoint unusable for resume. The number of epochs, validation and checkpoint cadence
    /// are left out (a run may be extended).
    pub fn trajectory_hash(&self, shape_names: &[String]) -> String {
        let mut v = serde_json::json!({
            "model": self.model, "pairs_per_step": self.pairs_per_step, "pairs_per_epoch": self.pairs_per_epoch,
            "lr": self.lr, "schedule": self.schedule, "dataset": self.dataset, "n_normalize": self.n_normalize,
            "seed": self.seed, "shapes": shape_names, "version": CHECKPOINT_VERSION,
        });
        // Only a non-constant learning rate enters the hash, so runs from before the option
        // existed keep their hash (and resume).
        if !self.lr_schedule.is_constant() {
            v["lr_schedule"] = serde_json::json!(self.lr_schedule);
        }
        if let Some(init) = &self.init {
            v["init"] = init.digest.clone().into();
        }
        if self.trainable != Trainable::All {
            v["trainable"] = serde_json::json!(self.trainable);
        }
        blake3::hash(v.to_string().as_bytes()).to_hex().to_string()
    }
}

/// Limits and controls of one training session.
#[derive(Debug, Clone, Copy)]
pub struct RunControl<'a> {
    /// Checked between pairs: when set, the trainer writes a checkpoint and returns.
    pub stop: &'a AtomicBool,
    /// Stop after this many training pairs in this session.
    pub max_pairs: Option<u64>,
    /// Stop after this much wall time in this session.
    pub max_duration: Option<Duration>,
    /// Draw a progress bar on stderr.
    pub progress: bool,
}

/// Why a session ended before the last epoch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// The stop flag (Ctrl-C).
    Interrupted,
    /// `max_pairs` reached.
    PairLimit,
    /// `max_duration` reached.
    TimeLimit,
}

/// The result of one training session.
#[derive(Debug, Clone, Serialize)]
pub struct TrainOutcome {
    /// `None` when all epochs are done.
    pub stopped: Option<StopReason>,
    /// Epoch in progress (= epochs when finished).
    pub epoch: u64,
    /// Adam steps so far.
    pub step: u64,
    /// Training pairs so far (all sessions).
    pub pairs_seen: u64,
    /// Training pairs of this session.
    pub session_pairs: u64,
    /// Wall time of this session's training pairs, seconds.
    pub session_train_s: f64,
    /// Latest validation loss.
    pub last_val_loss: Option<f64>,
    /// Latest test error (mean normalised geodesic error on the test-error pairs), if measured
    /// in this session.
    pub last_val_error: Option<f64>,
    /// Mean total loss of the latest step.
    pub last_train_loss: Option<f64>,
    /// Whether this session resumed a checkpoint.
    pub resumed: bool,
    /// The latest checkpoint.
    pub checkpoint: PathBuf,
}

/// What to do with an existing `ckpt_last` in the output folder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ResumePolicy {
    /// Resume it when it belongs to the same run (trajectory hash), else start over.
    Auto,
    /// Start over.
    Never,
    /// Resume it; fail when it is missing or belongs to another run.
    Require,
}

#[derive(Debug, Clone, Default)]
struct Position {
    epoch: u64,
    pos: usize,
    step: u64,
    pairs_seen: u64,
    accum_pairs: usize,
    accum_terms: LossTerms,
    wall_s: f64,
    cpu_s: f64,
    last_val: Option<f64>,
    last_val_error: Option<f64>,
}

/// A training run over a data set of pairs.
pub struct Trainer {
    cfg: TrainConfig,
    train: PairDataset,
    val: Option<PairDataset>,
    out_dir: PathBuf,
    device: Device,
    varmap: VarMap,
    model: NeuroMorph,
    names: Vec<String>,
    vars: Vec<Var>,
    adam: Adam,
    accum: Vec<Option<Tensor>>,
    at: Position,
    config_hash: String,
    resolution: Option<usize>,
    resumed: bool,
    val_error: Option<ValErrorSet>,
}

impl Trainer {
    /// A trainer writing to `out_dir` (checkpoints, log). `resolution` is recorded for inference.
    pub fn new(
        cfg: TrainConfig,
        train: PairDataset,
        val: Option<PairDataset>,
        out_dir: &Path,
        device: &Device,
        resolution: Option<usize>,
        resume: ResumePolicy,
    ) -> Result<Self> {
        cfg.validate()?;
        if cfg.trainable == Trainable::Interpolator && cfg.init.is_none() {
            return Err(TrainError::Config(INTERPOLATOR_NEEDS_INIT.into()));
        }
        std::fs::create_dir_all(out_dir).map_err(|e| TrainError::io(out_dir, e))?;
        let names_of = |d: &PairDataset| d.shapes().iter().map(|s| s.name.clone()).collect::<Vec<_>>();
        let config_hash = cfg.trajectory_hash(&names_of(&train));
        let (varmap, model) = NeuroMorph::init(cfg.model.clone(), cfg.seed, DType::F32, device)?;
        if let Some(init) = &cfg.init {
            let ck = Checkpoint::load(&init.checkpoint, device)?;
            if ck.meta.model != cfg.model {
                return Err(TrainError::ckpt(
                    &init.checkpoint,
                    format!("its model {:?} is not this run's {:?}", ck.meta.model, cfg.model),
                ));
            }
            set_vars(&varmap, &ck.meta.params, &ck.weights, &init.checkpoint)?;
        }
        let sorted = sorted_vars(&varmap)?;
        let names: Vec<String> = sorted.iter().map(|(n, _)| n.clone()).collect();
        let vars: Vec<Var> = sorted.into_iter().map(|(_, v)| v).collect();
        let params = ParamsAdam { lr: cfg.lr, ..ParamsAdam::default() };
        let adam = Adam::new(vars.clone(), params)?;
        let accum = vec![None; vars.len()];
        let mut t = Self {
            cfg,
            train,
            val,
            out_dir: out_dir.to_path_buf(),
            device: device.clone(),
            varmap,
            model,
            names,
            vars,
            adam,
            accum,
            at: Position::default(),
            config_hash,
            resolution,
            resumed: false,
            val_error: None,
        };
        let last = t.out_dir.join(LAST_CHECKPOINT);
        match resume {
            ResumePolicy::Never => {}
            ResumePolicy::Auto | ResumePolicy::Require if last.exists() => {
                let ck = match Checkpoint::load(&last, device) {
                    Ok(ck) => ck,
                    // A damaged checkpoint (truncated, corrupt, foreign) cannot be resumed: an
                    // automatic resume starts over, a required one fails.
                    Err(e @ TrainError::Checkpoint { .. }) if resume == ResumePolicy::Auto => {
                        tracing::warn!("{e}; starting over");
                        return Ok(t);
                    }
                    Err(e) => return Err(e),
                };
                if ck.meta.config_hash == t.config_hash {
                    t.restore(ck, &last)?;
                } else if resume == ResumePolicy::Require {
                    return Err(TrainError::ckpt(&last, "belongs to another run (configuration or shapes differ)"));
                } else {
                    tracing::warn!(
                        "{}: another run's checkpoint (configuration changed); starting over",
                        last.display()
                    );
                }
            }
            ResumePolicy::Require => return Err(TrainError::ckpt(&last, "no checkpoint to resume")),
            ResumePolicy::Auto => {}
        }
        Ok(t)
    }

    fn restore(&mut self, ck: Checkpoint, path: &Path) -> Result<()> {
        set_vars(&self.varmap, &ck.meta.params, &ck.weights, path)?;
        let state = ck
            .exp_avg
            .into_iter()
            .zip(ck.exp_avg_sq)
            .zip(&ck.meta.adam_steps)
            .map(|((m, v), &step)| AdamState { exp_avg: m, exp_avg_sq: v, step })
            .collect();
        self.adam.set_state(state)?;
        self.accum = ck.accum;
        let m = &ck.meta;
        self.at = Position {
            epoch: m.epoch,
            pos: m.pos_in_epoch,
            step: m.step,
            pairs_seen: m.pairs_seen,
            accum_pairs: m.accum_pairs,
            accum_terms: m.accum_terms,
            wall_s: m.wall_s,
            cpu_s: m.cpu_s,
            last_val: m.last_val_loss,
            last_val_error: None,
        };
        self.resumed = true;
        tracing::info!(
            "resumed {} at epoch {}, pair {} of the epoch, step {}",
            path.display(),
            m.epoch,
            m.pos_in_epoch,
            m.step
        );
        Ok(())
    }

    /// The model being trained.
    pub fn model(&self) -> &NeuroMorph {
        &self.model
    }

    /// The training pairs.
    pub fn train_set(&self) -> &PairDataset {
        &self.train
    }

    /// The validation pairs, if any.
    pub fn val_set(&self) -> Option<&PairDataset> {
        self.val.as_ref()
    }

    /// The parameters sorted by name, with their current values.
    pub fn parameters(&self) -> Vec<(String, Tensor)> {
        self.names.iter().cloned().zip(self.vars.iter().map(|v| v.as_tensor().clone())).collect()
    }

    /// The path of the latest checkpoint.
    pub fn last_checkpoint(&self) -> PathBuf {
        self.out_dir.join(LAST_CHECKPOINT)
    }

    /// Adam steps of the whole run (the end of the learning-rate schedule).
    fn total_steps(&self) -> u64 {
        let len = self.epoch_len() as u64;
        let per_epoch = len.div_ceil(self.cfg.pairs_per_step as u64);
        self.cfg.epochs.saturating_mul(per_epoch)
    }

    fn epoch_len(&self) -> usize {
        self.cfg.pairs_per_epoch.map_or(self.train.len(), |l| l.min(self.train.len()))
    }

    fn meta(&self) -> CheckpointMeta {
        let phase = self.cfg.schedule.at(self.at.epoch);
        CheckpointMeta {
            format_version: CHECKPOINT_VERSION,
            model: self.cfg.model.clone(),
            params: self.names.clone(),
            epoch: self.at.epoch,
            pos_in_epoch: self.at.pos,
            step: self.at.step,
            pairs_seen: self.at.pairs_seen,
            accum_pairs: self.at.accum_pairs,
            accum_terms: self.at.accum_terms,
            adam_steps: self.adam.state().iter().map(|s| s.step).collect(),
            seed: self.cfg.seed,
            rng: DERIVATION.into(),
            config_hash: self.config_hash.clone(),
            // How many pairs ran side by side is how the run was executed, not what it is.
            train_config: serde_json::to_value(TrainConfig { concurrent_pairs: None, ..self.cfg.clone() })
                .unwrap_or(serde_json::Value::Null),
            num_timesteps: phase.num_timesteps,
            lambda_geo: phase.lambda_geo,
            wall_s: self.at.wall_s,
            cpu_s: self.at.cpu_s,
            last_val_loss: self.at.last_val,
            finished: self.at.epoch >= self.cfg.epochs,
            resolution: self.resolution,
            code: crate::build_info::CODE_ID.into(),
        }
    }

    /// Writes `ckpt_last` (and, when `epoch_copy`, `ckpt_ep{e}` for the epoch just finished).
    pub fn save_checkpoint(&self, epoch_copy: Option<u64>) -> Result<PathBuf> {
        let state = self.adam.state();
        let ck = Checkpoint {
            meta: self.meta(),
            weights: self.vars.iter().map(|v| v.as_tensor().clone()).collect(),
            exp_avg: state.iter().map(|s| s.exp_avg.clone()).collect(),
            exp_avg_sq: state.iter().map(|s| s.exp_avg_sq.clone()).collect(),
            accum: self.accum.clone(),
        };
        let last = self.last_checkpoint();
        ck.save(&last)?;
        if let Some(e) = epoch_copy.filter(|_| self.cfg.keep_epoch_checkpoints) {
            ck.save(&self.out_dir.join(format!("ckpt_ep{e:04}.safetensors")))?;
        }
        Ok(last)
    }

    /// Forward pass and logged loss terms of one drawn pair.
    fn pair_loss(&self, sample: &PairSample, phase: Phase) -> Result<(Tensor, LossTerms)> {
        pair_loss(&self.model, sample, phase, self.cfg.n_normalize, self.cfg.trainable, &self.device)
    }

    /// Measures the test error on the validation pairs with ground truth at every validation
    /// (see [`ValErrorSet`]); the set must come from this trainer's validation data.
    pub fn set_val_error(&mut self, set: ValErrorSet) {
        self.val_error = Some(set);
    }

    /// The test error of the current weights, when a [`ValErrorSet`] is set.
    pub fn val_error(&self) -> Result<Option<ValError>> {
        match (&self.val_error, &self.val) {
            (Some(set), Some(val)) => Ok(Some(set.measure(&self.model, val, &self.device)?)),
            _ => Ok(None),
        }
    }

    /// Mean total loss over the validation pairs (a fixed subset, drawn once: epoch 0 draws),
    /// with the schedule phase of `epoch`.
    pub fn validate(&self, epoch: u64) -> Result<Option<f64>> {
        let Some(val) = &self.val else { return Ok(None) };
        let phase = self.cfg.schedule.at(epoch);
        let order = val.epoch_order(0, self.cfg.val_pairs);
        let loss = |k: usize| -> Result<f64> {
            let sample = val.draw(0, k)?;
            let (_, terms) = self.pair_loss(&sample, phase)?;
            check_finite(terms.total, epoch, &sample)?;
            Ok(terms.total)
        };
        // Pairs side by side as in training, summed in order (the same value as one by one).
        let mut sum = 0.0;
        for chunk in order.chunks(self.concurrent_pairs()) {
            use rayon::prelude::*;
            let losses: Vec<Result<f64>> = chunk.par_iter().map(|&k| loss(k)).collect();
            for l in losses {
                sum += l?;
            }
        }
        Ok(Some(sum / order.len() as f64))
    }

    /// Trains until the last epoch or a stop condition; always leaves a checkpoint behind.
    pub fn run(&mut self, ctl: &RunControl<'_>) -> Result<TrainOutcome> {
        let log_path = self.out_dir.join(LOG_FILE);
        let mut log = TrainLog::open(&log_path, self.resumed.then_some((self.at.step, self.at.epoch)))?;
        let epoch_len = self.epoch_len();
        let total_pairs = self.cfg.epochs.saturating_mul(epoch_len as u64);
        let done_pairs = (self.at.epoch * epoch_len as u64 + self.at.pos as u64).min(total_pairs);
        let bar = progress_bar(ctl.progress, total_pairs, done_pairs);
        let mut session = Session { start: Instant::now(), pairs: 0, train_s: 0.0, last_train_loss: None };
        let stopped = loop {
            if self.at.epoch >= self.cfg.epochs {
                break None;
            }
            if let Some(stop) = self.train_epoch(ctl, &mut session, &mut log, bar.as_ref())? {
                break Some(stop);
            }
            self.end_epoch(&mut log)?;
        };
        let checkpoint = self.save_checkpoint(None)?;
        if let Some(b) = bar {
            b.finish_and_clear();
        }
        let out = TrainOutcome {
            stopped,
            epoch: self.at.epoch,
            step: self.at.step,
            pairs_seen: self.at.pairs_seen,
            session_pairs: session.pairs,
            session_train_s: session.train_s,
            last_val_loss: self.at.last_val,
            last_val_error: self.at.last_val_error,
            last_train_loss: session.last_train_loss,
            resumed: self.resumed,
            checkpoint,
        };
        match stopped {
            Some(r) => tracing::info!(
                "stopped ({r:?}) at epoch {}, pair {} of the epoch; checkpoint {}",
                self.at.epoch,
                self.at.pos,
                out.checkpoint.display()
            ),
            None => tracing::info!("training finished: {} epochs, {} steps", self.at.epoch, self.at.step),
        }
        Ok(out)
    }

    /// The rest of the current epoch's pairs, or until a stop condition (returned).
    fn train_epoch(
        &mut self,
        ctl: &RunControl<'_>,
        session: &mut Session,
        log: &mut TrainLog,
        bar: Option<&indicatif::ProgressBar>,
    ) -> Result<Option<StopReason>> {
        let epoch = self.at.epoch;
        let phase = self.cfg.schedule.at(epoch);
        let order = self.train.epoch_order(epoch, self.cfg.pairs_per_epoch);
        let concurrent = self.concurrent_pairs();
        while self.at.pos < order.len() {
            if let Some(stop) = session.stop_reason(ctl) {
                return Ok(Some(stop));
            }
            // The pairs up to the next Adam step, `concurrent` at a time (never across a step:
            // the weights change there; never past the session's pair limit).
            let pos = self.at.pos;
            let step_end = ((pos / self.cfg.pairs_per_step + 1) * self.cfg.pairs_per_step).min(order.len());
            let room = ctl.max_pairs.map_or(usize::MAX, |m| m.saturating_sub(session.pairs) as usize);
            let chunk = &order[pos..(pos + concurrent.min(room)).min(step_end)];
            let t0 = Instant::now();
            let c0 = crate::runtime::process_cpu_seconds();
            let stepped = self.train_pairs(epoch, phase, chunk, order.len())?;
            session.pairs += chunk.len() as u64;
            let dt = t0.elapsed().as_secs_f64();
            session.train_s += dt;
            self.at.wall_s += dt;
            self.at.cpu_s += crate::runtime::process_cpu_seconds() - c0;
            if stepped {
                session.last_train_loss = Some(self.log_step(epoch, phase, log, bar)?);
            }
            if let Some(b) = bar {
                b.inc(chunk.len() as u64);
            }
        }
        Ok(None)
    }

    /// How many pairs of a step run side by side (see [`TrainConfig::concurrent_pairs`]).
    fn concurrent_pairs(&self) -> usize {
        // Two pairs per thread: on 2 threads 2 and 4 were as fast, 4 the steadier (benches/README.md,
        // "Training throughput"); four bounds the memory of the graphs held at once.
        let auto = if self.device.is_cpu() { (2 * rayon::current_num_threads()).min(4) } else { 1 };
        self.cfg.concurrent_pairs.unwrap_or(auto).clamp(1, self.cfg.pairs_per_step)
    }

    /// Forward and backward passes of the training pairs `pairs` (all of one Adam step, run side
    /// by side), their gradients added to the sum in pair order, and an Adam step when the step's
    /// pairs are complete (returns whether it stepped). The sum is the same as one pair after
    /// another: each pass only reads the weights, and the additions keep their order.
    fn train_pairs(&mut self, epoch: u64, phase: Phase, pairs: &[usize], epoch_len: usize) -> Result<bool> {
        let (model, train, device) = (&self.model, &self.train, &self.device);
        let (n_normalize, trainable) = (self.cfg.n_normalize, self.cfg.trainable);
        let pass = |pair: usize| -> Result<(LossTerms, candle_core::backprop::GradStore)> {
            let sample = train.draw(epoch, pair)?;
            let (loss, terms) = pair_loss(model, &sample, phase, n_normalize, trainable, device)?;
            check_finite(terms.total, epoch, &sample)?;
            Ok((terms, loss.backward()?))
        };
        let passes: Vec<Result<_>> = {
            use rayon::prelude::*;
            pairs.par_iter().map(|&p| pass(p)).collect()
        };
        let mut last = None;
        for result in passes {
            let (terms, grads) = result?;
            for (k, var) in self.vars.iter().enumerate() {
                if let Some(g) = grads.get(var.as_tensor()) {
                    self.accum[k] = Some(match self.accum[k].take() {
                        Some(a) => (a + g)?,
                        None => g.clone(),
                    });
                }
            }
            self.at.accum_terms.add(&terms);
            self.at.accum_pairs += 1;
            self.at.pos += 1;
            self.at.pairs_seen += 1;
            last = Some(grads);
        }
        let Some(mut grads) = last else { return Ok(false) };
        if !(self.at.pos.is_multiple_of(self.cfg.pairs_per_step) || self.at.pos == epoch_len) {
            return Ok(false);
        }
        for (k, var) in self.vars.iter().enumerate() {
            if let Some(a) = self.accum[k].take() {
                grads.insert(var.as_tensor(), a);
            }
        }
        self.adam.set_learning_rate(self.cfg.lr_at(self.at.step, self.total_steps()));
        self.adam.step(&grads)?;
        self.at.step += 1;
        Ok(true)
    }

    /// After an Adam step: logs the step's mean loss terms (returns the mean total), resets the
    /// sum, and writes the step checkpoint when one is due.
    fn log_step(
        &mut self,
        epoch: u64,
        phase: Phase,
        log: &mut TrainLog,
        bar: Option<&indicatif::ProgressBar>,
    ) -> Result<f64> {
        let m = self.at.accum_terms.mean_over(self.at.accum_pairs as f64);
        log.write(&LogRow {
            kind: LogKind::Train,
            step: self.at.step,
            epoch,
            pairs: self.at.pairs_seen,
            num_timesteps: phase.num_timesteps,
            lambda_geo: phase.lambda_geo,
            arap: Some(m.arap),
            reg: Some(m.reg),
            geo: Some(m.geo),
            total: Some(m.total),
            val_loss: None,
            val_error: None,
            val_error_005: None,
            wall_s: self.at.wall_s,
            cpu_s: self.at.cpu_s,
        })?;
        self.at.accum_pairs = 0;
        self.at.accum_terms = LossTerms::default();
        if let Some(b) = bar {
            b.set_message(format!(
                "ep {epoch} T{} arap {:.4} reg {:.4} geo {:.4}",
                phase.num_timesteps, m.arap, m.reg, m.geo
            ));
        }
        if self.cfg.checkpoint_every_steps > 0 && self.at.step.is_multiple_of(self.cfg.checkpoint_every_steps) {
            self.save_checkpoint(None)?;
        }
        Ok(m.total)
    }

    /// End of the epoch: validation when due, then the next epoch, then the epoch checkpoint.
    fn end_epoch(&mut self, log: &mut TrainLog) -> Result<()> {
        let epoch = self.at.epoch;
        let k = self.cfg.validate_every;
        if k > 0 && (epoch + 1).is_multiple_of(k) {
            self.validate_and_log(epoch, log)?;
        }
        self.at.epoch += 1;
        self.at.pos = 0;
        let c = self.cfg.checkpoint_every;
        if (c > 0 && (epoch + 1).is_multiple_of(c)) || self.at.epoch == self.cfg.epochs {
            self.save_checkpoint(Some(epoch))?;
        }
        Ok(())
    }

    /// Validation loss (and test error) of the current weights, logged as a `val` row.
    fn validate_and_log(&mut self, epoch: u64, log: &mut TrainLog) -> Result<()> {
        let Some(v) = self.validate(epoch)? else { return Ok(()) };
        let phase = self.cfg.schedule.at(epoch);
        let err = self.val_error()?;
        match err {
            Some(e) => tracing::info!(
                "epoch {epoch}: validation loss {v:.6}, test error {:.2} (×100), {:.1} % ≤ 0.05",
                100.0 * e.mean,
                100.0 * e.under_005
            ),
            None => tracing::info!("epoch {epoch}: validation loss {v:.6}"),
        }
        self.at.last_val = Some(v);
        self.at.last_val_error = err.map(|e| e.mean);
        log.write(&LogRow {
            kind: LogKind::Val,
            step: self.at.step,
            epoch,
            pairs: self.at.pairs_seen,
            num_timesteps: phase.num_timesteps,
            lambda_geo: phase.lambda_geo,
            arap: None,
            reg: None,
            geo: None,
            total: None,
            val_loss: Some(v),
            val_error: err.map(|e| e.mean),
            val_error_005: err.map(|e| e.under_005),
            wall_s: self.at.wall_s,
            cpu_s: self.at.cpu_s,
        })
    }
}

/// The counters of one training session (one call of [`Trainer::run`]).
struct Session {
    start: Instant,
    /// Training pairs of this session.
    pairs: u64,
    /// Wall time of those pairs, seconds.
    train_s: f64,
    /// Mean total loss of the latest step.
    last_train_loss: Option<f64>,
}

impl Session {
    /// Why the session must stop before the next pair, if it must.
    fn stop_reason(&self, ctl: &RunControl<'_>) -> Option<StopReason> {
        if ctl.stop.load(Ordering::SeqCst) {
            Some(StopReason::Interrupted)
        } else if ctl.max_pairs.is_some_and(|m| self.pairs >= m) {
            Some(StopReason::PairLimit)
        } else if ctl.max_duration.is_some_and(|d| self.start.elapsed() >= d) {
            Some(StopReason::TimeLimit)
        } else {
            None
        }
    }
}

/// Forward pass of `model` on a drawn pair and its loss: the total (in the autograd graph) and
/// the logged terms. With [`Trainable::Interpolator`] Φ's features are detached and the
/// geodesic term (a constant then) is left out.
pub fn pair_loss(
    model: &NeuroMorph,
    sample: &PairSample,
    phase: Phase,
    n_normalize: f64,
    trainable: Trainable,
    device: &Device,
) -> Result<(Tensor, LossTerms)> {
    let pt = sample.tensors(phase.num_timesteps, DType::F32, device)?;
    let out = match trainable {
        Trainable::All => model.forward(&pt.input)?,
        Trainable::Interpolator => model.forward_fixed_matcher(&pt.input)?,
    };
    let lambda_geo = if trainable == Trainable::Interpolator { 0.0 } else { phase.lambda_geo };
    let inputs = LossInputs {
        x: &pt.input.x.vert,
        y: &pt.input.y.vert,
        frames: &out.frames,
        pi_y: &out.pi_y,
        pi: &out.pi,
        pi_inv: &out.pi_inv,
        graph: &pt.arap,
        distances: pt.dist.as_ref().map(|(a, b)| (a, b)),
    };
    let lc = LossConfig { n_normalize, lambda_geo, lambda_arap: phase.lambda_arap };
    let terms = neuromorph_loss(&inputs, &lc)?;
    let [arap, reg, geo] = terms.logged()?;
    let total = terms.total.to_dtype(DType::F64)?.to_scalar::<f64>()?;
    Ok((terms.total, LossTerms { arap, reg, geo, total }))
}

/// A non-finite loss is an error naming the pair and its shapes.
fn check_finite(v: f64, epoch: u64, sample: &PairSample) -> Result<()> {
    if v.is_finite() {
        return Ok(());
    }
    Err(TrainError::NonFinite {
        value: v,
        epoch,
        pair: sample.pair,
        x: sample.x.name.clone(),
        y: sample.y.name.clone(),
    })
}

fn progress_bar(show: bool, total: u64, done: u64) -> Option<indicatif::ProgressBar> {
    if !show {
        return None;
    }
    let b = indicatif::ProgressBar::new(total);
    b.set_position(done);
    b.reset_eta();
    let style = indicatif::ProgressStyle::with_template(
        "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} pairs {per_sec} eta {eta} {msg}",
    )
    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar());
    b.set_style(style);
    b.set_draw_target(indicatif::ProgressDrawTarget::stderr());
    Some(b)
}

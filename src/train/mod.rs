//! Unsupervised training of NeuroMorph (spec §5): pairs of preprocessed shapes with random
//! remeshings and a shared rotation, gradients summed over 16 pairs per Adam step, the epoch
//! schedule of time steps and λ_geo, validation, checkpoints and exact resume.
//!
//! Reproducibility: every random choice derives from `(seed, epoch, pair index)` ([`rng`]), the
//! order of an epoch from `(seed, epoch)`, the initial weights from `seed`. A checkpoint stores
//! the weights, the Adam moments, the partial gradient sum of an unfinished step and the position
//! in the epoch, so a resumed run continues bit for bit (same thread count, same build).

pub mod adapt;
pub mod checkpoint;
pub mod collection;
pub mod dataset;
pub mod error;
pub mod job;
pub mod log;
pub mod loss_terms;
pub mod preset;
pub mod rng;
pub mod schedule;
pub mod trainer;
pub mod val_error;

pub use adapt::{adapt_sample, adapt_sample_without_distances, adapt_to_pair, AdaptConfig};
pub use checkpoint::{load_model, read_checkpoint_meta, Checkpoint, CheckpointMeta, LoadedModel, CHECKPOINT_FORMAT};
pub use dataset::{DatasetConfig, PairDataset, PairSample, ShapeSample, TrainShape};
pub use error::{Result, TrainError};
pub use log::LogKind;
pub use loss_terms::LossTerms;
pub use preset::Preset;
pub use schedule::{LrSchedule, Phase, Schedule};
pub use trainer::{
    InitWeights, ResumePolicy, RunControl, StopReason, TrainConfig, TrainOutcome, Trainable, Trainer, LAST_CHECKPOINT,
    LOG_FILE,
};
pub use val_error::{ShapeTruth, ValErrorSet, ValTruthSpec};

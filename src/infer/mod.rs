//! Inference with a trained model (spec §6): preprocess raw meshes on the fly at the model's
//! resolution, soft correspondence Π, hard correspondences in both directions, interpolation
//! frames at any times, and correspondences lifted to the full-resolution meshes (spec §7.1).

pub mod device;
pub mod error;
pub mod interpolate;
pub mod lift;
pub mod matching;
pub mod prepare;

pub use device::DeviceSpec;
pub use error::{InferError, Result};
pub use interpolate::{frames, FrameSpace};
pub use lift::{lift_x_to_y, lift_y_to_x, nearest_vertices};
pub use matching::{predict, write_point_map, Assignment, PairPrediction};
pub use prepare::{prepare_mesh, PreparedShape};

/// Sub-mesh resolution when neither the command nor the checkpoint gives one (the official 2000).
pub const DEFAULT_RESOLUTION: usize = 2000;

/// The sub-mesh resolution of inference: the one asked for, else the checkpoint's training
/// resolution, else [`DEFAULT_RESOLUTION`].
pub fn resolution(asked: Option<usize>, checkpoint: Option<usize>) -> usize {
    asked.or(checkpoint).unwrap_or(DEFAULT_RESOLUTION)
}

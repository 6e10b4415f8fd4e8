//! Inference with a trained model (spec §6): preprocess raw meshes on the fly at the model's
//! resolution, soft correspondence Π, hard correspondences in both directions, interpolation
//! frames at any times, and correspondences lifted to the full-resolution meshes (spec §7.1).

pub mod error;
pub mod interpolate;
pub mod lift;
pub mod matching;
pub mod prepare;

pub use error::{InferError, Result};
pub use interpolate::{frames, FrameSpace};
pub use lift::{lift_x_to_y, lift_y_to_x, nearest_vertices};
pub use matching::{predict, write_point_map, Assignment, PairPrediction};
pub use prepare::{prepare_mesh, PreparedShape};

/// Sub-mesh resolution when neither the command nor the checkpoint gives one (the official 2000).
pub const DEFAULT_RESOLUTION: usize = 2000;

/// The candle device named on the command line: `cpu` or `cuda` (GPU 0; needs the `cuda` cargo
/// feature, otherwise candle reports that it was built without CUDA).
pub fn device_from_name(name: &str) -> Result<candle_core::Device> {
    match name {
        "cpu" => Ok(candle_core::Device::Cpu),
        "cuda" => Ok(candle_core::Device::new_cuda(0)?),
        other => Err(InferError::Input(format!("unknown device {other:?} (cpu or cuda)"))),
    }
}

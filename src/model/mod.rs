//! The NeuroMorph network (spec §2–3) and its losses (spec §4), in candle. Depends only on `math` and candle.
//!
//! Device notes: every layer takes its tensors' device; the fused kernels in [`ops`] have CPU
//! implementations only, so on CUDA they return candle's "no cuda implementation" error.

pub mod block_input;
pub mod edgeconv_op;
mod edgeconv_sparse;
mod edgeconv_tiled;
pub mod edgeconv_weights;
mod fast_exp;
pub mod error;
pub mod gemm;
pub mod graph;
pub mod layers;
pub mod loss;
pub mod matcher;
pub mod network;
pub mod ops;
pub mod optim;
mod segmax_arg;
pub mod softmax;
mod split_k;

pub use error::{ModelError, Result};
pub use graph::MeshGraph;
pub use network::{timesteps, NeuroMorph, NeuroMorphConfig, PairInput, PairOutput, ShapeInput};

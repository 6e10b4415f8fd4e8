//! The NeuroMorph network (spec §2–3) and its losses (spec §4), in candle. Depends only on `math` and candle.
//!
//! The folder, highest layer first (each uses only what is listed after it):
//! - [`network`] (Φ, Π and Ψ of a pair) with [`config`] (hyper-parameters), [`layers`] (Linear,
//!   ResnetBlockFC, EdgeConv, ResnetECPos) and [`matcher`] (soft correspondence);
//! - [`loss`] (ARAP, alignment, geodesic) and [`optim`] (torch-exact Adam), for training;
//! - [`ops`]: the custom autograd ops of the fast path, one per file, each with its slow
//!   `*_reference` where there is one (the whole network's is `NeuroMorph::forward_reference`);
//! - [`kernels`]: what the ops run on plain slices (the one segment max, the tiled and sparse
//!   EdgeConv, the GEMM and split-K products, the softmax rows, the fast exp) and the unsafe
//!   code, each block with the reason it is sound;
//! - [`graph`] (the deduplicated mesh graph and its CSR) and [`error`].
//!
//! Device notes: every layer takes its tensors' device; the fused kernels have CPU
//! implementations only, so off the CPU the network runs its reference path.

#![deny(unsafe_op_in_unsafe_fn)]
#![warn(clippy::undocumented_unsafe_blocks, clippy::missing_safety_doc)]

pub mod config;
pub mod error;
pub mod graph;
pub mod kernels;
pub mod layers;
pub mod loss;
pub mod matcher;
pub mod network;
pub mod ops;
pub mod optim;

pub use config::NeuroMorphConfig;
pub use error::{ModelError, Result};
pub use graph::MeshGraph;
pub use network::{timesteps, NeuroMorph, PairInput, PairOutput, ShapeInput};

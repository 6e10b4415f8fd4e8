//! neuromorph-rs: NeuroMorph (Eisenberger et al., CVPR 2021) — unsupervised shape correspondence
//! and interpolation — as a batch augmentation and benchmark pipeline.
//!
//! Layers, lowest first; a layer only imports layers before it in this list:
//! `math`, `atomic`, `seed` → `mesh` → `geometry` → `render`, `shapes` → `preprocess` → `model` → `infer` → `train` →
//! `eval` → `augment` → `report` → `pipeline` → `cli`. (`model` uses only `math` and candle; `eval` never uses candle.)

#![warn(missing_docs)]
#![deny(unsafe_op_in_unsafe_fn)]

pub mod atomic;
pub mod augment;
pub mod build_info;
pub mod cli;
pub mod eval;
pub mod geometry;
pub mod infer;
pub mod interrupt;
pub mod math;
pub mod mesh;
pub mod model;
pub mod pipeline;
pub mod preprocess;
pub mod render;
pub mod report;
pub mod runtime;
pub mod seed;
pub mod shapes;
pub mod tensor_file;
pub mod train;

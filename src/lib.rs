//! neuromorph-rs: NeuroMorph (Eisenberger et al., CVPR 2021) — unsupervised shape correspondence
//! and interpolation — as a batch augmentation and benchmark pipeline.
//!
//! Layers, lowest first; a layer only imports layers before it in this list:
//! `math`, `atomic` → `mesh` → `geometry` → `shapes` → `model` → `train` → `eval` → `report` →
//! `pipeline` → `cli`. (`model` uses only `math` and candle; `eval` never uses candle.)

pub mod atomic;
pub mod geometry;
pub mod math;
pub mod mesh;
pub mod shapes;

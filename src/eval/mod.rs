//! Evaluation metrics on plain arrays (no candle): geodesic error, interpolation metrics, baselines.

pub mod error;
pub mod interpolation;

pub use error::EvalError;

//! Evaluation metrics on plain arrays (no candle): geodesic error, interpolation metrics, baselines.

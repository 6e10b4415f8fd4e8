//! Errors of the network layer.

/// What went wrong while building or running the network.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// A candle operation failed (shape mismatch, device, unsupported op, …).
    #[error("tensor operation failed: {0}")]
    Candle(#[from] candle_core::Error),
    /// The mesh graph given to the network is malformed.
    #[error("invalid mesh graph: {0}")]
    Graph(String),
    /// The network inputs do not fit together (shapes, counts, time steps).
    #[error("invalid network input: {0}")]
    Input(String),
}

/// Result of the network layer.
pub type Result<T> = std::result::Result<T, ModelError>;

//! Errors of augmentation.

/// What went wrong while preparing a shape or making a pair's poses.
#[derive(Debug, thiserror::Error)]
pub enum AugmentError {
    /// Preparing the shape or running the network failed.
    #[error(transparent)]
    Infer(#[from] crate::infer::InferError),
    /// The network failed.
    #[error(transparent)]
    Model(#[from] crate::model::ModelError),
    /// A tensor operation failed.
    #[error("tensor operation failed: {0}")]
    Candle(#[from] candle_core::Error),
    /// A shape has fewer vertices than the model's sub-mesh resolution.
    #[error("{shape}: {vertices} vertices, fewer than the model's resolution {resolution}")]
    Resolution {
        /// The shape.
        shape: String,
        /// Its vertex count.
        vertices: usize,
        /// The resolution asked for.
        resolution: usize,
    },
    /// A mesh built from the results is invalid (non-finite coordinates).
    #[error("{shape}: {source}")]
    Mesh {
        /// The shape.
        shape: String,
        /// Why.
        source: crate::mesh::MeshError,
    },
    /// Inputs that do not fit together.
    #[error("{0}")]
    Input(String),
}

/// Result of augmentation.
pub type Result<T> = std::result::Result<T, AugmentError>;

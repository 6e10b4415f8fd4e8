//! Errors of the evaluation metrics: inputs that do not fit together.

/// An evaluation input that cannot be measured.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum EvalError {
    /// A deformed frame has a different vertex count from its reference mesh.
    #[error("frame {frame} has {got} vertices, the reference mesh has {expected}")]
    VertexCountMismatch { frame: usize, expected: usize, got: usize },
    /// A point set that must not be empty is empty.
    #[error("the {what} point set is empty")]
    EmptyPointSet { what: &'static str },
    /// A sequence without frames.
    #[error("the sequence has no frames")]
    NoFrames,
    /// A reference triangle with zero area has no Jacobian.
    #[error("reference face {face} has zero area: its Jacobian is undefined")]
    DegenerateReferenceFace { face: usize },
    /// Sampled triangle indices out of range, or not one index list per frame.
    #[error("sample index {index} (frame {frame}) is out of range for {n_faces} faces")]
    SampleIndexOutOfRange { frame: usize, index: usize, n_faces: usize },
    /// One index list per frame is needed.
    #[error("{got} index lists given for {expected} frames")]
    SampleFrameCountMismatch { expected: usize, got: usize },
    /// A volume ratio needs two non-zero volumes.
    #[error("volume change is undefined for a zero volume (reference {reference}, frame {volume})")]
    ZeroVolume { reference: f64, volume: f64 },
}

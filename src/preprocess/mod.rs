//! Per-shape preprocessing (spec §1): normalise, decimate with a vertex map, random remeshings,
//! geodesic matrix, and the artifact format that holds the result.
//!
//! One shape gives one [`ShapeArtifact`], stored as a safetensors file (format: `docs/preprocess-format.md`).

#[doc(hidden)]
pub mod artifact;
#[doc(hidden)]
pub mod config;
#[doc(hidden)]
pub mod error;
#[doc(hidden)]
pub mod shape;

pub use artifact::{Remeshing, ShapeArtifact, ARTIFACT_FORMAT, ARTIFACT_FORMAT_VERSION};
pub use config::{PreprocessConfig, RemeshConfig, MAX_MATRIX_VERTICES};
pub use error::{ArtifactError, ArtifactErrorKind, PreprocessError};
pub use shape::{preprocess_file, preprocess_shape, source_hash};

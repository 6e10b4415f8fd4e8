//! Evaluation (no candle): geodesic error of correspondences (Princeton protocol, dense, template
//! or sparse keypoint ground truth), baselines, interpolation metrics, and the evaluation stage
//! that ties them together ([`run_evaluation`]).

pub mod baselines;
pub mod config;
pub mod correspondence;
pub mod error;
pub mod geodesic_error;
pub mod interpolation;
pub mod keypoints;
pub mod run;
pub mod sequence;
pub mod summary;
pub mod template_keypoints;

pub use baselines::{InMemoryMaps, MapProvider, PairContext};
pub use config::{EvaluationConfig, GroundTruthConfig, MethodConfig, PairSelection, ShapeList};
pub use correspondence::{Correspondence, PointMap};
pub use error::EvalError;
pub use geodesic_error::{GeodesicStore, ShapeGeodesics};
pub use run::{run_evaluation, run_evaluation_with, EvaluationInputs, EvaluationResult};

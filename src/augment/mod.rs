//! Data augmentation (the paper's §5.3 experiment): intermediate poses between shape pairs, at
//! the full resolution of the source, with their quality metrics and IGR-ready point clouds.
//!
//! Per pair (S, T) and time t: ΠY, the target on S's sub-mesh ([`pose::target_on_source`]:
//! the network's Π, a shared vertex order, or a given map); the sub-mesh displacement
//! ([`pose::sub_displacements`]: Ψ, ARAP or linear); the pose of every original vertex of S
//! ([`AugmentShape::lift`], through [`crate::geometry::SurfaceBinding`]), on S's faces and vertex
//! order — or, for ARAP with a dense correspondence, the full mesh fitted directly
//! ([`pose::poses`]); its metrics against S ([`pose::pose_metrics`]). The pipeline stage
//! (`pipeline::stage::augment`) runs this over all pairs, as ledger items.

pub mod error;
pub mod igr;
pub mod pairs;
pub mod pose;
pub mod shape;
pub mod table;

pub use error::{AugmentError, Result};
pub use igr::{encode_npy, igr_cloud, IgrCloud, IgrSplit};
pub use pairs::{d2_descriptor, PairChoice};
pub use pose::{
    full_targets, pose_metrics, poses, sub_displacements, target_on_source, Correspondence, Interpolation, Pose,
    PoseMetrics,
};
pub use shape::AugmentShape;
pub use table::{poses_csv, read_poses_csv, PoseRecord};

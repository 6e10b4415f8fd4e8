//! The staged pipeline: TOML spec, stages, manifest, caching and resume. The only layer that
//! knows the output folder layout.
//!
//! A run folder holds the declared stage outputs, `manifest.json` (see [`manifest`]) and
//! `.neuromorph/items/<stage>/` (the item ledgers, see [`item`]).

pub mod error;
pub mod hash;
pub mod item;
pub mod lock;
pub mod manifest;
pub mod overrides;
pub mod paths;
pub mod plan;
pub mod runner;
pub mod scan;
pub mod spec;
pub mod stage;

pub use error::{error_chain, BoxError, PipelineError};
pub use item::{for_each_item, Item, ItemLedger, ItemOutput, Shard};
pub use manifest::{Manifest, StageRecord, StageStatus};
pub use plan::Plan;
pub use runner::{run, RunOptions, RunSummary, StageAction, StageOutcome};
pub use stage::{Stage, StageContext, StageReport};

//! Integration tests of the pipeline and the CLI: every stage end to end (scan → … → report), augment
//! locally and on a real Slurm cluster, resume, hostile inputs, code identity, kills, full disks.
//!
//! One test binary per layer (one link of candle and the library each); shared helpers live in
//! `tests/common` and beside it.

#[path = "../common/mod.rs"]
mod common;
#[path = "../hostile/mod.rs"]
mod hostile;

mod augment;
mod augment_slurm;
mod cli;
mod cli_evaluate;
mod code_identity;
mod hostile_inputs;
mod keypoints;
mod matching;
mod preprocess_stage;
mod refine;
mod resume;
mod run_disk_full;
mod run_reliability;
mod shipped_files;

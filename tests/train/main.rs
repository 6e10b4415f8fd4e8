//! Integration tests of training: the `train` command, learning on a toy family, exact resume, the
//! train stage's logged test error.
//!
//! One test binary per layer (one link of candle and the library each); shared helpers live in
//! `tests/common` and beside it.

#[path = "../common/mod.rs"]
mod common;
#[path = "../train_support/mod.rs"]
mod train_support;

mod cli;
mod fine_tune;
mod learning;
mod resume;
mod stage;

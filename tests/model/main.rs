//! Integration tests of the network and its losses: parity with the official code's fixtures, custom ops
//! against their references and finite differences, initialisation, Adam, and `inspect-pair`.
//!
//! One test binary per layer (one link of candle and the library each); shared helpers live in
//! `tests/common` and beside it.

#[path = "../common/mod.rs"]
mod common;

mod cli_inspect_pair;
mod fast_vs_naive;
mod init;
mod loss_adam;
mod loss_model_grad;
mod loss_ops_grad;
mod loss_parity;
mod ops_grad;
mod parity;
mod portable;

//! Integration tests of evaluation: geodesic error against exact geodesics, interpolation metrics
//! (analytic, fixture, oracle), reports and benchmark history.
//!
//! One test binary per layer (one link of candle and the library each); shared helpers live in
//! `tests/common` and beside it.

#[path = "../common/mod.rs"]
mod common;

mod benchmark_history;
mod faust;
mod geodesic_oracle;
mod interp_analytic;
mod interp_fixture;
mod interp_oracle;
mod report;

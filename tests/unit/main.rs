//! The library's unit tests, one file per source module: the tests of `src/a/b.rs` are in
//! `tests/unit/a/b.rs`. They live here rather than beside the code so that `cargo test` does not
//! build the whole library a second time as a test harness (benches/README.md, "Test build").

mod atomic;
mod augment;
mod eval;
mod geometry;
mod infer;
mod mesh;
mod model;
mod pipeline;
mod preprocess;
mod render;
mod report;
mod runtime;
mod seed;
mod shapes;
mod tensor_file;
mod train;

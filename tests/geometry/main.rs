//! Integration tests of the lower layers: mesh IO, decimation, generated shapes, geodesics, spectral
//! eigenpairs and ZoomOut, preprocessing of real scans (against pymeshlab/open3d/pygeodesic/scipy oracles).
//!
//! One test binary per layer (one link of candle and the library each); shared helpers live in
//! `tests/common` and beside it.

#[path = "../common/mod.rs"]
mod common;
#[path = "../geodesic_support/mod.rs"]
mod geodesic_support;

mod decimate_oracle;
mod decimate_props;
mod geodesic_analytic;
mod geodesic_oracle;
mod geodesic_preprocess_e2e;
mod io_bad_input;
mod io_roundtrip;
mod mesh_oracle;
mod preprocess_faust;
mod shapes_generate;
mod spectral_oracle;
mod zoomout_oracle;

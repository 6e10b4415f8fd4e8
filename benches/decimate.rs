//! Decimation speed: FAUST_r shape 000 (≈5k vertices) → 2000 vertices (greedy), and one
//! randomised remeshing of the 2000-vertex sub-mesh → 1000 vertices.
//!
//! Run: `cargo bench --features bench --bench decimate`. Needs `../shared/data/faust_r/shapes/000.off` (or
//! `$NEUROMORPH_SHARED`); without it the benchmarks are skipped with a message.

use std::path::PathBuf;

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use neuromorph::geometry::decimate::{decimate, DecimateOptions};
use neuromorph::geometry::random_remeshing::{remeshing_seed, RemeshOptions};

fn shape_000() -> Option<neuromorph::mesh::Mesh> {
    let shared = std::env::var_os("NEUROMORPH_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared"));
    let path = shared.join("data/faust_r/shapes/000.off");
    match neuromorph::mesh::io::read_mesh(&path) {
        Ok(m) => Some(m),
        Err(e) => {
            eprintln!("skipping decimation benchmarks: {e}");
            None
        }
    }
}

fn bench(c: &mut Criterion) {
    let Some(full) = shape_000() else { return };
    let to_2000 = DecimateOptions { target_vertices: 2000, ..DecimateOptions::default() };
    c.bench_function("decimate faust_r 000 5k -> 2000", |b| b.iter(|| decimate(black_box(&full), &to_2000).unwrap()));

    let sub = decimate(&full, &to_2000).unwrap().mesh;
    let remesh = RemeshOptions::default();
    let to_1000 = DecimateOptions {
        target_vertices: 1000,
        seed: remeshing_seed(remesh.seed, 0),
        randomize: remesh.randomize,
        boundary_weight: remesh.boundary_weight,
        ..DecimateOptions::default()
    };
    c.bench_function("remesh (randomized) 2000 -> 1000", |b| b.iter(|| decimate(black_box(&sub), &to_1000).unwrap()));
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30);
    targets = bench
}
criterion_main!(benches);

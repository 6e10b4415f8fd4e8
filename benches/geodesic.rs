//! Geodesic benchmarks on FAUST_r meshes from `../shared` (skipped with a message if absent):
//! one fast-marching / Dijkstra march from one source on a full-resolution FAUST_r shape
//! (≈5k vertices), the same including the per-mesh precomputation, and the all-pairs matrix at
//! 2000 vertices (the preprocessing cost per shape).
//!
//! Run: `cargo bench --features bench --bench geodesic` (set `RAYON_NUM_THREADS` to fix the core count).

use std::path::PathBuf;

use criterion::{criterion_group, criterion_main, Criterion};
use neuromorph::geometry::geodesic::{distance_matrix, GeodesicMethod, GeodesicSolver};
use neuromorph::mesh::io::read_mesh;
use neuromorph::mesh::Mesh;

fn shared_mesh(rel: &str) -> Option<Mesh> {
    let root = std::env::var_os("NEUROMORPH_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared"));
    let path = root.join(rel);
    match read_mesh(&path) {
        Ok(m) => Some(m),
        Err(e) => {
            eprintln!("skipped: {e}");
            None
        }
    }
}

fn single_source(c: &mut Criterion) {
    let Some(mesh) = shared_mesh("data/faust_r/shapes/000.off") else { return };
    let mut g = c.benchmark_group(format!("geodesic_single_source_faust_r_000_n{}", mesh.n_vertices()));
    for method in [GeodesicMethod::FastMarching, GeodesicMethod::Dijkstra] {
        let solver = GeodesicSolver::new(&mesh, method).unwrap();
        g.bench_function(format!("{method}_march"), |b| b.iter(|| solver.distances_from(&[0]).unwrap()));
        g.bench_function(format!("{method}_setup_and_march"), |b| {
            b.iter(|| GeodesicSolver::new(&mesh, method).unwrap().distances_from(&[0]).unwrap())
        });
    }
    g.finish();
}

fn all_pairs(c: &mut Criterion) {
    let Some(mesh) = shared_mesh("fixtures/parity/faust_000_n2000.off") else { return };
    let mut g = c.benchmark_group(format!("geodesic_all_pairs_faust_000_n{}", mesh.n_vertices()));
    g.sample_size(10);
    g.bench_function("fast_marching", |b| b.iter(|| distance_matrix(&mesh, GeodesicMethod::FastMarching).unwrap()));
    g.finish();
}

criterion_group!(benches, single_source, all_pairs);
criterion_main!(benches);

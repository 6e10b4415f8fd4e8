//! Reading meshes: all 100 FAUST_r OFF files (`../shared/data/faust_r/shapes`, about 30 MB of
//! text), in parallel on the rayon pool and on one thread; plus the FAUST registrations as binary
//! PLY. Without the shared data the bench says so and measures nothing.
//!
//! `cargo bench --features bench --bench io` (`RAYON_NUM_THREADS=2` to pin the pool size).

use std::path::PathBuf;

use criterion::{criterion_group, criterion_main, Criterion};
use neuromorph::mesh::io::{read_mesh, read_meshes_parallel};

fn shared_files(rel: &str, ext: &str) -> Option<Vec<PathBuf>> {
    let dir = std::env::var_os("NEUROMORPH_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared"))
        .join("data")
        .join(rel);
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case(ext)))
        .collect();
    v.sort();
    (!v.is_empty()).then_some(v)
}

fn bench(c: &mut Criterion) {
    let Some(off) = shared_files("faust_r/shapes", "off") else {
        eprintln!("io bench: ../shared/data/faust_r/shapes not found, nothing to measure");
        return;
    };
    let mut g = c.benchmark_group("io");
    g.sample_size(10);
    g.bench_function(format!("read_{}_faust_r_off_parallel", off.len()), |b| {
        b.iter(|| {
            let r = read_meshes_parallel(&off);
            assert!(r.iter().all(|m| m.is_ok()));
            r
        })
    });
    g.bench_function(format!("read_{}_faust_r_off_one_thread", off.len()), |b| {
        b.iter(|| off.iter().map(|p| read_mesh(p).unwrap()).collect::<Vec<_>>())
    });
    if let Some(ply) = shared_files("faust_reg", "ply") {
        g.bench_function(format!("read_{}_faust_reg_ply_parallel", ply.len()), |b| {
            b.iter(|| read_meshes_parallel(&ply))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

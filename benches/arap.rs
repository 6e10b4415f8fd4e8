//! ARAP interpolation of one FAUST registration pair (tr_reg_080 → tr_reg_083: the arms go up;
//! 6890 vertices, SMPL's shared vertex order, so the targets are the true correspondence): the
//! fit (local–global to the default tolerance) and the four frames the augment stage writes.
//! Figures and predictions: benches/README.md, "ARAP interpolation".
//!
//! `cargo bench --features bench --bench arap` (`NEUROMORPH_SHARED`: the shared folder, default
//! `../shared`).

use std::path::PathBuf;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};
use neuromorph::geometry::arap::{arap_fit, ArapOptions};
use neuromorph::geometry::normalize_official;
use neuromorph::mesh::io::read_mesh;

fn bench(c: &mut Criterion) {
    let shared = std::env::var_os("NEUROMORPH_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared"));
    let dir = shared.join("data/faust_reg");
    let (Ok(x), Ok(y)) = (read_mesh(&dir.join("tr_reg_080.ply")), read_mesh(&dir.join("tr_reg_083.ply"))) else {
        eprintln!("skipped: FAUST registrations not found under {}", dir.display());
        return;
    };
    let x = normalize_official(&x, 0.44).expect("area").0;
    let y = normalize_official(&y, 0.44).expect("area").0;
    let opts = ArapOptions::default();
    let t = Instant::now();
    let fit = arap_fit(&x, y.vertices(), &opts).expect("fit");
    eprintln!(
        "{} vertices: {} iterations (converged: {}) in {:.0} ms",
        x.n_vertices(),
        fit.stats.iterations,
        fit.stats.converged,
        t.elapsed().as_secs_f64() * 1e3
    );
    let mut g = c.benchmark_group("arap");
    g.sample_size(10);
    g.bench_function("fit_faust_reg_080_to_083", |b| b.iter(|| arap_fit(&x, y.vertices(), &opts).expect("fit")));
    g.bench_function("four_frames", |b| b.iter(|| [0.25, 0.5, 0.75, 1.0].map(|t| fit.frame(t).len())));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

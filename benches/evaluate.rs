//! Evaluation of the FAUST_r test protocol (080–099, 190 unordered pairs, all 5000 template
//! points) for three baselines (ground truth, nearest neighbour, random) with the geodesic rows
//! read from a warm disk cache: the figure behind "190 pairs in ≤ 1 min on 2 cores".
//!
//! The first (untimed) run fills the cache if it is cold, which takes minutes (≈66k fast
//! marches on 5k-vertex meshes). Environment:
//! - `NEUROMORPH_SHARED`: the shared folder (default `../shared`);
//! - `NEUROMORPH_EVAL_CACHE`: cache folder (default `target/eval-geodesic-cache`; ≈1.3 GB);
//! - `NEUROMORPH_EVAL_MAX_POINTS`: evaluate a strided subset of the template points (default all).
//!
//! `cargo bench --features bench --bench evaluate`

use std::path::PathBuf;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};
use neuromorph::eval::config::MethodConfig;
use neuromorph::eval::{run_evaluation, EvaluationConfig};

fn config() -> Option<EvaluationConfig> {
    let shared = std::env::var_os("NEUROMORPH_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared"));
    let faust = shared.join("data/faust_r");
    if !faust.join("shapes/080.off").is_file() {
        eprintln!("skipped: FAUST_r not found under {}", shared.display());
        return None;
    }
    let cache = std::env::var_os("NEUROMORPH_EVAL_CACHE")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/eval-geodesic-cache"));
    let mut c = EvaluationConfig::faust_r_test(faust);
    c.geodesics.cache_dir = Some(cache);
    c.max_points = std::env::var("NEUROMORPH_EVAL_MAX_POINTS").ok().and_then(|s| s.parse().ok());
    c.methods = vec![
        MethodConfig::GroundTruth { label: None },
        MethodConfig::NearestNeighbour { label: None },
        MethodConfig::Random { label: None, seed: 0 },
    ];
    Some(c)
}

fn bench(c: &mut Criterion) {
    let Some(cfg) = config() else { return };
    let t = Instant::now();
    let warm = run_evaluation(&cfg).expect("evaluation");
    eprintln!(
        "cache warm-up: {:.1} s (rows computed for {} shapes, read for {})",
        t.elapsed().as_secs_f64(),
        warm.timing.rows_computed,
        warm.timing.rows_from_disk
    );
    let mut g = c.benchmark_group("evaluate");
    g.sample_size(10);
    g.bench_function("faust_r_190_pairs_3_methods_warm_disk_cache", |b| {
        b.iter(|| {
            let r = run_evaluation(&cfg).expect("evaluation");
            assert_eq!(r.timing.rows_computed, 0);
            r.methods.len()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

//! The FAUST_r protocol on the test split (080–099, 190 unordered pairs) for the baselines, with
//! a disk cache of geodesic rows: the first run computes them, the second reads them back.
//! Writes the report (CSV, JSON, HTML) with a linear-interpolation sequence between two FAUST
//! registrations to show the interpolation figures.
//!
//! usage: cargo run --release --example evaluate_faust -- SHARED_DATA_DIR OUT_DIR CACHE_DIR [MAX_POINTS]

use std::path::PathBuf;
use std::time::Instant;

use neuromorph::eval::config::MethodConfig;
use neuromorph::eval::geodesic_error::GeodesicStore;
use neuromorph::eval::sequence::InterpolationSequence;
use neuromorph::eval::{run_evaluation_with, EvaluationConfig, EvaluationInputs};
use neuromorph::mesh::io::read_mesh;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    anyhow::ensure!(args.len() >= 4, "usage: evaluate_faust SHARED_DATA_DIR OUT_DIR CACHE_DIR [MAX_POINTS]");
    let data = PathBuf::from(&args[1]);
    let out = PathBuf::from(&args[2]);
    let cache = PathBuf::from(&args[3]);
    let max_points = args.get(4).map(|s| s.parse()).transpose()?;
    let mut cfg = EvaluationConfig::faust_r_test(data.join("faust_r"));
    cfg.max_points = max_points;
    cfg.geodesics.cache_dir = Some(cache.clone());
    cfg.methods = vec![
        MethodConfig::GroundTruth { label: None },
        MethodConfig::NearestNeighbour { label: None },
        MethodConfig::Random { label: None, seed: 0 },
    ];
    // A straight-line interpolation between two registrations (shared topology): frames t = k/8.
    let x = read_mesh(&data.join("faust_reg/tr_reg_080.ply"))?;
    let y = read_mesh(&data.join("faust_reg/tr_reg_081.ply"))?;
    let frames = (1..=8)
        .map(|k| {
            let t = k as f64 / 8.0;
            x.vertices().iter().zip(y.vertices()).map(|(a, b)| a * (1.0 - t) + b * t).collect()
        })
        .collect();
    let seq = InterpolationSequence { name: "linear tr_reg_080 → 081".into(), reference: x, frames, target: Some(y) };

    for pass in ["cold (computes rows, fills the disk cache)", "warm (rows from the disk cache)"] {
        let store = GeodesicStore::new(cfg.geodesics.method, Some(cache.clone()), false);
        let t = Instant::now();
        let inputs = EvaluationInputs { maps: vec![], sequences: vec![seq.clone()] };
        let r = run_evaluation_with(&cfg, &store, inputs)?;
        let wall = t.elapsed().as_secs_f64();
        println!(
            "{pass}: {:.1} s wall (load {:.1} s, geodesics {:.1} s, errors {:.1} s, sequences {:.1} s; rows computed {}, from disk {})",
            wall,
            r.timing.load_s,
            r.timing.geodesics_s,
            r.timing.errors_s,
            r.timing.sequences_s,
            r.timing.rows_computed,
            r.timing.rows_from_disk
        );
        for m in &r.methods {
            let s = &m.summary;
            println!(
                "  {:<18} pairs {:>3}  mean {:.4} (×100 = {:.2})  ≤0.05 {:.1}%  ≤0.1 {:.1}%  ≤0.25 {:.1}%",
                m.label,
                s.n_pairs,
                s.mean_error,
                100.0 * s.mean_error,
                100.0 * s.under[0].fraction,
                100.0 * s.under[1].fraction,
                100.0 * s.under[2].fraction
            );
        }
        let files = neuromorph::report::write_report(&r, &out)?;
        r.write_json(&out.join("evaluation.json"))?;
        println!("  report: {}", files.html.display());
    }
    Ok(())
}

//! Times training pairs at a preset's settings on real shapes and extrapolates to a full run.
//!
//! For each phase of the official schedule (T0 with the geodesic loss, T1, T3, T7) it trains
//! `pairs` pairs (random remeshings and rotations as in training) and reports wall and process
//! CPU seconds per pair, then the time of the official 600 epochs × 6400 pairs (or of the preset's
//! schedule). CPU time is printed because wall time on a shared machine says little.
//!
//! Run: `cargo run --release --example train_timing -- <mesh dir> <paper|cpu> [pairs per phase] [shapes]`
//! e.g. `cargo run --release --example train_timing -- ../shared/data/faust_r/shapes paper 16 3`.

// mimalloc keeps freed pages for the next step (see `neuromorph::runtime`).
#[global_allocator]
static ALLOC: mimalloc::MiMalloc = mimalloc::MiMalloc;

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use candle_core::Device;
use neuromorph::train::collection::{list_shape_files, load_shapes};
use neuromorph::train::{PairDataset, Phase, Preset, ResumePolicy, RunControl, Schedule, Trainer};

/// utime + stime of this process, seconds (Linux `/proc/self/stat`, clock ticks of 1/100 s).
fn cpu_seconds() -> f64 {
    let s = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let rest = s.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = rest.split_whitespace().collect();
    let tick = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (tick(11) + tick(12)) / 100.0
}

fn main() -> anyhow::Result<()> {
    neuromorph::runtime::init();
    let args: Vec<String> = std::env::args().collect();
    let dir = PathBuf::from(args.get(1).map(String::as_str).unwrap_or("../shared/data/faust_r/shapes"));
    let preset = match args.get(2).map(String::as_str).unwrap_or("paper") {
        "cpu" => Preset::Cpu,
        "demo" => Preset::Demo,
        _ => Preset::Paper,
    };
    let pairs: u64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(16);
    let n_shapes: usize = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(3);
    let v = preset.values();
    let pre = neuromorph::preprocess::PreprocessConfig {
        target_vertices: v.resolution,
        remeshings: neuromorph::preprocess::RemeshConfig { count: 16, r_min: v.remesh_min, r_max: v.remesh_max },
        ..Default::default()
    };
    let t = Instant::now();
    let shapes = load_shapes(&list_shape_files(&dir, Some((0, n_shapes)))?, &pre)?;
    println!(
        "{preset:?}: {n_shapes} shapes preprocessed at {} vertices in {:.1} s",
        v.resolution,
        t.elapsed().as_secs_f64()
    );
    println!("threads: rayon {}", rayon::current_num_threads());
    let ds = PairDataset::new(shapes, v.train.dataset.clone(), 0, "train")?;
    let mut per_pair = Vec::new();
    for (num_timesteps, lambda_geo) in [(0usize, 50.0), (1, 0.0), (3, 0.0), (7, 0.0)] {
        let mut cfg = v.train.clone();
        cfg.schedule = Schedule::new(vec![Phase::new(0, num_timesteps, lambda_geo)]).map_err(anyhow::Error::msg)?;
        cfg.epochs = 1_000;
        cfg.checkpoint_every = 0;
        cfg.validate_every = 0;
        let out = tempfile::tempdir()?;
        let mut tr = Trainer::new(cfg, ds.clone(), None, out.path(), &Device::Cpu, None, ResumePolicy::Never)?;
        let stop = AtomicBool::new(false);
        // One warm-up pair, then the timed ones.
        tr.run(&RunControl { stop: &stop, max_pairs: Some(1), max_duration: None, progress: false })?;
        let (w0, c0) = (Instant::now(), cpu_seconds());
        let o = tr.run(&RunControl { stop: &stop, max_pairs: Some(pairs), max_duration: None, progress: false })?;
        let (wall, cpu) = (w0.elapsed().as_secs_f64(), cpu_seconds() - c0);
        let n = o.session_pairs as f64;
        println!(
            "T{num_timesteps} geo {lambda_geo:>4}: {n} pairs, {:.3} s wall/pair ({:.2} pairs/s), {:.3} s CPU/pair",
            wall / n,
            n / wall,
            cpu / n
        );
        per_pair.push((num_timesteps, wall / n, cpu / n));
    }
    // Official schedule: 300 epochs T0, 150 T1, 75 T3, 75 T7, 6400 pairs each.
    let epochs = [300.0, 150.0, 75.0, 75.0];
    let wall: f64 = per_pair.iter().zip(epochs).map(|((_, w, _), e)| w * e * 6400.0).sum();
    let cpu: f64 = per_pair.iter().zip(epochs).map(|((_, _, c), e)| c * e * 6400.0).sum();
    println!(
        // CPU-days / threads would be the wall time only with every thread busy all the time,
        // which a step's serial parts prevent: the wall figure is the estimate.
        "600 epochs x 6400 pairs (official schedule): {:.0} days wall at these timings ({:.0} CPU-days)",
        wall / 86400.0,
        cpu / 86400.0,
    );
    Ok(())
}

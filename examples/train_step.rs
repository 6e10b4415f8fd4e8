//! One NeuroMorph training step (forward + loss + backward, no optimiser step) on the decimated
//! FAUST_r 000 → 001 pair, timed with the protocol of `shared/fixtures/baseline_official_cpu.json`:
//! fresh shape inputs (normals, graphs) from the arrays every run, 2 warm-ups, median of 5.
//!
//! ```text
//! RAYON_NUM_THREADS=2 CANDLE_NUM_THREADS=1 cargo run --release --example train_step -- \
//!     ../shared 2000 0          # n, num_timesteps (λ_geo = 50 for 0, else 0 as in training)
//! /usr/bin/time -v target/release/examples/train_step ../shared 2000 7 --runs 1 --warmups 0   # peak RSS
//! target/cuda/release/examples/train_step ../shared 2000 7 --device cuda   # scripts/build-cuda.sh
//! ```
//! Prints one markdown table row: n, num_timesteps, λ_geo, median fwd / bwd / total seconds,
//! median CPU seconds / 2 (the step's wall time were its 2 threads undisturbed), the official median, the speed-up, and "official-equivalent GFLOP/s" = the official FLOP count of
//! the step (spec §8) divided by our time. n = 2000 has no stored geodesic matrix; the Euclidean
//! distance matrix stands in (same shape, same FLOPs).

// mimalloc keeps freed pages for the next step (see `neuromorph::runtime`).
#[global_allocator]
static ALLOC: mimalloc::MiMalloc = mimalloc::MiMalloc;

use std::time::Instant;

use anyhow::{bail, Context, Result};
use candle_core::{DType, Device, Tensor};
use neuromorph::model::loss::{neuromorph_loss, ArapGraph, LossConfig, LossInputs, LAMBDA_GEO};
use neuromorph::model::{NeuroMorph, NeuroMorphConfig, PairInput, ShapeInput};

/// Official FLOPs of one pair (spec §8): each ResnetECPos forward 36.05 GFLOP at n = 2000 (∝ n),
/// S 1.0 (∝ n²), geodesic 32 forward + 48 backward (∝ n³); backward ≈ 2× forward elsewhere.
fn official_gflop(n: usize, frames: usize, geo: bool) -> f64 {
    let r = n as f64 / 2000.0;
    let fwd = 36.05 * r * (2.0 + frames as f64) + 1.0 * r * r;
    3.0 * fwd + if geo { 80.0 * r * r * r } else { 0.0 }
}

fn official_median(shared: &str, n: usize, num_timesteps: usize) -> Option<f64> {
    let text = std::fs::read_to_string(format!("{shared}/fixtures/baseline_official_cpu.json")).ok()?;
    let json: serde_json::Value = serde_json::from_str(&text).ok()?;
    json["table"].as_array()?.iter().find_map(|row| {
        (row["n_vert_X"].as_u64()? == n as u64 && row["num_timesteps"].as_u64()? == num_timesteps as u64)
            .then(|| row["median_fwd_bwd_s"].as_f64())
            .flatten()
    })
}

fn arrays(t: &Tensor) -> Result<Vec<[f32; 3]>> {
    Ok(t.to_dtype(DType::F32)?.to_vec2::<f32>()?.into_iter().map(|v| [v[0], v[1], v[2]]).collect())
}

fn faces(t: &Tensor) -> Result<Vec<[u32; 3]>> {
    Ok(t.to_vec2::<i64>()?.into_iter().map(|f| [f[0] as u32, f[1] as u32, f[2] as u32]).collect())
}

fn euclidean_distances(v: &Tensor) -> Result<Tensor> {
    Ok(v.unsqueeze(1)?.broadcast_sub(&v.unsqueeze(0)?)?.sqr()?.sum(2)?.sqrt()?)
}

/// CPU seconds (user + system, all threads) this process has used so far, from /proc/self/stat
/// (clock ticks of 10 ms); `None` where that file does not exist.
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the parenthesised command name; utime and stime are fields 14 and 15.
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn main() -> Result<()> {
    neuromorph::runtime::init();
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 4 {
        bail!("usage: train_step <shared-dir> <n: 1000|2000> <num_timesteps> [--runs 5] [--warmups 2]");
    }
    let shared = args[1].clone();
    let n: usize = args[2].parse().context("n")?;
    let num_timesteps: usize = args[3].parse().context("num_timesteps")?;
    let flag = |name: &str, default: usize| -> Result<usize> {
        match args.iter().position(|a| a == name) {
            Some(i) => Ok(args.get(i + 1).context(name.to_string())?.parse()?),
            None => Ok(default),
        }
    };
    let (runs, warmups) = (flag("--runs", 5)?, flag("--warmups", 2)?);
    let spec: neuromorph::infer::DeviceSpec = match args.iter().position(|a| a == "--device") {
        Some(i) => args.get(i + 1).context("--device")?.parse().map_err(anyhow::Error::msg)?,
        None => neuromorph::infer::DeviceSpec::Cpu,
    };
    let device = spec.open()?;
    let lambda_geo = if num_timesteps == 0 { LAMBDA_GEO } else { 0.0 };

    let path = format!("{shared}/fixtures/parity/faust_000_001_n1000_n2000_inputs.safetensors");
    let fx = candle_core::safetensors::load(&path, &Device::Cpu).with_context(|| path.clone())?;
    let get = |k: &str| fx.get(&format!("n{n}.{k}")).cloned().with_context(|| format!("n{n}.{k} in {path}"));
    let (vx, vy) = (arrays(&get("X.vert")?)?, arrays(&get("Y.vert")?)?);
    let (fx_, fy) = (faces(&get("X.faces")?)?, faces(&get("Y.faces")?)?);
    let (d_x, d_y) = match (get("X.D"), get("Y.D")) {
        (Ok(a), Ok(b)) => (a, b),
        _ => (euclidean_distances(&get("X.vert")?)?, euclidean_distances(&get("Y.vert")?)?),
    };
    let (d_x, d_y) = (d_x.to_device(&device)?, d_y.to_device(&device)?);
    let (_varmap, model) = NeuroMorph::init(NeuroMorphConfig::default(), 0, DType::F32, &device)?;
    let cfg = LossConfig { lambda_geo, ..LossConfig::default() };

    let (mut t_fwd, mut t_bwd, mut t_cpu, mut loss_value) = (Vec::new(), Vec::new(), Vec::new(), 0.0);
    for run in 0..warmups + runs {
        let cpu0 = cpu_seconds();
        let start = Instant::now();
        // Fresh inputs per run, as the official step builds fresh Shape objects.
        let x = ShapeInput::from_arrays(
            &vx,
            &neuromorph::geometry::vertex_normals_neuromorph(&vx, &fx_),
            &fx_,
            DType::F32,
            &device,
        )?;
        let y = ShapeInput::from_arrays(
            &vy,
            &neuromorph::geometry::vertex_normals_neuromorph(&vy, &fy),
            &fy,
            DType::F32,
            &device,
        )?;
        let graph = ArapGraph::from_faces(n, &fx_)?;
        let out = model.forward(&PairInput { x: x.clone(), y: y.clone(), num_timesteps })?;
        let inputs = LossInputs {
            x: &x.vert,
            y: &y.vert,
            frames: &out.frames,
            pi_y: &out.pi_y,
            pi: &out.pi,
            pi_inv: &out.pi_inv,
            graph: &graph,
            distances: Some((&d_x, &d_y)),
        };
        let terms = neuromorph_loss(&inputs, &cfg)?;
        // (to_scalar waits for the forward's kernels on a GPU, so `mid` is the forward's end.)
        loss_value = terms.total.to_scalar::<f32>()? as f64;
        let mid = Instant::now();
        let grads = terms.total.backward()?;
        // A GPU runs asynchronously: the step ends when its last kernel has.
        device.synchronize()?;
        drop(grads);
        let end = Instant::now();
        if run >= warmups {
            if let (Some(a), Some(b)) = (cpu0, cpu_seconds()) {
                t_cpu.push(b - a);
            }
            t_fwd.push((mid - start).as_secs_f64());
            t_bwd.push((end - mid).as_secs_f64());
        }
    }
    let total: Vec<f64> = t_fwd.iter().zip(&t_bwd).map(|(a, b)| a + b).collect();
    let (mf, mb, mt) = (median(t_fwd), median(t_bwd), median(total));
    let official = official_median(&shared, n, num_timesteps);
    let gflop = official_gflop(n, num_timesteps + 1, lambda_geo != 0.0);
    let speedup = official.map(|o| format!("{:.2}×", o / mt)).unwrap_or_else(|| "–".into());
    let off = official.map(|o| format!("{o:.3}")).unwrap_or_else(|| "–".into());
    // On a machine shared with other work the wall time is inflated; CPU time / 2 estimates
    // the wall time of the 2 threads running undisturbed (a lower bound when they idle).
    let cpu = if t_cpu.is_empty() { "–".to_string() } else { format!("{:.3}", median(t_cpu) / 2.0) };
    println!(
        "| {n} | {num_timesteps} | {lambda_geo} | {mf:.3} | {mb:.3} | {mt:.3} | {cpu} | {off} | {speedup} | {:.0} | {:.1} | {loss_value:.5} |",
        gflop,
        gflop / mt
    );
    Ok(())
}

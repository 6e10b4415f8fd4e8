//! Times the NeuroMorph network at n = 2000 (FAUST_r 000 → 001 from `../shared/fixtures/parity`):
//! forward and forward+backward of Φ and Ψ, and a whole training-like pair step with a stand-in
//! loss (the real losses live in `model::loss`). Prints seconds and achieved GEMM GFLOP/s.
//!
//! Run: `cargo run --release --example model_timing [-- <shared dir> [repeats]]`.
//! Timings on a shared machine are approximate; take the best of the repeats.

use std::path::PathBuf;
use std::time::Instant;

use candle_core::{DType, Device, Tensor};
use neuromorph::model::{NeuroMorph, NeuroMorphConfig, PairInput, ShapeInput};

fn shape(dir: &PathBuf, name: &str) -> anyhow::Result<ShapeInput> {
    let mesh = neuromorph::mesh::io::read_mesh(&dir.join(name))?;
    let v = mesh.vertices_f32();
    let n = neuromorph::geometry::vertex_normals_neuromorph(&v, mesh.faces());
    Ok(ShapeInput::from_arrays(&v, &n, mesh.faces(), DType::F32, &Device::Cpu)?)
}

fn best<F: FnMut() -> anyhow::Result<()>>(reps: usize, mut f: F) -> anyhow::Result<f64> {
    let mut b = f64::INFINITY;
    for _ in 0..reps {
        let t = Instant::now();
        f()?;
        b = b.min(t.elapsed().as_secs_f64());
    }
    Ok(b)
}

fn report(what: &str, secs: f64, gflop: f64) {
    println!("{what:<44} {:>8.1} ms  {gflop:>6.2} GFLOP  {:>6.1} GFLOP/s", secs * 1e3, gflop / secs);
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let shared = args.get(1).map(PathBuf::from).unwrap_or_else(|| PathBuf::from("../shared"));
    let reps: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(3);
    let dir = shared.join("fixtures/parity");
    let (x, y) = (shape(&dir, "faust_000_n2000.off")?, shape(&dir, "faust_001_n2000.off")?);
    let dev = Device::Cpu;
    let (varmap, model) = NeuroMorph::init(NeuroMorphConfig::default(), 0, DType::F32, &dev)?;
    let vars = varmap.all_vars();
    let (n, e) = (x.graph.n, x.graph.n_edges());
    println!("n = {n}, directed edges = {e}, threads: rayon {}", rayon::current_num_threads());
    let fl_phi = model.feat_module.forward_flops(n, e, 1, false) / 1e9;

    let t = best(reps, || Ok(drop(model.features(&x)?)))?;
    report("Phi forward", t, fl_phi);
    let w = Tensor::randn(0f32, 1.0, (n, 128), &dev)?;
    let t = best(reps, || {
        let f = model.features(&x)?;
        let g = (f * &w)?.sum_all()?.backward()?;
        drop(g);
        Ok(())
    })?;
    report("Phi forward+backward", t, 3.0 * fl_phi);
    let t = best(1.max(reps / 2), || Ok(drop(model.features_naive(&x)?)))?;
    report("Phi forward (naive reference)", t, 0.0);

    let pi_y = y.vert.narrow(0, 0, n)?.contiguous()?;
    for frames in [1usize, 2, 4] {
        let times: Vec<f64> = (1..=frames).map(|k| k as f64 / frames as f64).collect();
        let fl = model.rn_ec.forward_flops(n, e, frames, true) / 1e9;
        let t = best(reps, || Ok(drop(model.interpolate(&x, &pi_y, &times)?)))?;
        report(&format!("Psi forward, {frames} frame(s)"), t, fl);
        let w3 = Tensor::randn(0f32, 1.0, (frames, n, 3), &dev)?;
        let t = best(reps, || {
            let fr = model.interpolate(&x, &pi_y, &times)?;
            drop((fr * &w3)?.sum_all()?.backward()?);
            Ok(())
        })?;
        report(&format!("Psi forward+backward, {frames} frame(s)"), t, 3.0 * fl);
    }

    // A pair step with a stand-in loss of the real one's cost shape: 50·mean((Π D Πᵀ − D)²) with
    // a symmetric D, plus a quadratic on the frames and on Π_inv X(1).
    let d = Tensor::rand(0f32, 1.0, (n, n), &dev)?;
    let d = ((&d + d.t()?)? * 0.5)?;
    let input = PairInput { x: x.clone(), y: y.clone(), num_timesteps: 0 };
    let fl_pair = 3.0 * (2.0 * fl_phi + model.rn_ec.forward_flops(n, e, 1, true) / 1e9);
    let mut fwd_t = f64::INFINITY;
    let t = best(reps, || {
        let t0 = Instant::now();
        let out = model.forward(&input)?;
        let geo = ((out.pi.matmul(&d)?.matmul(&out.pi.t()?)? - &d)?.sqr()?.mean_all()? * 50.0)?;
        let x1 = out.frames.squeeze(0)?;
        let align = ((&out.pi_y - &x1)?.sqr()?.sum_all()? + (&y.vert - out.pi_inv.matmul(&x1)?)?.sqr()?.sum_all()?)?;
        let loss = (geo + align)?;
        fwd_t = fwd_t.min(t0.elapsed().as_secs_f64());
        let grads = loss.backward()?;
        for v in &vars {
            drop(grads.get(v));
        }
        Ok(())
    })?;
    println!("pair forward incl. stand-in loss: {:.1} ms", fwd_t * 1e3);
    report("pair forward+backward (network GEMMs only)", t, fl_pair);
    Ok(())
}

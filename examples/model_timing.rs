//! Times the NeuroMorph network at n = 2000 (FAUST_r 000 → 001 from `../shared/fixtures/parity`):
//! forward and forward+backward of Φ and Ψ, and a whole training-like pair step with a stand-in
//! loss (the real losses live in `model::loss`). Prints seconds and achieved GFLOP/s, each as a
//! share of the reference GEMM rate measured in the same window: the reference GEMMs run between
//! the repeats of every measurement, and each row is compared with their best rate there (also
//! shown: square 1024³ / 2048³).
//!
//! Run: `cargo run --release --example model_timing [-- <shared dir>|synthetic [repeats [pair|phi|psi]]]`
//! (`phi` / `psi`: only that network's forward+backward, `edgeconv`: only the EdgeConv node's
//! rows, `edgeconv-alone`: those rows without the reference GEMMs, for profiling).
//! Timings on a shared machine are approximate; take the best of the repeats.

// mimalloc keeps freed pages for the next step (see `neuromorph::runtime`).
#[global_allocator]
static ALLOC: mimalloc::MiMalloc = mimalloc::MiMalloc;

use std::path::PathBuf;
use std::time::Instant;

use candle_core::{DType, Device, Tensor};
use neuromorph::model::{NeuroMorph, NeuroMorphConfig, PairInput, ShapeInput};

fn shape(dir: &std::path::Path, name: &str) -> anyhow::Result<ShapeInput> {
    let mesh = neuromorph::mesh::io::read_mesh(&dir.join(name))?;
    let v = mesh.vertices_f32();
    let n = neuromorph::geometry::vertex_normals_neuromorph(&v, mesh.faces());
    Ok(ShapeInput::from_arrays(&v, &n, mesh.faces(), DType::F32, &Device::Cpu)?)
}

/// A UV sphere with `rings`·`segs` + 2 vertices (closed, genus 0; 37·54 + 2 = 2000), for runs
/// without the shared data.
fn uv_sphere(rings: usize, segs: usize, squash: f32) -> anyhow::Result<ShapeInput> {
    let mut v = vec![[0.0, 1.0, 0.0]];
    for r in 1..=rings {
        let th = std::f32::consts::PI * r as f32 / (rings + 1) as f32;
        for k in 0..segs {
            let ph = 2.0 * std::f32::consts::PI * k as f32 / segs as f32;
            v.push([th.sin() * ph.cos(), th.cos(), squash * th.sin() * ph.sin()]);
        }
    }
    v.push([0.0, -1.0, 0.0]);
    let id = |r: usize, k: usize| (1 + (r - 1) * segs + k % segs) as u32;
    let last = (rings * segs + 1) as u32;
    let mut f = Vec::new();
    for k in 0..segs {
        f.push([0, id(1, k + 1), id(1, k)]);
        f.push([last, id(rings, k), id(rings, k + 1)]);
    }
    for r in 1..rings {
        for k in 0..segs {
            f.push([id(r, k), id(r, k + 1), id(r + 1, k)]);
            f.push([id(r, k + 1), id(r + 1, k + 1), id(r + 1, k)]);
        }
    }
    let n = neuromorph::geometry::vertex_normals_neuromorph(&v, &f);
    Ok(ShapeInput::from_arrays(&v, &n, &f, DType::F32, &Device::Cpu)?)
}

/// The reference GEMM pair of one EdgeConv ([E,135]×[135,128] + [E,128]×[128,128], written into
/// unzeroed buffers as the edge layers do), timed between the repeats of every measurement.
struct Reference {
    a: Tensor,
    b: Tensor,
    c: Tensor,
    d: Tensor,
    gflop: f64,
}

impl Reference {
    fn run(&self) -> anyhow::Result<f64> {
        let t = Instant::now();
        drop(neuromorph::model::kernels::gemm::matmul(&self.a, &self.b.t()?)?);
        drop(neuromorph::model::kernels::gemm::matmul(&self.c, &self.d.t()?)?);
        Ok(t.elapsed().as_secs_f64())
    }
}

static REFERENCE: std::sync::OnceLock<Reference> = std::sync::OnceLock::new();
/// The best reference rate (GFLOP/s) seen during the last [`best`]: the machine's GEMM rate in
/// the same window as the measurement it is compared with. The machine's speed drifts by ±20 %
/// within minutes (its neighbours' load), so a rate measured once at the start is not "the same
/// machine" for a pass timed two minutes later.
static WINDOW_RATE: std::sync::Mutex<Option<f64>> = std::sync::Mutex::new(None);

/// Best of `reps` timings of `f`, each repeat followed by three runs of the reference GEMMs (once
/// they exist), whose best rate becomes [`WINDOW_RATE`].
fn best<F: FnMut() -> anyhow::Result<()>>(reps: usize, mut f: F) -> anyhow::Result<f64> {
    let (mut b, mut r) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..reps {
        let t = Instant::now();
        f()?;
        b = b.min(t.elapsed().as_secs_f64());
        // Three in a row: the first brings the operands back into cache, as they are in a
        // standalone GEMM benchmark; the best of them is the warm rate of this moment.
        if let Some(rf) = REFERENCE.get() {
            for _ in 0..3 {
                r = r.min(rf.run()?);
            }
        }
    }
    if let Some(rf) = REFERENCE.get() {
        *WINDOW_RATE.lock().unwrap() = Some(rf.gflop / r);
    }
    Ok(b)
}

fn report(what: &str, secs: f64, gflop: f64) {
    report_exec(what, secs, gflop, None);
}

/// One row: time, budget GFLOP (the FLOPs the computation needs, spec §8) and their rate; with
/// `executed`, also the FLOPs the kernels actually run (Ψ's EC0 over several frames does the
/// max's backward as dense GEMMs).
fn report_exec(what: &str, secs: f64, gflop: f64, executed: Option<f64>) {
    let rate = *WINDOW_RATE.lock().unwrap();
    let share = |g: f64| rate.map_or(String::new(), |r| format!(" ({:>3.0} % of GEMM)", 100.0 * g / secs / r));
    let exec = executed
        .map_or(String::new(), |x| format!("  | executed {x:>6.2} GFLOP {:>6.1} GFLOP/s{}", x / secs, share(x)));
    let window = rate.map_or(String::new(), |r| format!("  [reference {r:.0} GFLOP/s]"));
    println!(
        "{what:<44} {:>8.1} ms  {gflop:>6.2} GFLOP  {:>6.1} GFLOP/s{}{exec}{window}",
        secs * 1e3,
        gflop / secs,
        if gflop > 0.0 { share(gflop) } else { String::new() }
    );
}

/// Σ o ∘ w as a scalar node whose backward hands `w` on as o's gradient: the upstream gradient
/// of the timed forward+backward rows. A `(o * w).sum_all()` head instead runs a multiply, a sum
/// and, in the backward, a broadcast multiply and two gradient buffers through candle on the
/// calling thread alone (≈ 0.7 ms of the EdgeConv node's 15 ms, from per-thread samples) — time
/// of the harness, not of the network.
struct Probe(Tensor);

impl candle_core::CustomOp1 for Probe {
    fn name(&self) -> &'static str {
        "probe"
    }
    fn cpu_fwd(
        &self,
        s: &candle_core::CpuStorage,
        l: &candle_core::Layout,
    ) -> candle_core::Result<(candle_core::CpuStorage, candle_core::Shape)> {
        use rayon::prelude::*;
        let (candle_core::CpuStorage::F32(o), Some((a, b))) = (s, l.contiguous_offsets()) else {
            candle_core::bail!("probe: contiguous f32 only")
        };
        let w = self.0.flatten_all()?.to_vec1::<f32>()?;
        if b - a != w.len() {
            candle_core::bail!("probe: {} values against a gradient of {}", b - a, w.len())
        }
        let sum: f32 = o[a..b]
            .par_chunks(1 << 14)
            .zip(w.par_chunks(1 << 14))
            .map(|(o, w)| o.iter().zip(w).map(|(x, y)| x * y).sum::<f32>())
            .sum();
        Ok((candle_core::CpuStorage::F32(vec![sum]), candle_core::Shape::from(())))
    }
    fn bwd(&self, _arg: &Tensor, _res: &Tensor, grad: &Tensor) -> candle_core::Result<Option<Tensor>> {
        let g = grad.to_scalar::<f32>()?;
        Ok(Some(if g == 1.0 { self.0.clone() } else { self.0.affine(g as f64, 0.0)? }))
    }
}

/// Forward+backward through `o` with upstream gradient `w` (same shape), via [`Probe`].
fn backward_with(o: &Tensor, w: &Tensor) -> anyhow::Result<()> {
    drop(o.apply_op1(Probe(w.clone()))?.backward()?);
    Ok(())
}

/// One EdgeConv of blocks 1–4 (C′ = H + 1 + 6 = 135 inputs, H = 128) as the fused autograd node
/// alone, on the shape's graph, with random inputs and weights: the network's hot path.
fn edge_conv_rows(s: &ShapeInput, reps: usize) -> anyhow::Result<()> {
    use candle_core::Var;
    let dev = Device::Cpu;
    let (h, c) = (128usize, 135usize);
    let csr = std::sync::Arc::new(neuromorph::model::graph::Csr::new(&s.graph));
    let (n, e) = (s.graph.n as f64, s.graph.n_edges() as f64);
    let x = Var::from_tensor(&Tensor::randn(0f32, 1.0, (s.graph.n, c), &dev)?)?;
    let wp = Var::from_tensor(&(Tensor::randn(0f32, 1.0, (4 * h, c), &dev)? * 0.08)?)?;
    let w1b = Var::from_tensor(&(Tensor::randn(0f32, 1.0, (h + 2, h), &dev)? * 0.08)?)?;
    let (hf, cf) = (h as f64, c as f64);
    // Forward: [A | B] and u (3 vertex products of C′ → H), D W₀ᵇᵀ and Hd W₁ᵀ per edge. Backward
    // (budget, and what the tiles run): two products per forward one, the max's as the sparse
    // 2·n·H² pair.
    let fwd = 2.0 * (n * cf * 3.0 * hf + e * (cf * hf + hf * hf)) / 1e9;
    let bwd = 4.0 * (n * cf * 3.0 * hf + e * cf * hf + n * hf * hf) / 1e9;
    let w = Tensor::randn(0f32, 1.0, (s.graph.n, h), &dev)?;
    let t = best(reps, || {
        drop(neuromorph::model::ops::fused_edge_conv(&x, &wp, &w1b, &csr, None)?);
        Ok(())
    })?;
    report("EdgeConv node (blocks 1-4) forward", t, fwd);
    let t = best(reps, || {
        let o = neuromorph::model::ops::fused_edge_conv(&x, &wp, &w1b, &csr, None)?;
        backward_with(&o, &w)?;
        Ok(())
    })?;
    report("EdgeConv node (blocks 1-4) forward+backward", t, fwd + bwd);
    Ok(())
}

fn main() -> anyhow::Result<()> {
    neuromorph::runtime::init();
    let args: Vec<String> = std::env::args().collect();
    let shared = args.get(1).map(PathBuf::from).unwrap_or_else(|| PathBuf::from("../shared"));
    let reps: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(3);
    let dir = shared.join("fixtures/parity");
    let (x, y) = if shared.as_os_str() == "synthetic" {
        println!("synthetic UV spheres (2000 vertices)");
        (uv_sphere(37, 54, 1.0)?, uv_sphere(37, 54, 0.7)?)
    } else {
        (shape(&dir, "faust_000_n2000.off")?, shape(&dir, "faust_001_n2000.off")?)
    };
    let dev = Device::Cpu;
    let (varmap, model) = NeuroMorph::init(NeuroMorphConfig::default(), 0, DType::F32, &dev)?;
    let vars = varmap.all_vars();
    let (n, e) = (x.graph.n, x.graph.n_edges());
    println!("n = {n}, directed edges = {e}, threads: rayon {}", rayon::current_num_threads());
    let fl_phi = model.feat_module.forward_flops(n, e, 1, false) / 1e9;
    let fb_phi = fl_phi + model.feat_module.backward_flops(n, e, 1, false) / 1e9;
    let fx_phi = fl_phi + model.feat_module.backward_flops_executed(n, e, 1, false) / 1e9;
    let only_pair = args.get(3).is_some_and(|a| a == "pair");
    if args.get(3).is_some_and(|a| a == "phi") {
        // Profiling aid: Φ forward+backward only.
        let w = Tensor::randn(0f32, 1.0, (n, 128), &dev)?;
        let t = best(reps, || {
            backward_with(&model.features(&x)?, &w)?;
            Ok(())
        })?;
        report("Phi forward+backward", t, fb_phi);
        return Ok(());
    }
    if args.get(3).is_some_and(|a| a == "psi") {
        // Profiling aid: Ψ forward+backward only.
        let pi_y = y.vert.clone();
        let w3 = Tensor::randn(0f32, 1.0, (1, n, 3), &dev)?;
        let t = best(reps, || {
            backward_with(&model.interpolate(&x, &pi_y, &[1.0])?, &w3)?;
            Ok(())
        })?;
        report("Psi forward+backward, 1 frame", t, 0.0);
        return Ok(());
    }

    if args.get(3).is_some_and(|a| a == "edgeconv-alone") {
        // Profiling aid: the EdgeConv node's rows with no reference GEMMs between the repeats
        // (they would dominate a profile), so no share of the GEMM rate is printed.
        return edge_conv_rows(&x, reps);
    }

    // The reference: the per-edge products of one EdgeConv, best of many on its own first, then
    // again between the repeats of every measurement below (its window's rate is what each row
    // is compared with).
    let reference = Reference {
        a: Tensor::randn(0f32, 1.0, (e, 135), &dev)?,
        b: Tensor::randn(0f32, 1.0, (128, 135), &dev)?,
        c: Tensor::randn(0f32, 1.0, (e, 128), &dev)?,
        d: Tensor::randn(0f32, 1.0, (128, 128), &dev)?,
        gflop: 2.0 * e as f64 * 128.0 * (135.0 + 128.0) / 1e9,
    };
    let mut t = f64::INFINITY;
    for _ in 0..(3 * reps).max(15) {
        t = t.min(reference.run()?);
    }
    *WINDOW_RATE.lock().unwrap() = Some(reference.gflop / t);
    report("reference GEMMs [E,135]x[135,128] + [E,128]x[128,128]", t, reference.gflop);
    let _ = REFERENCE.set(reference);
    // The machine's GEMM rate on large square products, for comparison with the per-edge shapes.
    for m in [1024usize, 2048] {
        let p = Tensor::randn(0f32, 1.0, (m, m), &dev)?;
        let q = Tensor::randn(0f32, 1.0, (m, m), &dev)?;
        let t = best(reps.max(5), || {
            drop(neuromorph::model::kernels::gemm::matmul(&p, &q)?);
            Ok(())
        })?;
        report(&format!("square GEMM {m}x{m}x{m}"), t, 2.0 * (m as f64).powi(3) / 1e9);
    }

    if args.get(3).is_some_and(|a| a == "edgeconv") {
        // The EdgeConv node alone, against the reference.
        return edge_conv_rows(&x, reps);
    }
    if !only_pair {
        edge_conv_rows(&x, reps)?;
        let t = best(reps, || {
            model.features(&x)?;
            Ok(())
        })?;
        report("Phi forward", t, fl_phi);
        let w = Tensor::randn(0f32, 1.0, (n, 128), &dev)?;
        let t = best(reps, || backward_with(&model.features(&x)?, &w))?;
        report_exec("Phi forward+backward", t, fb_phi, Some(fx_phi));
        let t = best(1.max(reps / 2), || {
            model.features_reference(&x)?;
            Ok(())
        })?;
        report("Phi forward (naive reference)", t, 0.0);

        let pi_y = y.vert.narrow(0, 0, n)?.contiguous()?;
        for frames in [1usize, 2, 4] {
            let times: Vec<f64> = (1..=frames).map(|k| k as f64 / frames as f64).collect();
            let fl = model.rn_ec.forward_flops(n, e, frames, true) / 1e9;
            let fb = fl + model.rn_ec.backward_flops(n, e, frames, true) / 1e9;
            let fx = fl + model.rn_ec.backward_flops_executed(n, e, frames, true) / 1e9;
            let t = best(reps, || {
                model.interpolate(&x, &pi_y, &times)?;
                Ok(())
            })?;
            report(&format!("Psi forward, {frames} frame(s)"), t, fl);
            let w3 = Tensor::randn(0f32, 1.0, (frames, n, 3), &dev)?;
            let t = best(reps, || {
                let fr = model.interpolate(&x, &pi_y, &times)?;
                backward_with(&fr, &w3)?;
                Ok(())
            })?;
            report_exec(&format!("Psi forward+backward, {frames} frame(s)"), t, fb, Some(fx));
        }
    }

    // The matcher: Π and Π_inv with their scores (two [n,128]×[128,n] GEMMs forward, four in
    // the backward), from fixed features, under an alignment-like loss.
    let (fxv, fyv) = (
        candle_core::Var::from_tensor(&model.features(&x)?.detach())?,
        candle_core::Var::from_tensor(&model.features(&y)?.detach())?,
    );
    let score_gflop = 2.0 * (n * y.graph.n * model.config.hidden) as f64 / 1e9;
    let t = best(reps, || {
        neuromorph::model::matcher::soft_correspondence(&fxv, &fyv, model.config.sigma)?;
        Ok(())
    })?;
    report("matcher forward (Π, Π_inv)", t, 2.0 * score_gflop);
    let t = best(reps, || {
        let (p, q) = neuromorph::model::matcher::soft_correspondence(&fxv, &fyv, model.config.sigma)?;
        let loss =
            ((p.matmul(&y.vert)? - &x.vert)?.sqr()?.sum_all()? + (q.matmul(&x.vert)? - &y.vert)?.sqr()?.sum_all()?)?;
        drop(loss.backward()?);
        Ok(())
    })?;
    report("matcher forward+backward", t, 6.0 * score_gflop);

    // A pair step, network only (alignment-like stand-in loss), then with a stand-in geodesic
    // term 50·mean((Π D Πᵀ − D)²) of the real one's cost (symmetric D; 6 cubic GEMMs by autograd).
    let d = Tensor::rand(0f32, 1.0, (n, n), &dev)?;
    let d = ((&d + d.t()?)? * 0.5)?;
    let input = PairInput { x: x.clone(), y: y.clone(), num_timesteps: 0 };
    // Budget of the pair: Φ twice, Ψ, and the matcher's scores (forward and backward, 3 products
    // of 2·n·m·C at the least; 6 run).
    let fl_pair = 2.0 * fb_phi
        + (model.rn_ec.forward_flops(n, e, 1, true) + model.rn_ec.backward_flops(n, e, 1, true)) / 1e9
        + 3.0 * score_gflop;
    for geo in [false, true] {
        let mut fwd_t = f64::INFINITY;
        let t = best(reps, || {
            let t0 = Instant::now();
            let out = model.forward(&input)?;
            let x1 = out.frames.squeeze(0)?;
            let mut loss =
                ((&out.pi_y - &x1)?.sqr()?.sum_all()? + (&y.vert - out.pi_inv.matmul(&x1)?)?.sqr()?.sum_all()?)?;
            if geo {
                loss = (loss + ((out.pi.matmul(&d)?.matmul(&out.pi.t()?)? - &d)?.sqr()?.mean_all()? * 50.0)?)?;
            }
            fwd_t = fwd_t.min(t0.elapsed().as_secs_f64());
            let grads = loss.backward()?;
            let n_grads = vars.iter().filter(|v| grads.get(v).is_some()).count();
            anyhow::ensure!(n_grads == vars.len(), "only {n_grads} of {} parameters got a gradient", vars.len());
            Ok(())
        })?;
        let cubic = if geo { 6.0 * 2.0 * (n as f64).powi(3) / 1e9 } else { 0.0 };
        let what = if geo { "pair fwd+bwd, T=1, + stand-in geodesic loss" } else { "pair fwd+bwd, T=1, network only" };
        println!("{what}: forward {:.1} ms", fwd_t * 1e3);
        report(what, t, fl_pair + cubic);
    }
    Ok(())
}

//! Times the loss terms (forward + backward) on the decimated FAUST pair of the parity fixtures:
//! the geodesic loss through its custom op vs plain autograd, and the batched ARAP path loss.
//!
//! ```text
//! RAYON_NUM_THREADS=2 CANDLE_NUM_THREADS=2 cargo run --release --example loss_timing [shared-dir] [sizes, e.g. 1000,2000]
//! ```
//! Protocol: 2 warm-ups, median of 5. n = 2000 has no stored D; the Euclidean distance matrix of
//! the vertices stands in (same FLOPs).

// mimalloc keeps freed pages for the next step (see `neuromorph::runtime`).
#[global_allocator]
static ALLOC: mimalloc::MiMalloc = mimalloc::MiMalloc;

use std::time::Instant;

use anyhow::{Context, Result};
use candle_core::{DType, Device, Tensor, Var};
use neuromorph::model::loss::{arap_path_loss, geodesic_loss, geodesic_loss_plain, ArapGraph};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn median_secs(mut f: impl FnMut() -> Result<()>) -> Result<f64> {
    for _ in 0..2 {
        f()?;
    }
    let mut t = Vec::new();
    for _ in 0..5 {
        let s = Instant::now();
        f()?;
        t.push(s.elapsed().as_secs_f64());
    }
    t.sort_by(|a, b| a.total_cmp(b));
    Ok(t[2])
}

fn euclidean_distances(v: &Tensor) -> Result<Tensor> {
    let d = v.unsqueeze(1)?.broadcast_sub(&v.unsqueeze(0)?)?.sqr()?.sum(2)?.sqrt()?;
    Ok(d)
}

fn main() -> Result<()> {
    neuromorph::runtime::init();
    let shared = std::env::args().nth(1).unwrap_or_else(|| "../shared".into());
    let sizes: Vec<usize> = match std::env::args().nth(2) {
        Some(s) => s.split(',').map(|x| x.parse()).collect::<Result<_, _>>()?,
        None => vec![1000, 2000],
    };
    let path = format!("{shared}/fixtures/parity/faust_000_001_n1000_n2000_inputs.safetensors");
    let fx = candle_core::safetensors::load(&path, &Device::Cpu).with_context(|| path.clone())?;
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    println!("| n | term | variant | fwd+bwd median (s) |");
    println!("|---|---|---|---|");
    for n in sizes {
        let get = |k: &str| fx.get(&format!("n{n}.{k}")).cloned().with_context(|| format!("n{n}.{k}"));
        let x = get("X.vert")?;
        let y = get("Y.vert")?;
        let (d_x, d_y) = match (get("X.D"), get("Y.D")) {
            (Ok(a), Ok(b)) => (a, b),
            _ => (euclidean_distances(&x)?, euclidean_distances(&y)?),
        };
        // Π as the matcher builds it: softmax(100·cos) of unit 128-d features (random here).
        let feat = |rng: &mut ChaCha8Rng| -> Result<Tensor> {
            let f: Vec<f32> = (0..n * 128).map(|_| rng.gen_range(-1.0..1.0)).collect();
            let f = Tensor::from_vec(f, (n, 128), &Device::Cpu)?;
            Ok(f.broadcast_div(&f.sqr()?.sum_keepdim(1)?.sqrt()?)?)
        };
        let (fx_, fy_) = (feat(&mut rng)?, feat(&mut rng)?);
        let logits = Var::from_tensor(&fx_.matmul(&fy_.t()?)?)?;
        let a = Tensor::randn(0f32, 1.0, (n, n), &Device::Cpu)?;
        let t = median_secs(|| {
            a.matmul(&a)?;
            Ok(())
        })?;
        println!("| {n} | (one {n}³ f32 matmul, for scale) | candle | {t:.3} |");
        for (name, fast) in [("custom op (3 cubic matmuls)", true), ("plain autograd", false)] {
            let t = median_secs(|| {
                let pi = candle_nn::ops::softmax(&(logits.as_tensor() * 100.0)?, 1)?;
                let l = if fast {
                    geodesic_loss(&pi, &d_y, &d_x, 50.0)?
                } else {
                    geodesic_loss_plain(&pi, &d_y, &d_x, 50.0)?
                };
                let g = l.backward()?;
                g.get(logits.as_tensor()).context("no gradient")?;
                Ok(())
            })?;
            println!("| {n} | geodesic | {name} | {t:.3} |");
        }
        let faces: Vec<[u32; 3]> =
            get("X.faces")?.to_vec2::<i64>()?.into_iter().map(|f| [f[0] as u32, f[1] as u32, f[2] as u32]).collect();
        let graph = ArapGraph::from_faces(n, &faces)?;
        for frames in [1usize, 2, 4, 8] {
            let noise = Tensor::randn(0f32, 0.01, (frames, n, 3), &Device::Cpu)?;
            let fr = Var::from_tensor(&x.unsqueeze(0)?.broadcast_add(&noise)?.to_dtype(DType::F32)?)?;
            let t = median_secs(|| {
                let l = arap_path_loss(&x, fr.as_tensor(), &graph)?;
                l.backward()?;
                Ok(())
            })?;
            println!("| {n} | ARAP path ({} calls) | batched | {t:.4} |", 2 * frames);
        }
    }
    Ok(())
}

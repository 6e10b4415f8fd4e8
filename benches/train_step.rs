//! One NeuroMorph training step (forward + loss + backward of one pair, no optimiser step) on
//! FAUST_r 000 → 001 decimated to n = 1000 and 2000 (`../shared/fixtures/parity/*.off`), for
//! num_timesteps 0 (λ_geo = 50), 1, 3 and 7 (λ_geo = 0), as in the training schedule.
//!
//! `RAYON_NUM_THREADS=2 cargo bench --features bench --bench train_step`
//!
//! Criterion's statistics, 10 samples per setting (a few minutes in all). The official protocol
//! (median of 5 after 2 warm-ups, peak memory) is `examples/train_step.rs`. The geodesic term uses
//! the fixture's exact D at n = 1000 and the Euclidean distance matrix at n = 2000 (no stored D;
//! same shape, same cost). `NEUROMORPH_SHARED` overrides the shared folder.

// The allocator the `neuromorph` binary uses (see `neuromorph::runtime`).
#[global_allocator]
static ALLOC: mimalloc::MiMalloc = mimalloc::MiMalloc;

use std::path::{Path, PathBuf};

use candle_core::{DType, Device, Tensor};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use neuromorph::model::loss::{neuromorph_loss, ArapGraph, LossConfig, LossInputs, LAMBDA_GEO};
use neuromorph::model::{NeuroMorph, NeuroMorphConfig, PairInput, ShapeInput};

fn shared() -> PathBuf {
    std::env::var_os("NEUROMORPH_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared"))
}

struct Pair {
    vx: Vec<[f32; 3]>,
    vy: Vec<[f32; 3]>,
    fx: Vec<[u32; 3]>,
    fy: Vec<[u32; 3]>,
    dx: Tensor,
    dy: Tensor,
}

fn euclidean(v: &[[f32; 3]]) -> Tensor {
    let n = v.len();
    let t = Tensor::from_vec(v.iter().flatten().copied().collect::<Vec<f32>>(), (n, 3), &Device::Cpu).unwrap();
    t.unsqueeze(1)
        .unwrap()
        .broadcast_sub(&t.unsqueeze(0).unwrap())
        .unwrap()
        .sqr()
        .unwrap()
        .sum(2)
        .unwrap()
        .sqrt()
        .unwrap()
}

fn load(dir: &Path, n: usize) -> Option<Pair> {
    let read = |s: &str| neuromorph::mesh::io::read_mesh(&dir.join(format!("faust_{s}_n{n}.off"))).ok();
    let (mx, my) = (read("000")?, read("001")?);
    let (vx, vy) = (mx.vertices_f32(), my.vertices_f32());
    let stored =
        candle_core::safetensors::load(dir.join("faust_000_001_n1000_n2000_inputs.safetensors"), &Device::Cpu).ok();
    let d = |k: &str, v: &[[f32; 3]]| {
        stored
            .as_ref()
            .and_then(|m| m.get(&format!("n{n}.{k}.D")).cloned())
            .filter(|t| t.dims() == [v.len(), v.len()])
            .unwrap_or_else(|| euclidean(v))
    };
    Some(Pair { dx: d("X", &vx), dy: d("Y", &vy), vx, vy, fx: mx.faces().to_vec(), fy: my.faces().to_vec() })
}

fn step(model: &NeuroMorph, p: &Pair, num_timesteps: usize) -> f32 {
    let shape = |v: &[[f32; 3]], f: &[[u32; 3]]| {
        ShapeInput::from_arrays(v, &neuromorph::geometry::vertex_normals_neuromorph(v, f), f, DType::F32, &Device::Cpu)
            .unwrap()
    };
    let (x, y) = (shape(&p.vx, &p.fx), shape(&p.vy, &p.fy));
    let graph = ArapGraph::from_faces(p.vx.len(), &p.fx).unwrap();
    let out = model.forward(&PairInput { x: x.clone(), y: y.clone(), num_timesteps }).unwrap();
    let cfg = LossConfig { lambda_geo: if num_timesteps == 0 { LAMBDA_GEO } else { 0.0 }, ..LossConfig::default() };
    let inputs = LossInputs {
        x: &x.vert,
        y: &y.vert,
        frames: &out.frames,
        pi_y: &out.pi_y,
        pi: &out.pi,
        pi_inv: &out.pi_inv,
        graph: &graph,
        distances: Some((&p.dx, &p.dy)),
    };
    let terms = neuromorph_loss(&inputs, &cfg).unwrap();
    let grads = terms.total.backward().unwrap();
    drop(grads);
    terms.total.to_scalar::<f32>().unwrap()
}

fn bench(c: &mut Criterion) {
    neuromorph::runtime::init();
    let dir = shared().join("fixtures/parity");
    let (_varmap, model) = NeuroMorph::init(NeuroMorphConfig::default(), 0, DType::F32, &Device::Cpu).unwrap();
    let mut group = c.benchmark_group("train_step");
    group.sample_size(10);
    for n in [1000, 2000] {
        let Some(pair) = load(&dir, n) else {
            eprintln!("skipped: faust_00{{0,1}}_n{n}.off not found under {}", dir.display());
            continue;
        };
        for t in [0usize, 1, 3, 7] {
            let id = BenchmarkId::new(format!("n{n}"), format!("T{t}{}", if t == 0 { "_geo50" } else { "" }));
            group.bench_function(id, |b| b.iter(|| step(&model, &pair, t)));
        }
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

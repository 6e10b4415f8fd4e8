#[global_allocator]
static ALLOC: mimalloc::MiMalloc = mimalloc::MiMalloc;
use candle_core::{Device, Tensor};
use std::time::Instant;
fn best<F: FnMut() -> anyhow::Result<()>>(reps: usize, mut f: F) -> anyhow::Result<f64> {
    let mut b = f64::INFINITY;
    for _ in 0..reps { let t = Instant::now(); f()?; b = b.min(t.elapsed().as_secs_f64()); }
    Ok(b)
}
fn main() -> anyhow::Result<()> {
    neuromorph::runtime::init();
    let dev = Device::Cpu;
    let e = 11988usize;
    let gq = Tensor::randn(0f32, 1.0, (e, 128), &dev)?;
    let hd = Tensor::randn(0f32, 1.0, (e, 128), &dev)?;
    let w = Tensor::randn(0f32, 1.0, (128, 128), &dev)?;
    let fl = 2.0 * e as f64 * 128.0 * 128.0 / 1e9;
    for _ in 0..2 {
    let t = best(20, || { drop(gq.matmul(&w)?); Ok(()) })?;
    println!("[E,H]x[H,H]        {:.2} ms {:.0} GFLOP/s", t*1e3, fl/t);
    let t = best(20, || { drop(gq.t()?.matmul(&hd)?); Ok(()) })?;
    println!("[E,H]^T x [E,H]    {:.2} ms {:.0} GFLOP/s", t*1e3, fl/t);
    let t = best(20, || { drop(gq.t()?.contiguous()?.matmul(&hd)?); Ok(()) })?;
    println!("contig T then mm   {:.2} ms {:.0} GFLOP/s", t*1e3, fl/t);
    let t = best(20, || {
        let h = e / 2;
        let (a, b) = rayon::join(|| gq.narrow(0,0,h).unwrap().t().unwrap().matmul(&hd.narrow(0,0,h).unwrap()).unwrap(),
                                 || gq.narrow(0,h,e-h).unwrap().t().unwrap().matmul(&hd.narrow(0,h,e-h).unwrap()).unwrap());
        drop((a + b)?); Ok(()) })?;
    println!("split-K join       {:.2} ms {:.0} GFLOP/s", t*1e3, fl/t);
    }
    Ok(())
}

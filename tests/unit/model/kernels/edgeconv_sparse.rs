//! Unit tests of `src/model/kernels/edgeconv_sparse.rs`.

use rand::{Rng, SeedableRng};

use crate::model::graph::ring_test_graph;
use neuromorph::model::kernels::edgeconv_sparse::*;

/// On an AVX-512 build the 64-column blocks go through the 512-bit kernels: they must give the
/// portable kernels' values bit for bit (same chains, same order), at a width with two blocks
/// and single columns after them, on a tile with a target without edges.
#[test]
fn dispatched_products_equal_the_portable_kernels_bit_for_bit() {
    let n = 150;
    let csr = ring_test_graph(n);
    let mut rng = rand::rngs::StdRng::seed_from_u64(11);
    for h in [64usize, 133] {
        let nt = 100;
        let m = csr.offsets[nt] as usize;
        let g: Vec<f32> = (0..n * h).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let arg: Vec<u32> = (0..n * h)
            .map(|k| {
                let s = csr.seg(k / h);
                if s.is_empty() {
                    u32::MAX
                } else {
                    rng.gen_range(s.start..s.end) as u32
                }
            })
            .collect();
        let hd_t: Vec<f32> = (0..m * h).map(|_| rng.gen_range(-0.5f32..1.0).max(0.0)).collect();
        let w1: Vec<f32> = (0..h * h).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let b = SparseIn { g: &g, arg: &arg, hd_t: &hd_t, w1: &w1 };
        let (mut gw1_a, mut gu_a, mut dp_a) = (vec![0.5f32; h * h], vec![0.0f32; nt * h], Vec::new());
        let dp_a = sparse_dq_products(&b, &csr, 0..nt, 0, h, &mut gw1_a, &mut gu_a, &mut dp_a).to_vec();

        let pk = Picks::new(&g, &arg, 0..nt, 0, m, h);
        let (mut gw1_b, mut gu_b, mut dp_b) = (vec![0.5f32; h * h], vec![0.0f32; nt * h], vec![0.0f32; m * h]);
        let mut cb = 0;
        while h - cb >= 64 {
            sparse_dp_block::<f32, 64>(&pk, &w1, &hd_t, &mut dp_b, &mut gu_b, &csr, 0, 0, h, cb);
            sparse_dw1_block::<f32, 64>(&g, &arg, 0..nt, 0, m, &hd_t, &mut gw1_b, h, cb);
            cb += 64;
        }
        while cb < h {
            sparse_dp_block::<f32, 1>(&pk, &w1, &hd_t, &mut dp_b, &mut gu_b, &csr, 0, 0, h, cb);
            sparse_dw1_block::<f32, 1>(&g, &arg, 0..nt, 0, m, &hd_t, &mut gw1_b, h, cb);
            cb += 1;
        }
        assert_eq!(dp_a, dp_b, "∂P at H = {h}");
        assert_eq!(gu_a, gu_b, "∂u at H = {h}");
        assert_eq!(gw1_a, gw1_b, "∂W₁ at H = {h}");
        // And the values are not all trivial: the picks reach ∂P and ∂W₁.
        assert!(dp_a.iter().filter(|v| **v != 0.0).count() > m * h / 4);
        assert!(gw1_a.iter().filter(|v| **v != 0.5).count() > h * h / 2);
    }
}

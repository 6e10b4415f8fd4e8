//! Geodesic error of a perturbed ground-truth map against the same error computed with exact
//! polyhedral geodesics (pygeodesic MMP, `tests/oracle/geodesic_error_oracle.py`) on FAUST_r
//! test pairs: every template point of a strided subset is moved to a random vertex 1–5 rings
//! from its true image, the map's errors are computed by the evaluation code (fast-marching rows
//! on the full-resolution target, ÷ √area) and compared with the exact ones.

use crate::common;

use std::collections::HashSet;
use std::process::Command;

use neuromorph::eval::geodesic_error::{geodesic_errors, GeodesicStore};
use neuromorph::geometry::geodesic::GeodesicMethod;
use neuromorph::mesh::io::{read_mesh, read_vts, IndexBase};
use neuromorph::mesh::{Mesh, Topology};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const PAIRS: [(&str, &str); 3] = [("080", "081"), ("085", "092"), ("097", "083")];
const N_POINTS: usize = 24;
const MAX_RINGS: usize = 5;

/// A random vertex at ring distance 1..=max_rings from `v` (breadth-first rings).
fn random_nearby(topo: &Topology, v: u32, max_rings: usize, rng: &mut ChaCha8Rng) -> u32 {
    let mut seen: HashSet<u32> = HashSet::from([v]);
    let mut ring = vec![v];
    let mut candidates = Vec::new();
    for _ in 0..max_rings {
        let mut next = Vec::new();
        for &u in &ring {
            for &w in topo.neighbors.of(u as usize) {
                if seen.insert(w) {
                    next.push(w);
                }
            }
        }
        candidates.extend_from_slice(&next);
        ring = next;
    }
    candidates[rng.gen_range(0..candidates.len())]
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn perturbed_ground_truth_matches_exact_geodesics() {
    let Some(shared) = common::shared_dir() else { return common::skip("../shared not found") };
    let Some(py) = common::oracle_python() else { return common::skip("oracle python not found") };
    let faust = shared.join("data/faust_r");
    let tmp = tempfile::tempdir().unwrap();
    let store = GeodesicStore::new(GeodesicMethod::FastMarching, None, false);
    let mut rng = ChaCha8Rng::seed_from_u64(2021);
    for (s, t) in PAIRS {
        let target_path = faust.join(format!("shapes/{t}.off"));
        let target: Mesh = read_mesh(&target_path).unwrap();
        assert!(Topology::of(&target).unreferenced.is_empty(), "pygeodesic needs a clean mesh");
        let vs = read_vts(&faust.join(format!("correspondences/{s}.vts")), IndexBase::Zero).unwrap();
        let vt = read_vts(&faust.join(format!("correspondences/{t}.vts")), IndexBase::Zero).unwrap();
        assert_eq!(vs.len(), vt.len());
        let topo = Topology::of(&target);
        // Strided template points; the map moves each true image a few rings away.
        let ks: Vec<usize> = (0..N_POINTS).map(|i| i * vs.len() / N_POINTS).collect();
        let truth: Vec<u32> = ks.iter().map(|&k| vt[k]).collect();
        let predicted: Vec<u32> = truth.iter().map(|&v| random_nearby(&topo, v, MAX_RINGS, &mut rng)).collect();
        let (rows, _) = store.rows(t, &target, &truth).unwrap();
        let ours = geodesic_errors(&rows, &truth, &predicted).unwrap().errors;

        let pairs_json = tmp.path().join(format!("{s}_{t}.json"));
        let out_json = tmp.path().join(format!("{s}_{t}_out.json"));
        let pairs: Vec<[u32; 2]> = truth.iter().zip(&predicted).map(|(&a, &b)| [a, b]).collect();
        std::fs::write(&pairs_json, serde_json::json!({ "pairs": pairs }).to_string()).unwrap();
        let script = common::repo_root().join("tests/oracle/geodesic_error_oracle.py");
        let st = Command::new(&py).arg(&script).arg(&target_path).arg(&pairs_json).arg(&out_json).status().unwrap();
        assert!(st.success(), "oracle failed");
        let res: serde_json::Value = serde_json::from_slice(&std::fs::read(&out_json).unwrap()).unwrap();
        let exact: Vec<f64> = res["errors"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        let area = res["area"].as_f64().unwrap();
        assert!((rows.sqrt_area() - area.sqrt()).abs() < 1e-9 * area.sqrt(), "total area differs");

        let mean_ours = ours.iter().sum::<f64>() / ours.len() as f64;
        let mean_exact = exact.iter().sum::<f64>() / exact.len() as f64;
        let rel_mean = (mean_ours - mean_exact).abs() / mean_exact;
        let worst = ours.iter().zip(&exact).map(|(a, b)| (a - b).abs() / b).fold(0.0, f64::max);
        println!(
            "{s} → {t}: {} points, mean error ours {mean_ours:.5}, exact {mean_exact:.5}, relative difference of the \
             mean {:.3}%, worst point {:.2}% (oracle cpu {:.1} s)",
            ours.len(),
            100.0 * rel_mean,
            100.0 * worst,
            res["cpu_s"].as_f64().unwrap_or(0.0)
        );
        assert!(
            rel_mean < 0.02,
            "{s} → {t}: mean geodesic error differs by {:.2}% from the exact one",
            100.0 * rel_mean
        );
        assert!(worst < 0.10, "{s} → {t}: a point differs by {:.1}%", 100.0 * worst);
    }
}

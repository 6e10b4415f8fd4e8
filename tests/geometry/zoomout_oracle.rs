//! ZoomOut against a plain numpy/scipy reference (`tests/oracle/zoomout_ref.py`: its own
//! Laplacian, scipy eigenpairs, the same k schedule and tie rule) on three FAUST_r test pairs,
//! both started from the same 3-D nearest-neighbour map file. The refined maps must agree on
//! ≥ 99 % of the vertices, and refining must bring the ground-truth points (`.vts`) closer.

use crate::common;

use std::process::Command;
use std::time::Instant;

use neuromorph::eval::baselines::nearest_neighbour_map;
use neuromorph::geometry::spectral::{laplace_eigen, zoomout, EigenOptions, ZoomOutSchedule};
use neuromorph::geometry::total_area;
use neuromorph::mesh::io::{read_mesh, read_point_map, read_vts, IndexBase};
use neuromorph::mesh::Mesh;

/// (source, target).
const PAIRS: [(&str, &str); 3] = [("080", "081"), ("082", "085"), ("090", "095")];

/// Mean Euclidean distance (÷ √area of the target) between the mapped and the true image of
/// every ground-truth point, and the fraction landing within 0.05.
fn gt_error(map: &[u32], target: &Mesh, vs: &[u32], vt: &[u32]) -> (f64, f64) {
    let sq = total_area(target).sqrt();
    let v = target.vertices();
    let errs: Vec<f64> =
        vs.iter().zip(vt).map(|(&a, &b)| (v[map[a as usize] as usize] - v[b as usize]).norm() / sq).collect();
    let mean = errs.iter().sum::<f64>() / errs.len() as f64;
    (mean, errs.iter().filter(|&&e| e <= 0.05).count() as f64 / errs.len() as f64)
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn zoomout_matches_the_numpy_reference_on_faust_pairs() {
    let Some(shared) = common::shared_dir() else { return common::skip("../shared not found") };
    let Some(py) = common::oracle_python() else { return common::skip("oracle python not found") };
    let faust = shared.join("data/faust_r");
    if !faust.join("shapes/080.off").is_file() {
        return common::skip("FAUST_r shapes missing");
    }
    let tmp = tempfile::tempdir().unwrap();
    let sched = ZoomOutSchedule::default();
    let opts = EigenOptions::with_k(sched.k_final);
    for (s, t) in PAIRS {
        let (sp, tp) = (faust.join(format!("shapes/{s}.off")), faust.join(format!("shapes/{t}.off")));
        let (src, tgt) = (read_mesh(&sp).unwrap(), read_mesh(&tp).unwrap());
        let init = nearest_neighbour_map(&src, &tgt).unwrap();
        let init_path = tmp.path().join(format!("{s}_to_{t}.nn"));
        init.write(&init_path).unwrap();
        let t0 = Instant::now();
        let (es, et) = (laplace_eigen(&src, &opts).unwrap(), laplace_eigen(&tgt, &opts).unwrap());
        let eig_s = t0.elapsed().as_secs_f64();
        let (ours, stats) = zoomout(&et, &es, init.as_slice(), &sched).unwrap();

        let ref_path = tmp.path().join(format!("{s}_to_{t}.ref"));
        let script = common::repo_root().join("tests/oracle/zoomout_ref.py");
        let t1 = Instant::now();
        let st = Command::new(&py)
            .arg(&script)
            .arg(&tp)
            .arg(&sp)
            .arg(&init_path)
            .args([sched.k_init, sched.k_final, sched.step].map(|k| k.to_string()))
            .arg(&ref_path)
            .status()
            .unwrap();
        assert!(st.success(), "reference failed on {s} → {t}");
        let py_s = t1.elapsed().as_secs_f64();
        let theirs = read_point_map(&ref_path, IndexBase::Zero).unwrap();
        assert_eq!(theirs.len(), ours.len());
        let same = ours.iter().zip(&theirs).filter(|(a, b)| a == b).count() as f64 / ours.len() as f64;

        let vs = read_vts(&faust.join(format!("correspondences/{s}.vts")), IndexBase::Zero).unwrap();
        let vt = read_vts(&faust.join(format!("correspondences/{t}.vts")), IndexBase::Zero).unwrap();
        let (nn_err, nn_hit) = gt_error(init.as_slice(), &tgt, &vs, &vt);
        let (zo_err, zo_hit) = gt_error(&ours, &tgt, &vs, &vt);
        println!(
            "{s} → {t}: {:.2}% of vertices equal to the reference; ground truth (Euclidean ÷ √area): NN mean {nn_err:.4} \
             ({:.1}% ≤ 0.05) → refined {zo_err:.4} ({:.1}%); Rust eigen {eig_s:.2} s (2 shapes), ZoomOut {:.2} s \
             ({:.0} GFLOP); reference {py_s:.1} s",
            100.0 * same,
            100.0 * nn_hit,
            100.0 * zo_hit,
            stats.seconds,
            stats.flops / 1e9
        );
        assert!(same >= 0.99, "{s} → {t}: only {:.2}% equal", 100.0 * same);
        assert!(zo_err < 0.8 * nn_err, "{s} → {t}: refining did not help ({nn_err} → {zo_err})");
        assert!(zo_hit > nn_hit, "{s} → {t}: fewer points within 0.05 ({nn_hit} → {zo_hit})");
    }
}

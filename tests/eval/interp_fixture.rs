//! Interpolation metrics against the golden values of the official evaluation code
//! (`../shared/fixtures/interp_metrics/faust_reg_000_001.*`: a linear blend between two FAUST
//! registrations, 5 frames; see the JSON sidecar for every tensor).

use crate::common;

use neuromorph::eval::interpolation::{
    chamfer_one_sided, chamfer_symmetric, conformal_distortion_per_triangle, conformal_distortion_sequence,
    nearest_distances, signed_volume, volume_change, TriangleSampling,
};
use neuromorph::math::Vec3;
use neuromorph::mesh::Mesh;
use safetensors::{Dtype, SafeTensors};
use serde_json::Value;

struct Fixture {
    json: Value,
    reference: Mesh,
    frames: Vec<Vec<Vec3>>,
    y: Vec<Vec3>,
    per_tri_t05_f64: Vec<f64>,
    sample_idx: Vec<Vec<usize>>,
    sampled_f32: Vec<Vec<f64>>,
    chamfer_per_vertex_f32: Vec<Vec<f64>>,
}

fn floats(st: &SafeTensors, name: &str) -> (Vec<f64>, Vec<usize>) {
    let t = st.tensor(name).unwrap_or_else(|e| panic!("{name}: {e}"));
    let d = t.data();
    let v = match t.dtype() {
        Dtype::F32 => d.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap()) as f64).collect(),
        Dtype::F64 => d.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap())).collect(),
        Dtype::I64 => d.chunks_exact(8).map(|c| i64::from_le_bytes(c.try_into().unwrap()) as f64).collect(),
        other => panic!("{name}: unexpected dtype {other:?}"),
    };
    (v, t.shape().to_vec())
}

fn load() -> Option<Fixture> {
    let Some(shared) = common::shared_dir() else {
        common::skip("../shared (interpolation-metric fixture) not found");
        return None;
    };
    let dir = shared.join("fixtures/interp_metrics");
    let json: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("faust_reg_000_001.json")).unwrap()).unwrap();
    let bytes = std::fs::read(dir.join("faust_reg_000_001.safetensors")).unwrap();
    let st = SafeTensors::deserialize(&bytes).unwrap();
    let (f, fs) = floats(&st, "faces");
    assert_eq!(fs[1], 3);
    let faces: Vec<[u32; 3]> = f.chunks_exact(3).map(|c| [c[0] as u32, c[1] as u32, c[2] as u32]).collect();
    let (fr, frs) = floats(&st, "frames");
    let (t, n) = (frs[0], frs[1]);
    let frames: Vec<Vec<Vec3>> = (0..t)
        .map(|k| fr[k * n * 3..(k + 1) * n * 3].chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect())
        .collect();
    let reference = Mesh::new(frames[0].clone(), faces).unwrap();
    let (yv, _) = floats(&st, "Y.vert");
    let y = yv.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect();
    let rows = |name: &str| -> Vec<Vec<f64>> {
        let (v, s) = floats(&st, name);
        v.chunks_exact(s[1]).map(|c| c.to_vec()).collect()
    };
    let sample_idx = rows("official.distortion_sample_idx")
        .into_iter()
        .map(|r| r.into_iter().map(|x| x as usize).collect())
        .collect();
    Some(Fixture {
        per_tri_t05_f64: floats(&st, "exact.distortion_per_tri_t0.5_f64").0,
        sampled_f32: rows("official.distortion_sampled"),
        chamfer_per_vertex_f32: rows("exact.chamfer_per_vertex_f32"),
        sample_idx,
        json,
        reference,
        frames,
        y,
    })
}

fn list(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn conformal_distortion_matches_official_exact_and_sampled() {
    let Some(fx) = load() else { return };
    let exact = &fx.json["scalars"]["exact"];

    // Per triangle, frame t = 0.5, against the independent float64 implementation.
    let ours = conformal_distortion_per_triangle(&fx.reference, &fx.frames[2]).unwrap();
    assert_eq!(ours.len(), fx.per_tri_t05_f64.len());
    let mut worst_tri = 0f64;
    for (f, (a, b)) in ours.iter().zip(&fx.per_tri_t05_f64).enumerate() {
        assert!((a - b).abs() <= 1e-4 * b.abs() + 1e-12, "face {f}: {a} vs golden {b}");
        worst_tri = worst_tri.max((a - b).abs() / b.abs().max(1e-12));
    }
    let clamped = ours.iter().filter(|&&v| v == 10.0).count();
    assert!(clamped > ours.len() / 10, "the fixture frame should reach the clamp (got {clamped})");

    // Exact per-frame and sequence means.
    let seq = conformal_distortion_sequence(&fx.reference, &fx.frames, &TriangleSampling::All).unwrap();
    let golden = list(&exact["distortion_mean_per_frame_f64_own"]);
    let mut worst_frame = 0f64;
    for (k, (a, b)) in seq.per_frame.iter().zip(&golden).enumerate() {
        assert!(rel(*a, *b) <= 1e-4, "frame {k}: {a} vs golden {b}");
        worst_frame = worst_frame.max(rel(*a, *b));
    }
    let gm = exact["distortion_mean_f64_own"].as_f64().unwrap();
    assert!(rel(seq.mean, gm) <= 1e-4, "sequence mean {} vs {gm}", seq.mean);

    // The official sampled estimator at the official draws (golden values are float32 internals,
    // whose per-triangle values differ from float64 by up to ~4e-4).
    let sampled =
        conformal_distortion_sequence(&fx.reference, &fx.frames, &TriangleSampling::Indices(&fx.sample_idx)).unwrap();
    let off = &fx.json["scalars"]["official_sampled"];
    for (k, row) in fx.sampled_f32.iter().enumerate() {
        let values = conformal_distortion_per_triangle(&fx.reference, &fx.frames[k]).unwrap();
        for (s, (&i, &g)) in fx.sample_idx[k].iter().zip(row).enumerate() {
            assert!((values[i] - g).abs() <= 1e-3, "frame {k} sample {s} (face {i}): {} vs official {g}", values[i]);
        }
    }
    for (k, (a, b)) in sampled.per_frame.iter().zip(list(&off["distortion_mean_per_frame"])).enumerate() {
        assert!((a - b).abs() <= 2e-4 * b.abs() + 1e-5, "sampled frame {k}: {a} vs official {b}");
    }
    let om = off["distortion_mean"].as_f64().unwrap();
    assert!(rel(sampled.mean, om) <= 1e-4, "sampled mean {} vs official {om}", sampled.mean);
    println!(
        "fixture distortion: worst per-triangle rel err {worst_tri:.2e}, worst per-frame rel err {worst_frame:.2e}, \
         sequence {:.9} (golden {gm:.9}), sampled {:.7} (official {om:.7})",
        seq.mean, sampled.mean
    );
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn chamfer_and_volume_match_official() {
    let Some(fx) = load() else { return };
    let s = &fx.json["scalars"];
    let one = list(&s["exact"]["chamfer_mean_per_frame_f64_kdtree"]);
    let o3d = s["open3d_chamfer_per_frame"].as_array().unwrap();
    let (mut worst_one, mut worst_sym, mut worst_pv) = (0f64, 0f64, 0f64);
    for (k, frame) in fx.frames.iter().enumerate() {
        let a = chamfer_one_sided(frame, &fx.y).unwrap();
        assert!((a - one[k]).abs() <= 1e-5 * one[k] + 1e-12, "frame {k}: one-sided {a} vs {}", one[k]);
        worst_one = worst_one.max((a - one[k]).abs());
        let sym = chamfer_symmetric(frame, &fx.y).unwrap();
        let g = o3d[k]["symmetric_mean"].as_f64().unwrap();
        assert!((sym - g).abs() <= 1e-5 * g + 1e-12, "frame {k}: symmetric {sym} vs open3d {g}");
        worst_sym = worst_sym.max((sym - g).abs());
        for (i, (d, g)) in
            nearest_distances(frame, &fx.y).unwrap().iter().zip(&fx.chamfer_per_vertex_f32[k]).enumerate()
        {
            assert!((d - g).abs() <= 1e-6, "frame {k} vertex {i}: {d} vs official {g}");
            worst_pv = worst_pv.max((d - g).abs());
        }
    }
    let v0 = signed_volume(fx.reference.vertices(), fx.reference.faces());
    let gv = s["volume_ref"].as_f64().unwrap();
    // The golden volumes come from the official float32 tensors (~1e-7 relative).
    assert!(rel(v0, gv) <= 1e-6, "reference volume {v0} vs {gv}");
    let golden_vc = list(&s["volume_change_per_frame"]);
    let mut worst_vc = 0f64;
    for (k, frame) in fx.frames.iter().enumerate() {
        let vc = volume_change(&fx.reference, frame).unwrap();
        assert!(
            (vc - golden_vc[k]).abs() <= 1e-4 * golden_vc[k].abs() + 1e-8,
            "frame {k}: volume change {vc} vs {}",
            golden_vc[k]
        );
        worst_vc = worst_vc.max((vc - golden_vc[k]).abs());
    }
    println!(
        "fixture chamfer: worst abs err one-sided {worst_one:.2e}, symmetric {worst_sym:.2e}, per-vertex {worst_pv:.2e}; \
         volume change {worst_vc:.2e}, reference volume rel err {:.2e}",
        rel(v0, gv)
    );
}

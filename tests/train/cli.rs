//! `neuromorph train`, `match` and `interpolate` end to end: a short training run on posed blobs
//! writes a checkpoint; with it, two FAUST_r test shapes give a full-resolution map consistent
//! with the sub-mesh assignment, and interpolation frames whose t = 0 frame is exactly the
//! source sub-mesh and which pymeshlab opens.

use crate::common;
use crate::train_support;

use std::path::Path;

use assert_cmd::Command;
use neuromorph::infer::prepare_mesh;
use neuromorph::mesh::io::{read_mesh, read_point_map, IndexBase};

fn neuromorph() -> Command {
    Command::cargo_bin("neuromorph").expect("binary built")
}

/// Trains the demo preset briefly on three blob poses; returns the checkpoint path.
fn checkpoint(dir: &Path) -> std::path::PathBuf {
    let data = dir.join("data");
    train_support::write_blob_folder(&data, 3, 4);
    let out = dir.join("run");
    let o = neuromorph()
        .args(["-q", "train", "--preset", "demo", "--epochs", "2", "--pairs-per-epoch", "3", "--resolution", "60"])
        .arg("--data")
        .arg(&data)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(summary["outcome"]["pairs_seen"], 6, "{summary}");
    let log = std::fs::read_to_string(out.join("train_log.csv")).unwrap();
    assert!(log.starts_with("kind,step,epoch,pairs,"), "{log}");
    assert_eq!(log.lines().filter(|l| l.starts_with("train,")).count(), 2, "{log}");
    // Running the same command again finds the finished run and trains nothing more.
    let o = neuromorph()
        .args(["-q", "train", "--preset", "demo", "--epochs", "2", "--pairs-per-epoch", "3", "--resolution", "60"])
        .arg("--data")
        .arg(&data)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let again: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        (again["outcome"]["session_pairs"].as_u64(), again["outcome"]["resumed"].as_bool()),
        (Some(0), Some(true))
    );
    out.join("ckpt_last.safetensors")
}

#[test]
fn train_match_interpolate_on_faust_pair() {
    let Some(shared) = common::shared_dir() else { return common::skip("../shared missing") };
    let (xp, yp) = (shared.join("data/faust_r/shapes/080.off"), shared.join("data/faust_r/shapes/081.off"));
    if !xp.is_file() || !yp.is_file() {
        return common::skip("FAUST_r shapes missing");
    }
    let dir = tempfile::tempdir().unwrap();
    let ck = checkpoint(dir.path());
    let res = 400;
    let (xm, ym) = (read_mesh(&xp).unwrap(), read_mesh(&yp).unwrap());
    let (x, y) = (prepare_mesh("080", &xm, res).unwrap(), prepare_mesh("081", &ym, res).unwrap());

    // match: full-resolution Y → X map, consistent with the sub-mesh assignmentinv via samples.
    let map_path = dir.path().join("081_to_080.txt");
    let o = neuromorph()
        .args(["-q", "match", "--resolution", &res.to_string()])
        .arg("--checkpoint")
        .arg(&ck)
        .args([&xp, &yp])
        .arg("--out")
        .arg(&map_path)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let map = read_point_map(&map_path, IndexBase::Zero).unwrap();
    assert_eq!(map.len(), ym.n_vertices());
    assert!(map.iter().all(|&v| (v as usize) < xm.n_vertices()));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("081_to_080.txt.json")).unwrap()).unwrap();
    let inv: Vec<u64> = json["sub"]["assignmentinv"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).collect();
    assert_eq!(inv.len(), y.sub.n_vertices());
    for (s, &p) in inv.iter().enumerate() {
        // A sub-mesh vertex is its own nearest sub-mesh vertex.
        assert_eq!(map[y.samples[s] as usize], x.samples[p as usize]);
    }
    assert_eq!(json["full"]["x_to_y"].as_array().unwrap().len(), xm.n_vertices());

    // interpolate: t = 0 is X's sub-mesh bit for bit (64-bit output), frames differ at t > 0.
    let frames = dir.path().join("frames");
    let o = neuromorph()
        .args(["-q", "interpolate", "--t", "0,0.5,1", "--f64", "--resolution", &res.to_string()])
        .arg("--checkpoint")
        .arg(&ck)
        .args([&xp, &yp])
        .arg("--out")
        .arg(&frames)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let paths: Vec<String> = String::from_utf8(o.stdout).unwrap().lines().map(String::from).collect();
    assert_eq!(paths.len(), 3);
    let f0 = read_mesh(Path::new(&paths[0])).unwrap();
    let source: Vec<_> = x.samples.iter().map(|&s| xm.vertices()[s as usize]).collect();
    assert_eq!(f0.faces(), x.sub.faces());
    assert!(f0.vertices() == &source[..], "frame t = 0 differs from the source sub-mesh");
    let f1 = read_mesh(Path::new(&paths[2])).unwrap();
    let moved = f1.vertices().iter().zip(&source).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
    assert!(moved > 1e-4, "t = 1 frame equals the source (max displacement {moved})");
    println!("frames: {} vertices, {} faces, max displacement at t = 1: {moved:.4}", f0.n_vertices(), f0.n_faces());

    // The frames open in pymeshlab with the same vertex and face counts.
    let Some(py) = common::oracle_python() else { return common::skip("oracle python missing") };
    let script = "import sys, pymeshlab\nfor p in sys.argv[1:]:\n    ms = pymeshlab.MeshSet(); ms.load_new_mesh(p); m = ms.current_mesh()\n    print(m.vertex_number(), m.face_number())\n";
    let o = std::process::Command::new(py).arg("-c").arg(script).args(&paths).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8(o.stdout).unwrap();
    for line in out.lines() {
        assert_eq!(line, format!("{} {}", f0.n_vertices(), f0.n_faces()), "{out}");
    }
    assert_eq!(out.lines().count(), 3);
}

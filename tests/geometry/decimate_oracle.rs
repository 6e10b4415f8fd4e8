//! Decimation quality against pymeshlab's quadric edge collapse (`optimalplacement=False`,
//! `preservetopology=True`) at equal vertex counts: the symmetric mean surface distance to the
//! full mesh (pymeshlab `get_hausdorff_distance` both ways, vertex sampling, same settings for
//! both meshes) must be within 1.25× of pymeshlab's on FAUST_r and SMAL_r shapes.

use crate::common;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

use neuromorph::geometry::decimate::{decimate, DecimateOptions};
use neuromorph::mesh::Mesh;

/// The sub-mesh resolution of the official preprocessing and a coarse remeshing level.
const TARGETS: [usize; 2] = [2000, 500];
const MAX_RATIO: f64 = 1.25;

fn write_off(path: &Path, m: &Mesh) {
    let mut s = format!("OFF\n{} {} 0\n", m.n_vertices(), m.n_faces());
    for v in m.vertices() {
        s.push_str(&format!("{} {} {}\n", v.x, v.y, v.z));
    }
    for t in m.faces() {
        s.push_str(&format!("3 {} {} {}\n", t[0], t[1], t[2]));
    }
    std::fs::File::create(path).unwrap().write_all(s.as_bytes()).unwrap();
}

fn sorted_off(dir: &Path, k: usize) -> Option<Vec<PathBuf>> {
    let mut p: Vec<PathBuf> = std::fs::read_dir(dir).ok()?.filter_map(|e| e.ok().map(|e| e.path())).collect();
    p.retain(|p| p.extension().is_some_and(|e| e == "off"));
    p.sort();
    if p.len() < k {
        return None;
    }
    let step = p.len() / k;
    Some((0..k).map(|i| p[i * step].clone()).collect())
}

fn run_oracle(python: &Path, args: &[String]) -> Vec<serde_json::Value> {
    let script = common::repo_root().join("tests/oracle/decimate_oracle.py");
    let out = Command::new(python).arg(&script).args(args).output().expect("oracle python runs");
    assert!(out.status.success(), "oracle failed: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter(|l| l.starts_with('{'))
        .map(|l| serde_json::from_str(l).expect("oracle prints JSON lines"))
        .collect()
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn decimation_quality_matches_pymeshlab() {
    let Some(shared) = common::shared_dir() else {
        common::skip("../shared not found");
        return;
    };
    let Some(python) = common::oracle_python() else {
        common::skip("oracle python (NEUROMORPH_ORACLE_PYTHON) not found");
        return;
    };
    let (Some(faust), Some(smal)) =
        (sorted_off(&shared.join("data/faust_r/shapes"), 5), sorted_off(&shared.join("data/smal_r/shapes_train"), 3))
    else {
        common::skip("FAUST_r or SMAL_r shapes not found");
        return;
    };
    let inputs: Vec<PathBuf> = faust.into_iter().chain(smal).collect();
    for target in TARGETS {
        compare_at(&python, &inputs, target);
    }
}

/// Runs pymeshlab and ours at `target` vertices on every input, prints the table, checks ratios.
fn compare_at(python: &Path, inputs: &[PathBuf], target: usize) {
    let tmp = tempfile::tempdir().unwrap();
    let mut args = vec!["decimate".to_string(), tmp.path().display().to_string(), target.to_string()];
    args.extend(inputs.iter().map(|p| p.display().to_string()));
    let pm = run_oracle(python, &args);
    assert_eq!(pm.len(), inputs.len());

    println!("target {target} vertices (sym = mean of the two one-sided mean distances; face = face-sampled variant)");
    println!(
        "{:<28} {:>6} {:>6} {:>12} {:>12} {:>7} {:>12} {:>12} {:>7} {:>10}",
        "shape", "V_pm", "V_ours", "sym_pm", "sym_ours", "ratio", "face_pm", "face_ours", "ratio", "rand_ratio"
    );
    let mut worst: f64 = 0.0;
    for (k, (input, rec)) in inputs.iter().zip(&pm).enumerate() {
        let full = neuromorph::mesh::io::read_mesh(input).unwrap();
        let v_pm = rec["vertices"].as_u64().unwrap() as usize;
        let ours = decimate(&full, &DecimateOptions { target_vertices: v_pm, ..Default::default() })
            .unwrap_or_else(|e| panic!("{}: {e}", input.display()));
        let ours_path = tmp.path().join(format!("ours_{k}.off"));
        write_off(&ours_path, &ours.mesh);
        // The randomised variant used for remeshings: reported, not bounded here.
        let randomized =
            decimate(&full, &DecimateOptions { target_vertices: v_pm, randomize: 1.0, seed: 1, ..Default::default() })
                .unwrap_or_else(|e| panic!("{} randomized: {e}", input.display()));
        let rand_path = tmp.path().join(format!("ours_rand_{k}.off"));
        write_off(&rand_path, &randomized.mesh);
        let d = run_oracle(
            python,
            &[
                "distance".into(),
                input.display().to_string(),
                rec["output"].as_str().unwrap().into(),
                ours_path.display().to_string(),
                rand_path.display().to_string(),
            ],
        );
        let (p, o, r) = (&d[0], &d[1], &d[2]);
        let sym = |r: &serde_json::Value, key: &str| r[key].as_f64().unwrap();
        let ratio = sym(o, "sym_mean") / sym(p, "sym_mean");
        let face_ratio = sym(o, "face_sym_mean") / sym(p, "face_sym_mean");
        worst = worst.max(ratio);
        println!(
            "{:<28} {:>6} {:>6} {:>12.4e} {:>12.4e} {:>7.3} {:>12.4e} {:>12.4e} {:>7.3} {:>10.3}",
            input.file_name().unwrap().to_string_lossy(),
            v_pm,
            ours.mesh.n_vertices(),
            sym(p, "sym_mean"),
            sym(o, "sym_mean"),
            ratio,
            sym(p, "face_sym_mean"),
            sym(o, "face_sym_mean"),
            face_ratio,
            sym(r, "sym_mean") / sym(p, "sym_mean")
        );
        assert_eq!(o["vertices"].as_u64().unwrap() as usize, v_pm, "equal vertex counts");
        assert!(ratio <= MAX_RATIO, "{}: symmetric mean distance ratio {ratio:.3} > {MAX_RATIO}", input.display());
    }
    println!("target {target}: worst ratio (vertex-sampled symmetric mean) {worst:.3}\n");
}

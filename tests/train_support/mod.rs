//! Shapes for the training tests: a family of poses of one asymmetric, limb-like blob that all
//! share one triangulation (ground truth = identity), bent and twisted by seeded amounts.
#![allow(dead_code)]

use neuromorph::math::Vec3;
use neuromorph::mesh::Mesh;
use rand::{Rng, SeedableRng};

/// A closed latitude/longitude grid (poles included) around the y axis: `rings` inner rings of
/// `segments` vertices each; every vertex is pushed out by an asymmetric radius function.
pub fn blob(rings: usize, segments: usize) -> Mesh {
    let mut v = vec![Vec3::new(0.0, -1.0, 0.0)];
    for r in 1..=rings {
        let theta = std::f64::consts::PI * r as f64 / (rings + 1) as f64;
        for s in 0..segments {
            let phi = std::f64::consts::TAU * s as f64 / segments as f64;
            v.push(Vec3::new(theta.sin() * phi.cos(), -theta.cos(), theta.sin() * phi.sin()));
        }
    }
    v.push(Vec3::new(0.0, 1.0, 0.0));
    let top = v.len() as u32 - 1;
    let idx = |r: usize, s: usize| (1 + (r - 1) * segments + s % segments) as u32;
    let mut f = Vec::new();
    for s in 0..segments {
        f.push([0, idx(1, s + 1), idx(1, s)]);
        f.push([top, idx(rings, s), idx(rings, s + 1)]);
    }
    for r in 1..rings {
        for s in 0..segments {
            let (a, b, c, d) = (idx(r, s), idx(r, s + 1), idx(r + 1, s), idx(r + 1, s + 1));
            f.push([a, b, d]);
            f.push([a, d, c]);
        }
    }
    // Elongated along y, with three bumps of different sizes in different directions.
    let bumps = [
        (Vec3::new(1.0, 0.3, 0.0), 0.6, 0.35),
        (Vec3::new(-0.3, -0.5, 0.8), 0.35, 0.3),
        (Vec3::new(0.0, 0.9, -0.4), 0.25, 0.25),
    ];
    let shaped = v
        .iter()
        .map(|p| {
            let d = p.normalize();
            let mut r = 1.0;
            for (c, amp, w) in &bumps {
                let dist2 = (d - c.normalize()).norm_squared();
                r += amp * (-dist2 / (w * w)).exp();
            }
            Vec3::new(0.55 * r * d.x, 1.4 * r * d.y, 0.7 * r * d.z)
        })
        .collect();
    Mesh::new(shaped, f).expect("valid blob")
}

/// A pose of the blob: bend about z and twist about y by amounts proportional to height.
pub fn pose(base: &Mesh, bend: f64, twist: f64) -> Mesh {
    let v = base
        .vertices()
        .iter()
        .map(|p| {
            let (s, c) = (twist * p.y).sin_cos();
            let q = Vec3::new(c * p.x + s * p.z, p.y, -s * p.x + c * p.z);
            let (s, c) = (bend * q.y).sin_cos();
            Vec3::new(c * q.x - s * q.y, s * q.x + c * q.y, q.z)
        })
        .collect();
    base.with_vertices(v).expect("valid pose")
}

/// `count` poses from `seed` (bend in ±0.5, twist in ±0.7).
pub fn poses(base: &Mesh, count: usize, seed: u64) -> Vec<Mesh> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..count).map(|_| pose(base, rng.gen_range(-0.5..0.5), rng.gen_range(-0.7..0.7))).collect()
}

/// Training shapes named `names`: poses of the 6 × 12 blob from `seed`, preprocessed to
/// 60-vertex sub-meshes with 4 remeshings of at least 40 vertices.
pub fn train_shapes(names: &[&str], seed: u64) -> Vec<neuromorph::train::TrainShape> {
    let pre = neuromorph::preprocess::PreprocessConfig {
        target_vertices: 60,
        remeshings: neuromorph::preprocess::RemeshConfig { count: 4, r_min: 40, r_max: None },
        seed,
        ..neuromorph::preprocess::PreprocessConfig::default()
    };
    poses(&blob(6, 12), names.len(), seed)
        .iter()
        .zip(names)
        .map(|(m, n)| neuromorph::train::TrainShape::from_mesh(n, m, &pre).unwrap())
        .collect()
}

/// Writes `count` poses of the 6 × 12 blob from `seed` as `dir/blob_<k>.off` (creating `dir`).
pub fn write_blob_folder(dir: &std::path::Path, count: usize, seed: u64) {
    std::fs::create_dir_all(dir).unwrap();
    for (k, m) in poses(&blob(6, 12), count, seed).iter().enumerate() {
        neuromorph::mesh::io::write_mesh(&dir.join(format!("blob_{k}.off")), m).unwrap();
    }
}

//! Interpolation metrics on deformations whose values are known in closed form, and the k-d tree
//! Chamfer against brute force. Needs no external data.

use neuromorph::eval::interpolation::{
    chamfer_one_sided, chamfer_symmetric, conformal_distortion, conformal_distortion_per_triangle,
    conformal_distortion_sequence, jacobian_singular_values, mips_energy_per_triangle, nearest_distances,
    volume_change, TriangleSampling,
};
use neuromorph::math::{Mat3, Vec3};
use neuromorph::mesh::Mesh;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A closed, irregular, star-shaped sphere-like surface (UV grid with poles), radius ~0.1 (the
/// size of area-0.44 shapes' triangles matters for the official epsilons).
fn blob() -> Mesh {
    let (nu, nv) = (24usize, 12usize);
    let mut v = vec![Vec3::new(0.0, 0.0, 0.3)];
    for j in 1..nv {
        for i in 0..nu {
            let th = std::f64::consts::PI * j as f64 / nv as f64;
            let ph = 2.0 * std::f64::consts::PI * (i as f64 + 0.3 * (j % 2) as f64) / nu as f64;
            let r = 0.3 * (1.0 + 0.2 * (3.0 * ph).sin() * th.sin() + 0.1 * (2.0 * th).cos());
            v.push(Vec3::new(r * th.sin() * ph.cos(), r * th.sin() * ph.sin(), r * th.cos()));
        }
    }
    v.push(Vec3::new(0.0, 0.0, -0.27));
    let ring = |j: usize, i: usize| (1 + (j - 1) * nu + i % nu) as u32;
    let south = (v.len() - 1) as u32;
    let mut f = Vec::new();
    for i in 0..nu {
        f.push([0, ring(1, i), ring(1, i + 1)]);
        f.push([south, ring(nv - 1, i + 1), ring(nv - 1, i)]);
    }
    for j in 1..nv - 1 {
        for i in 0..nu {
            f.push([ring(j, i), ring(j + 1, i), ring(j + 1, i + 1)]);
            f.push([ring(j, i), ring(j + 1, i + 1), ring(j, i + 1)]);
        }
    }
    Mesh::new(v, f).unwrap()
}

fn rotation(axis: Vec3, angle: f64) -> Mat3 {
    *nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle).matrix()
}

fn map(m: &Mesh, a: &Mat3, t: Vec3) -> Vec<Vec3> {
    m.vertices().iter().map(|v| a * v + t).collect()
}

#[test]
fn rigid_motion_has_zero_distortion_and_mips_two() {
    let m = blob();
    let moved = map(&m, &rotation(Vec3::new(0.3, -1.0, 0.5), 1.1), Vec3::new(0.4, -2.0, 7.0));
    let d = conformal_distortion_per_triangle(&m, &moved).unwrap();
    // Not exactly 0: the official +1e-6 on det(A_n) alone gives 3e-6.
    assert!(d.iter().all(|&x| x < 1e-5), "max {}", d.iter().cloned().fold(0.0, f64::max));
    for (f, s) in jacobian_singular_values(&m, &moved).unwrap().iter().enumerate() {
        assert!((s[0] - 1.0).abs() < 1e-12 && (s[1] - 1.0).abs() < 1e-12, "face {f}: {s:?}");
    }
    assert!(mips_energy_per_triangle(&m, &moved).unwrap().iter().all(|&e| (e - 2.0).abs() < 1e-12));
    assert!(volume_change(&m, &moved).unwrap().abs() < 1e-12);
}

#[test]
fn uniform_scale_two_gives_the_spec_value() {
    let m = blob();
    let scaled = map(&m, &(2.0 * Mat3::identity()), Vec3::zeros());
    // (λ₁² + λ₂² + 1)/(λ₁λ₂) − 3 with λ = 4: 33/16 − 3 = −0.9375.
    for (f, d) in conformal_distortion_per_triangle(&m, &scaled).unwrap().iter().enumerate() {
        assert!((d - 0.9375).abs() < 1e-5, "face {f}: {d}");
    }
    assert!((conformal_distortion(&m, &scaled).unwrap() - 0.9375).abs() < 1e-5);
    // A similarity is conformal: MIPS 2, both singular values 2.
    for s in jacobian_singular_values(&m, &scaled).unwrap() {
        assert!((s[0] - 2.0).abs() < 1e-12 && (s[1] - 2.0).abs() < 1e-12);
    }
    // V = 8 V₀: 8 + 1/8 − 2.
    assert!((volume_change(&m, &scaled).unwrap() - 6.125).abs() < 1e-12);
}

#[test]
fn in_plane_stretch_matches_eigenvalue_form() {
    // Planar mesh in z = 0 stretched by (sx, sy): C = diag(sx², sy²).
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut v = Vec::new();
    for j in 0..6 {
        for i in 0..6 {
            v.push(Vec3::new(
                0.05 * i as f64 + rng.gen_range(-0.01..0.01),
                0.05 * j as f64 + rng.gen_range(-0.01..0.01),
                0.0,
            ));
        }
    }
    let mut f = Vec::new();
    for j in 0..5u32 {
        for i in 0..5u32 {
            let a = j * 6 + i;
            f.push([a, a + 1, a + 7]);
            f.push([a, a + 7, a + 6]);
        }
    }
    let m = Mesh::new(v, f).unwrap();
    let (sx, sy) = (1.7, 0.6);
    let stretched = map(&m, &Mat3::from_diagonal(&Vec3::new(sx, sy, 1.0)), Vec3::zeros());
    let (l1, l2) = (sx * sx, sy * sy);
    let want = ((l1 * l1 + l2 * l2 + 1.0) / (l1 * l2) - 3.0).abs();
    for d in conformal_distortion_per_triangle(&m, &stretched).unwrap() {
        assert!((d - want).abs() < 1e-5 * want, "{d} vs {want}");
    }
    for s in jacobian_singular_values(&m, &stretched).unwrap() {
        assert!((s[0] - sx).abs() < 1e-12 && (s[1] - sy).abs() < 1e-12, "{s:?}");
    }
    for e in mips_energy_per_triangle(&m, &stretched).unwrap() {
        assert!((e - (sx / sy + sy / sx)).abs() < 1e-12);
    }
    // Rotating the stretched result in 3-D changes nothing.
    let r = rotation(Vec3::new(1.0, 2.0, -0.5), 0.8);
    let turned: Vec<Vec3> = stretched.iter().map(|p| r * p).collect();
    let a = conformal_distortion_per_triangle(&m, &stretched).unwrap();
    let b = conformal_distortion_per_triangle(&m, &turned).unwrap();
    assert!(a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-9));
}

#[test]
fn sequence_sampling_modes_agree_in_expectation() {
    let m = blob();
    let frames: Vec<Vec<Vec3>> = [0.0, 0.5, 1.0]
        .iter()
        .map(|&t| m.vertices().iter().map(|p| Vec3::new(p.x * (1.0 + t), p.y, p.z * (1.0 - 0.3 * t))).collect())
        .collect();
    let exact = conformal_distortion_sequence(&m, &frames, &TriangleSampling::All).unwrap();
    let mean_of_frames = exact.per_frame.iter().sum::<f64>() / 3.0;
    assert!((exact.mean - mean_of_frames).abs() < 1e-15);
    assert!(exact.per_frame[0] < 1e-5 && exact.per_frame[2] > exact.per_frame[1]);
    // Every triangle once, through explicit indices, equals the exact mean.
    let all: Vec<Vec<usize>> = vec![(0..m.n_faces()).collect(); 3];
    let via_idx = conformal_distortion_sequence(&m, &frames, &TriangleSampling::Indices(&all)).unwrap();
    assert!((via_idx.mean - exact.mean).abs() < 1e-12);
    let random =
        conformal_distortion_sequence(&m, &frames, &TriangleSampling::Random { per_frame: 20_000, seed: 1 }).unwrap();
    assert!((random.mean - exact.mean).abs() < 0.05 * exact.mean, "{} vs {}", random.mean, exact.mean);
    let again =
        conformal_distortion_sequence(&m, &frames, &TriangleSampling::Random { per_frame: 20_000, seed: 1 }).unwrap();
    assert_eq!(random, again, "seeded sampling must be deterministic");
}

fn brute_nearest(from: &[Vec3], to: &[Vec3]) -> Vec<f64> {
    from.iter().map(|p| to.iter().map(|q| (p - q).norm()).fold(f64::INFINITY, f64::min)).collect()
}

#[test]
fn chamfer_matches_brute_force_and_identity_is_zero() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut cloud = |n: usize, s: f64| -> Vec<Vec3> {
        (0..n).map(|_| Vec3::new(rng.gen_range(-s..s), rng.gen_range(-s..s), rng.gen_range(-s..s))).collect()
    };
    let a = cloud(700, 1.0);
    let mut b = cloud(450, 1.2);
    // Many exact duplicates and a coplanar block stress the tree's buckets.
    b.extend(std::iter::repeat_n(Vec3::new(0.1, 0.2, 0.3), 200));
    b.extend((0..300).map(|i| Vec3::new((i % 17) as f64 * 0.05, (i / 17) as f64 * 0.05, 0.0)));
    let ours = nearest_distances(&a, &b).unwrap();
    assert_eq!(ours, brute_nearest(&a, &b), "k-d tree nearest distances must equal brute force exactly");
    let ab = chamfer_one_sided(&a, &b).unwrap();
    let ba = chamfer_one_sided(&b, &a).unwrap();
    let brute_ab = brute_nearest(&a, &b).iter().sum::<f64>() / a.len() as f64;
    assert!((ab - brute_ab).abs() < 1e-15);
    assert!((chamfer_symmetric(&a, &b).unwrap() - 0.5 * (ab + ba)).abs() < 1e-15);
    assert_ne!(ab, ba, "one-sided Chamfer is not symmetric");
    assert_eq!(chamfer_one_sided(&a, &a).unwrap(), 0.0);
    assert_eq!(chamfer_symmetric(&b, &b).unwrap(), 0.0);
    // A single displaced point: distance exactly the offset.
    let far = [Vec3::new(0.0, 0.0, 5.0)];
    let origin = [Vec3::zeros()];
    assert_eq!(chamfer_symmetric(&far, &origin).unwrap(), 5.0);
}

//! Unit tests of `src/geometry/arap.rs`: rigid motions (exact answers), a half turn (the branch of
//! the rotation logs), the fit's energy (monotone, and a minimum by finite differences against an
//! energy written here from the formula), an articulated figure against linear interpolation, and
//! bad input.

use neuromorph::eval::interpolation::conformal_distortion;
use neuromorph::geometry::arap::*;
use neuromorph::geometry::spectral::cotangent_laplacian;
use neuromorph::math::{Mat3, Vec3};
use neuromorph::mesh::Mesh;
use neuromorph::shapes::{generate_with, FigureKind, GenerateConfig, GenerateOptions};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// An open tube along z: `around` vertices per ring, `rings` rings, radius 0.1, length 1.
fn tube(around: usize, rings: usize) -> Mesh {
    let mut v = Vec::new();
    for r in 0..rings {
        let z = r as f64 / (rings - 1) as f64;
        for a in 0..around {
            // Alternate rings are turned by half a step: near-equilateral triangles.
            let phi = (a as f64 + 0.5 * (r % 2) as f64) / around as f64 * std::f64::consts::TAU;
            v.push(Vec3::new(0.1 * phi.cos(), 0.1 * phi.sin(), z));
        }
    }
    let mut f = Vec::new();
    let id = |r: usize, a: usize| (r * around + a % around) as u32;
    for r in 0..rings - 1 {
        for a in 0..around {
            if r % 2 == 0 {
                f.push([id(r, a), id(r, a + 1), id(r + 1, a)]);
                f.push([id(r, a + 1), id(r + 1, a + 1), id(r + 1, a)]);
            } else {
                f.push([id(r, a), id(r + 1, a + 1), id(r + 1, a)]);
                f.push([id(r, a), id(r, a + 1), id(r + 1, a + 1)]);
            }
        }
    }
    Mesh::new(v, f).unwrap()
}

fn rotation(axis: Vec3, angle: f64) -> Mat3 {
    *nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle).matrix()
}

fn mass_centroid(mesh: &Mesh) -> Vec3 {
    let m = cotangent_laplacian(mesh).mass;
    let total: f64 = m.iter().sum();
    mesh.vertices().iter().zip(&m).fold(Vec3::zeros(), |a, (x, w)| a + x * *w) / total
}

fn max_diff(a: &[Vec3], b: &[Vec3]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).norm()).fold(0.0, f64::max)
}

/// Half of the tube turned by 90° about the x axis through its middle: a sharp elbow.
fn elbow(mesh: &Mesh) -> Vec<Vec3> {
    let (r, pivot) = (rotation(Vec3::x(), std::f64::consts::FRAC_PI_2), Vec3::new(0.0, 0.0, 0.5));
    mesh.vertices().iter().map(|x| if x.z > 0.5 { r * (x - pivot) + pivot } else { *x }).collect()
}

#[test]
fn a_rigid_motion_is_fitted_exactly_and_its_frames_are_the_interpolated_motion() {
    let mesh = tube(16, 21);
    let (r, d) = (rotation(Vec3::new(1.0, 2.0, 3.0), 2.0), Vec3::new(0.3, -0.2, 0.5));
    let targets: Vec<Vec3> = mesh.vertices().iter().map(|x| r * x + d).collect();
    let fit = arap_fit(&mesh, &targets, &ArapOptions::default()).unwrap();
    assert!(fit.stats.converged, "{:?}", fit.stats);
    assert!(max_diff(fit.fitted(), &targets) < 1e-9, "{}", max_diff(fit.fitted(), &targets));
    assert_eq!(fit.frame(0.0), mesh.vertices());
    let c = mass_centroid(&mesh);
    for t in [0.25, 0.5, 0.8] {
        let rt = rotation(Vec3::new(1.0, 2.0, 3.0), 2.0 * t);
        let want: Vec<Vec3> = mesh.vertices().iter().map(|x| rt * (x - c) + c * (1.0 - t) + (r * c + d) * t).collect();
        let got = fit.frame(t);
        assert!(max_diff(&got, &want) < 1e-7, "t = {t}: {}", max_diff(&got, &want));
    }
}

#[test]
fn a_half_turn_turns_every_cell_the_same_way() {
    // A rotation by π has two equal logs, ±π about the axis; noise puts the cells on both sides.
    // Interpolating each cell's own principal log would turn some by +90° and some by −90° at
    // t = 0.5 and tear the frame apart.
    let mesh = tube(16, 21);
    let r = rotation(Vec3::new(0.0, 1.0, 0.2), std::f64::consts::PI);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let targets: Vec<Vec3> = mesh
        .vertices()
        .iter()
        .map(|x| r * x + Vec3::new(rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0), 0.0) * 1e-3)
        .collect();
    let fit = arap_fit(&mesh, &targets, &ArapOptions::default()).unwrap();
    for t in [0.25, 0.5, 0.75] {
        let d = conformal_distortion(&mesh, &fit.frame(t)).unwrap();
        assert!(d < 0.01, "t = {t}: distortion {d}");
    }
}

/// E(V) = min_R E(V, R), written from the formula in the module's documentation.
fn energy(mesh: &Mesh, targets: &[Vec3], weight: f64, v: &[Vec3]) -> f64 {
    let op = cotangent_laplacian(mesh);
    let area: f64 = op.mass.iter().sum();
    let x = mesh.vertices();
    let mut e = 0.0;
    for i in 0..x.len() {
        let (cols, vals) = op.stiffness.row(i);
        let nb: Vec<(usize, f64)> =
            cols.iter().zip(vals).filter(|(&j, _)| j != i).map(|(&j, &l)| (j, (-l).max(0.0))).collect();
        let s = nb.iter().fold(Mat3::zeros(), |a, &(j, w)| a + (x[i] - x[j]) * (v[i] - v[j]).transpose() * w);
        // The general SVD (a dynamic matrix): nalgebra's 3×3 one goes through SᵀS.
        let svd = nalgebra::DMatrix::from_column_slice(3, 3, s.as_slice()).svd(true, true);
        let (u, vt) = (svd.u.unwrap(), svd.v_t.unwrap());
        let mut flip = nalgebra::DMatrix::<f64>::identity(3, 3);
        if (vt.transpose() * u.transpose()).determinant() < 0.0 {
            flip[(svd.singular_values.imin(), svd.singular_values.imin())] = -1.0;
        }
        let ri = Mat3::from_column_slice((vt.transpose() * flip * u.transpose()).as_slice());
        e += nb.iter().map(|&(j, w)| 0.25 * w * ((v[i] - v[j]) - ri * (x[i] - x[j])).norm_squared()).sum::<f64>();
        e += 0.5 * weight / area * op.mass[i] * (v[i] - targets[i]).norm_squared();
    }
    e
}

#[test]
fn the_fit_lowers_its_energy_every_step_and_ends_at_a_minimum() {
    let mesh = tube(12, 15);
    let targets = elbow(&mesh);
    let weight = 10.0;
    let opts = ArapOptions { weight, max_iterations: 400, tolerance: 1e-9 };
    let fit = arap_fit(&mesh, &targets, &opts).unwrap();
    let e = &fit.stats.energies;
    assert!(e.len() > 3, "{:?}", fit.stats);
    for w in e.windows(2) {
        assert!(w[1] <= w[0] * (1.0 + 1e-12), "energy rose: {} -> {}", w[0], w[1]);
    }
    let v = fit.fitted();
    let e0 = energy(&mesh, &targets, weight, v);
    assert!((e0 - e[e.len() - 1]).abs() <= 1e-9 * e0, "the module's energy {} against {e0}", e[e.len() - 1]);
    // At a minimum, central differences along random directions vanish (relative to the slope
    // at the start, the targets) and every step either way costs energy.
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let h = 1e-5;
    let slope = |at: &[Vec3], dir: &[Vec3]| {
        let shift = |s: f64| at.iter().zip(dir).map(|(a, b)| a + b * s).collect::<Vec<_>>();
        (energy(&mesh, &targets, weight, &shift(h)) - energy(&mesh, &targets, weight, &shift(-h))) / (2.0 * h)
    };
    for _ in 0..4 {
        let dir: Vec<Vec3> = (0..v.len())
            .map(|_| Vec3::new(rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0)))
            .collect();
        let (at_fit, at_start) = (slope(v, &dir), slope(&targets, &dir));
        assert!(at_fit.abs() < 1e-4 * at_start.abs().max(1e-3), "slope {at_fit} at the fit, {at_start} at the start");
        for s in [1e-3, -1e-3] {
            let moved: Vec<Vec3> = v.iter().zip(&dir).map(|(a, b)| a + b * s).collect();
            assert!(energy(&mesh, &targets, weight, &moved) > e0);
        }
    }
}

#[test]
fn a_stiffer_fit_misses_the_targets_less_and_bends_more() {
    let mesh = tube(12, 15);
    let targets = elbow(&mesh);
    let miss = |weight: f64| {
        let fit = arap_fit(&mesh, &targets, &ArapOptions { weight, ..ArapOptions::default() }).unwrap();
        let d = conformal_distortion(&mesh, fit.fitted()).unwrap();
        (fit.fitted().iter().zip(&targets).map(|(a, b)| (a - b).norm()).sum::<f64>() / targets.len() as f64, d)
    };
    let (soft, stiff) = (miss(1.0), miss(1000.0));
    assert!(stiff.0 < 0.25 * soft.0, "miss {} at weight 1000, {} at 1", stiff.0, soft.0);
    assert!(stiff.1 > soft.1, "distortion {} at weight 1000, {} at 1", stiff.1, soft.1);
}

#[test]
fn an_articulated_figure_keeps_its_shape_between_poses_where_a_straight_line_does_not() {
    let opts = GenerateOptions { target_vertices: 1000 };
    let shapes = generate_with(&GenerateConfig::new(FigureKind::Humanoid, 3, 11), &opts).unwrap();
    let (x, y) = (&shapes[0].mesh, &shapes[2].mesh);
    let fit = arap_fit(x, y.vertices(), &ArapOptions { weight: 1000.0, ..ArapOptions::default() }).unwrap();
    let size = cotangent_laplacian(x).mass.iter().sum::<f64>().sqrt();
    let miss = fit.fitted().iter().zip(y.vertices()).map(|(a, b)| (a - b).norm()).sum::<f64>() / x.n_vertices() as f64;
    assert!(miss < 0.01 * size, "mean miss {miss} (√area {size})");
    let line = |t: f64| -> Vec<Vec3> { x.vertices().iter().zip(y.vertices()).map(|(a, b)| a + (b - a) * t).collect() };
    let (arap, linear) =
        (conformal_distortion(x, &fit.frame(0.5)).unwrap(), conformal_distortion(x, &line(0.5)).unwrap());
    // The skinned target itself is distorted at the joints (0.30 here): half-way, ARAP's frame
    // carries a third of linear's distortion (0.065 against 0.208 when written).
    let end = conformal_distortion(x, y.vertices()).unwrap();
    assert!(arap < 0.4 * linear && arap < 0.5 * end, "t = 0.5: ARAP {arap}, linear {linear}; target {end}");
}

#[test]
fn bad_input_is_an_error() {
    let mesh = tube(8, 5);
    let n = mesh.n_vertices();
    let targets = mesh.vertices().to_vec();
    assert!(matches!(arap_fit(&mesh, &targets[1..], &ArapOptions::default()), Err(ArapError::Size { .. })));
    let mut nan = targets.clone();
    nan[n / 2].y = f64::NAN;
    let e = arap_fit(&mesh, &nan, &ArapOptions::default()).unwrap_err();
    assert!(e.to_string().contains(&format!("target {}", n / 2)), "{e}");
    for weight in [0.0, -1.0, f64::INFINITY] {
        let opts = ArapOptions { weight, ..ArapOptions::default() };
        assert!(matches!(arap_fit(&mesh, &targets, &opts), Err(ArapError::Invalid(_))), "weight {weight}");
    }
    let flat = Mesh::new(vec![Vec3::zeros(); 3], vec![[0, 1, 2]]).unwrap();
    assert!(matches!(arap_fit(&flat, &[Vec3::zeros(); 3], &ArapOptions::default()), Err(ArapError::NoArea)));
}

#[test]
fn a_vertex_on_no_face_follows_its_target_and_the_straight_line() {
    let tube = tube(8, 5);
    let (mut v, f) = (tube.vertices().to_vec(), tube.faces().to_vec());
    v.push(Vec3::new(1.0, 1.0, 1.0));
    let mesh = Mesh::new(v, f).unwrap();
    let mut targets: Vec<Vec3> = mesh.vertices().iter().map(|x| x + Vec3::new(0.0, 0.0, 0.1)).collect();
    let lone = mesh.n_vertices() - 1;
    targets[lone] = Vec3::new(2.0, 0.0, 0.0);
    let fit = arap_fit(&mesh, &targets, &ArapOptions::default()).unwrap();
    assert!((fit.fitted()[lone] - targets[lone]).norm() < 1e-9);
    let half = fit.frame(0.5)[lone];
    assert!((half - Vec3::new(1.5, 0.5, 0.5)).norm() < 1e-6, "{half:?}");
    assert!(
        max_diff(
            &fit.frame(0.5)[..lone],
            &targets[..lone].iter().map(|p| p - Vec3::new(0.0, 0.0, 0.05)).collect::<Vec<_>>()
        ) < 1e-7
    );
}

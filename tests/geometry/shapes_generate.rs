//! Generated figures: topology of every pose, shared triangulation, determinism, proportions,
//! self-intersection, and a render of each kind.

use std::collections::HashMap;

use neuromorph::math::Vec3;
use neuromorph::mesh::{Mesh, Topology};
use neuromorph::render::{render_mesh, Camera, RenderOptions};
use neuromorph::shapes::{
    generate, generate_with, FigureKind, GenerateConfig, GenerateOptions, GeneratedShape, ShapeError,
};

const KINDS: [FigureKind; 2] = [FigureKind::Humanoid, FigureKind::Quadruped];

fn signed_volume(m: &Mesh) -> f64 {
    (0..m.n_faces())
        .map(|f| {
            let [a, b, c] = m.triangle(f);
            a.dot(&b.cross(&c)) / 6.0
        })
        .sum()
}

fn min_angle_deg(m: &Mesh) -> f64 {
    (0..m.n_faces())
        .flat_map(|f| {
            let p = m.triangle(f);
            (0..3).map(move |k| (p[(k + 1) % 3] - p[k]).angle(&(p[(k + 2) % 3] - p[k])).to_degrees())
        })
        .fold(f64::INFINITY, f64::min)
}

/// Does segment `p q` cross triangle `t` (Möller–Trumbore, endpoints included)?
fn segment_hits_triangle(p: &Vec3, q: &Vec3, t: &[Vec3; 3]) -> bool {
    let d = q - p;
    let (e1, e2) = (t[1] - t[0], t[2] - t[0]);
    let h = d.cross(&e2);
    let det = e1.dot(&h);
    if det.abs() < 1e-15 {
        return false;
    }
    let s = p - t[0];
    let u = s.dot(&h) / det;
    if !(0.0..=1.0).contains(&u) {
        return false;
    }
    let qv = s.cross(&e1);
    let v = d.dot(&qv) / det;
    if v < 0.0 || u + v > 1.0 {
        return false;
    }
    let w = e2.dot(&qv) / det;
    (0.0..=1.0).contains(&w)
}

/// Faces that intersect a face they share no vertex with (uniform-grid broad phase).
fn self_intersecting_faces(m: &Mesh) -> usize {
    let tris: Vec<[Vec3; 3]> = (0..m.n_faces()).map(|f| m.triangle(f)).collect();
    let mean_edge = tris.iter().map(|t| (t[1] - t[0]).norm()).sum::<f64>() / tris.len() as f64;
    let cell = 2.0 * mean_edge;
    let key = |p: &Vec3| [(p.x / cell).floor() as i64, (p.y / cell).floor() as i64, (p.z / cell).floor() as i64];
    let mut grid: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
    let boxes: Vec<([i64; 3], [i64; 3])> = tris
        .iter()
        .map(|t| {
            let lo = t[0].inf(&t[1]).inf(&t[2]);
            let hi = t[0].sup(&t[1]).sup(&t[2]);
            (key(&lo), key(&hi))
        })
        .collect();
    for (f, (lo, hi)) in boxes.iter().enumerate() {
        for x in lo[0]..=hi[0] {
            for y in lo[1]..=hi[1] {
                for z in lo[2]..=hi[2] {
                    grid.entry([x, y, z]).or_default().push(f);
                }
            }
        }
    }
    let faces = m.faces();
    let mut bad = vec![false; tris.len()];
    for cands in grid.values() {
        for (i, &f) in cands.iter().enumerate() {
            for &g in &cands[i + 1..] {
                if faces[f].iter().any(|k| faces[g].contains(k)) {
                    continue;
                }
                let (a, b) = (&tris[f], &tris[g]);
                let hit = (0..3).any(|k| segment_hits_triangle(&a[k], &a[(k + 1) % 3], b))
                    || (0..3).any(|k| segment_hits_triangle(&b[k], &b[(k + 1) % 3], a));
                if hit {
                    bad[f] = true;
                    bad[g] = true;
                }
            }
        }
    }
    if std::env::var("SHOW_BAD").is_ok() {
        for (f, _) in bad.iter().enumerate().filter(|(_, b)| **b) {
            let c = (tris[f][0] + tris[f][1] + tris[f][2]) / 3.0;
            eprintln!("  bad face at ({:.2}, {:.2}, {:.2})", c.x, c.y, c.z);
        }
    }
    bad.iter().filter(|&&b| b).count()
}

#[test]
fn the_intersection_checker_sees_crossing_triangles() {
    let m = Mesh::from_arrays(
        &[[0., 0., 0.], [1., 0., 0.], [0., 1., 0.], [0.2, 0.2, -0.5], [0.3, 0.2, 0.5], [0.2, 0.3, 0.5]],
        &[[0, 1, 2], [3, 4, 5]],
    )
    .unwrap();
    assert_eq!(self_intersecting_faces(&m), 2);
    let apart = m
        .with_vertices(
            m.vertices().iter().enumerate().map(|(i, p)| if i >= 3 { p + Vec3::new(0., 0., 2.) } else { *p }).collect(),
        )
        .unwrap();
    assert_eq!(self_intersecting_faces(&apart), 0);
}

fn shapes(kind: FigureKind, count: usize, seed: u64) -> Vec<GeneratedShape> {
    generate(&GenerateConfig::new(kind, count, seed)).unwrap()
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn every_pose_is_closed_genus_zero_with_the_shared_triangulation() {
    for kind in KINDS {
        for seed in [0u64, 1, 7] {
            let all = shapes(kind, 8, seed);
            assert_eq!(all.len(), 8);
            let rest = &all[0].mesh;
            assert!((1000..=3000).contains(&rest.n_vertices()), "{kind:?}: {} vertices", rest.n_vertices());
            for (i, s) in all.iter().enumerate() {
                assert_eq!(s.name, format!("{}_{i:03}", kind.name()));
                let m = &s.mesh;
                assert_eq!(m.faces(), rest.faces(), "{}: triangulation differs from the rest pose", s.name);
                let topo = Topology::of(m);
                assert!(topo.is_closed() && topo.is_edge_manifold(), "{}", s.name);
                assert_eq!(topo.n_components, 1, "{}", s.name);
                assert_eq!(topo.genus(m.n_faces()), Some(0), "{}", s.name);
                assert!(topo.unreferenced.is_empty() && topo.index_degenerate_faces.is_empty(), "{}", s.name);
                assert!(signed_volume(m) > 0.0, "{}: faces not oriented outward", s.name);
                // Skinning squeezes the inside of bent knees and elbows: posed faces get thinner
                // than the remeshed rest pose, but never degenerate.
                let angle = min_angle_deg(m);
                assert!(angle > if i == 0 { 10.0 } else { 0.5 }, "{}: smallest angle {angle:.2}°", s.name);
            }
        }
    }
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn the_seed_determines_everything_and_poses_differ() {
    for kind in KINDS {
        let a = shapes(kind, 5, 3);
        let b = shapes(kind, 5, 3);
        let c = shapes(kind, 3, 4);
        let prefix = shapes(kind, 2, 3);
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(x.mesh.vertices(), y.mesh.vertices(), "{}: not reproducible", x.name);
        }
        for (x, y) in a.iter().zip(&prefix) {
            assert_eq!(x.mesh.vertices(), y.mesh.vertices(), "{}: depends on count", x.name);
        }
        // Pose 0 is the rest pose whatever the seed; later poses follow the seed.
        assert_eq!(a[0].mesh.vertices(), c[0].mesh.vertices());
        assert_ne!(a[1].mesh.vertices(), c[1].mesh.vertices());
        // Consecutive poses are far apart: interpolating them is not trivial.
        for w in a.windows(2) {
            let d: Vec<f64> =
                w[0].mesh.vertices().iter().zip(w[1].mesh.vertices()).map(|(p, q)| (p - q).norm()).collect();
            let max = d.iter().copied().fold(0.0, f64::max);
            let mean = d.iter().sum::<f64>() / d.len() as f64;
            assert!(max > 0.15 && mean > 0.02, "{} → {}: max {max:.3} m, mean {mean:.3} m", w[0].name, w[1].name);
        }
    }
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn rest_poses_have_the_claimed_anatomy() {
    let h = &shapes(FigureKind::Humanoid, 1, 0)[0].mesh;
    let v = h.vertices();
    let top = v.iter().copied().max_by(|a, b| a.y.total_cmp(&b.y)).unwrap();
    let widest = v.iter().copied().max_by(|a, b| a.x.abs().total_cmp(&b.x.abs())).unwrap();
    let (ymin, ymax) = (v.iter().map(|p| p.y).fold(f64::INFINITY, f64::min), top.y);
    let xext =
        v.iter().map(|p| p.x).fold(f64::NEG_INFINITY, f64::max) - v.iter().map(|p| p.x).fold(f64::INFINITY, f64::min);
    let zext =
        v.iter().map(|p| p.z).fold(f64::NEG_INFINITY, f64::max) - v.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
    assert!(ymax - ymin > xext && xext > zext, "height {} span {xext} depth {zext}", ymax - ymin);
    assert!((1.6..2.0).contains(&(ymax - ymin)), "human-sized: {}", ymax - ymin);
    assert!(top.x.abs() < 0.05, "head on the midline: {top:?}");
    assert!((1.3..1.55).contains(&widest.y), "hands at shoulder height in the T-pose: {widest:?}");
    // Width profile: shoulders (arms) wider than hips; two separate legs below the crotch.
    let width_at = |y0: f64| v.iter().filter(|p| (p.y - y0).abs() < 0.04).map(|p| p.x.abs()).fold(0.0, f64::max);
    assert!(width_at(1.42) > 2.0 * width_at(0.95), "shoulders {} hips {}", width_at(1.42), width_at(0.95));
    assert!(width_at(1.7) < width_at(0.95), "head narrower than hips");
    assert!(!v.iter().any(|p| p.x.abs() < 0.03 && p.y > 0.1 && p.y < 0.75), "legs must be separate below the crotch");
    for side in [1.0, -1.0] {
        assert!(v.iter().any(|p| p.x * side > 0.08 && p.y < ymin + 0.03), "a foot on side {side}");
    }
    // Faces forward (+z): the feet and the nose stick out in front.
    let front_of =
        |ylo: f64, yhi: f64| v.iter().filter(|p| p.y > ylo && p.y < yhi).map(|p| p.z).fold(f64::NEG_INFINITY, f64::max);
    assert!(front_of(0.0, 0.1) > 0.12 && front_of(1.6, 1.75) > 0.1);

    let q = &shapes(FigureKind::Quadruped, 1, 0)[0].mesh;
    let v = q.vertices();
    let ext = |k: usize| {
        v.iter().map(|p| p[k]).fold(f64::NEG_INFINITY, f64::max) - v.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min)
    };
    assert!(ext(0) > ext(1) && ext(0) > 2.0 * ext(2), "longer than tall and wide: {} {} {}", ext(0), ext(1), ext(2));
    let ymin = v.iter().map(|p| p.y).fold(f64::INFINITY, f64::min);
    for sx in [1.0, -1.0] {
        for sz in [1.0, -1.0] {
            assert!(
                v.iter().any(|p| p.x * sx > 0.15 && p.z * sz > 0.05 && p.y < ymin + 0.03),
                "a foot at x sign {sx}, z sign {sz}"
            );
        }
    }
    assert!(!v.iter().any(|p| p.x.abs() < 0.1 && p.y < 0.3), "belly clear of the ground between the legs");
    let top = v.iter().copied().max_by(|a, b| a.y.total_cmp(&b.y)).unwrap();
    let back = v.iter().copied().min_by(|a, b| a.x.total_cmp(&b.x)).unwrap();
    let front = v.iter().copied().max_by(|a, b| a.x.total_cmp(&b.x)).unwrap();
    assert!(top.x > 0.3, "head (ears) highest, at the front: {top:?}");
    assert!(front.y > 0.7, "snout in front: {front:?}");
    assert!(back.y > 0.6 && back.x < -0.7, "tail at the back, raised: {back:?}");
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn rest_poses_do_not_self_intersect_and_poses_barely_do() {
    for kind in KINDS {
        let all = shapes(kind, 25, 11);
        assert_eq!(self_intersecting_faces(&all[0].mesh), 0, "{kind:?} rest pose self-intersects");
        let mut total = 0;
        for s in &all[1..] {
            let bad = self_intersecting_faces(&s.mesh);
            eprintln!("{}: {bad} self-intersecting faces, smallest angle {:.2}°", s.name, min_angle_deg(&s.mesh));
            // A touch in a deep crease is tolerated; anything beyond 0.5 % of the faces is not.
            assert!(bad * 200 <= s.mesh.n_faces(), "{}: {bad} of {} faces intersect", s.name, s.mesh.n_faces());
            total += bad;
        }
        eprintln!("{kind:?}: {total} self-intersecting faces over {} poses", all.len() - 1);
    }
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn vertex_count_follows_the_target() {
    for (kind, target) in [(FigureKind::Humanoid, 1000), (FigureKind::Quadruped, 3000), (FigureKind::Quadruped, 500)] {
        let all =
            generate_with(&GenerateConfig::new(kind, 2, 0), &GenerateOptions { target_vertices: target }).unwrap();
        let n = all[1].mesh.n_vertices();
        assert!(n <= target && n + 10 >= target, "{kind:?}: {n} vertices for a target of {target}");
        assert!(min_angle_deg(&all[0].mesh) > 8.0);
        assert_eq!(Topology::of(&all[1].mesh).genus(all[1].mesh.n_faces()), Some(0));
    }
}

#[test]
fn invalid_configs_are_refused_and_toml_defaults_apply() {
    assert!(matches!(generate(&GenerateConfig::new(FigureKind::Humanoid, 0, 0)), Err(ShapeError::InvalidConfig(_))));
    let tiny = GenerateOptions { target_vertices: 10 };
    assert!(matches!(
        generate_with(&GenerateConfig::new(FigureKind::Quadruped, 1, 0), &tiny),
        Err(ShapeError::InvalidConfig(_))
    ));
    assert_eq!(toml::from_str::<GenerateOptions>("").unwrap(), GenerateOptions::default());
    let cfg: GenerateConfig = toml::from_str("kind = \"quadruped\"\ncount = 4\nseed = 9\n").unwrap();
    assert_eq!(cfg, GenerateConfig { kind: FigureKind::Quadruped, count: 4, seed: 9 });
    assert!(toml::from_str::<GenerateConfig>("kind = \"humanoid\"\ncount = 1\nseed = 0\ncolour = 1\n").is_err());
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn renders_of_both_figures_are_non_trivial() {
    for kind in KINDS {
        let m = &shapes(kind, 1, 0)[0].mesh;
        let opts = RenderOptions { width: 200, height: 200, camera: Camera::orbit(30.0, 15.0), ..Default::default() };
        let img = render_mesh(m, None, &opts).unwrap();
        let fg = img.fraction_not(opts.background);
        assert!((0.05..0.6).contains(&fg), "{kind:?}: foreground fraction {fg}");
        let mut shades: Vec<[u8; 3]> = img.data().chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        shades.sort_unstable();
        shades.dedup();
        assert!(shades.len() > 50, "{kind:?}: only {} colours, shading is missing", shades.len());
        // A heat map of height uses the colormap's range.
        let ys: Vec<f64> = m.vertices().iter().map(|p| p.y).collect();
        let (lo, hi) =
            (ys.iter().copied().fold(f64::INFINITY, f64::min), ys.iter().copied().fold(f64::NEG_INFINITY, f64::max));
        let colors = neuromorph::render::colormap::map_values(&ys, lo, hi, neuromorph::render::colormap::turbo);
        let heat = render_mesh(m, Some(&colors), &RenderOptions { ambient: 1.0, supersample: 1, ..opts }).unwrap();
        assert_ne!(heat, img);
        // Front view of the humanoid: the topmost foreground row shows the head's colour (top of the map).
        if kind == FigureKind::Humanoid {
            let front =
                RenderOptions { camera: Camera::front(), ambient: 1.0, supersample: 1, ..RenderOptions::default() };
            let heat = render_mesh(m, Some(&colors), &front).unwrap();
            let first_row = (0..heat.height())
                .find(|&y| (0..heat.width()).any(|x| heat.pixel(x, y) != Some(front.background)))
                .unwrap();
            let px =
                (0..heat.width()).filter_map(|x| heat.pixel(x, first_row)).find(|&c| c != front.background).unwrap();
            let top = neuromorph::render::colormap::turbo(1.0);
            assert!(px.iter().zip(top).all(|(&a, b)| (a as i32 - b as i32).abs() < 40), "{px:?} vs {top:?}");
        }
    }
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn skinning_weights_are_local_and_follow_the_limbs() {
    use neuromorph::shapes::skeleton::{euler_xyz, skin, skinning_weights};
    let fig = FigureKind::Humanoid.figure();
    let rest = neuromorph::shapes::rest_mesh(FigureKind::Humanoid, 2000).unwrap();
    let w = skinning_weights(&fig.skeleton, &fig.body, rest.vertices(), 0.02);
    let joint = |name: &str| fig.skeleton.joints.iter().position(|j| j.name == name).unwrap() as u32;
    let weight = |i: usize, j: u32| w[i].iter().filter(|x| x.0 == j).map(|x| x.1).sum::<f64>();
    for (i, p) in rest.vertices().iter().enumerate() {
        assert!((w[i].iter().map(|x| x.1).sum::<f64>() - 1.0).abs() < 1e-12);
        if p.x > 0.72 {
            assert!(weight(i, joint("left_elbow")) > 0.999, "hand vertex {p:?}: {:?}", w[i]);
        }
        if p.y > 1.68 {
            assert!(weight(i, joint("neck")) > 0.999, "head vertex {p:?}: {:?}", w[i]);
        }
        if p.x > 0.0 && p.y < 0.8 {
            assert_eq!(weight(i, joint("right_hip")) + weight(i, joint("right_knee")), 0.0, "left leg {p:?}");
        }
    }
    // Bending only the left elbow moves the left forearm and hand and nothing 20 cm or more from the
    // elbow (the blend zone decays like exp(-d / 2 cm) and is cut below 0.1 %).
    let mut rot = vec![neuromorph::math::Mat3::identity(); fig.skeleton.joints.len()];
    rot[joint("left_elbow") as usize] = euler_xyz(0.0, -1.0, 0.0);
    let posed = skin(rest.vertices(), &w, &fig.skeleton.world_transforms(&rot));
    for (p, q) in rest.vertices().iter().zip(&posed) {
        if p.x < 0.25 {
            assert!((p - q).norm() < 1e-12, "{p:?} moved to {q:?}");
        }
        if p.x > 0.6 {
            assert!((p - q).norm() > 0.05, "forearm vertex {p:?} did not follow the elbow");
        }
    }
}

//! Properties of `decimate` and `random_remeshings` on analytic meshes (sphere, torus, two
//! components, open cylinder, flat grid) and on FAUST_r shapes.

use crate::common;

use std::collections::BTreeSet;
use std::path::PathBuf;

use common::icosphere;
use neuromorph::geometry::decimate::{decimate, DecimateError, DecimateOptions, Decimation};
use neuromorph::geometry::random_remeshing::{random_remeshings, RemeshOptions, Remeshing, ResolutionDraw};
use neuromorph::geometry::{vertex_normals, NormalWeighting};
use neuromorph::math::Vec3;
use neuromorph::mesh::{Mesh, Topology};

// ---------------------------------------------------------------------------------------------
// Analytic meshes

/// `nu × nv` quads split into triangles; wraps in u always and in v when `closed_v`.
fn param_grid(nu: usize, nv: usize, closed_v: bool, point: impl Fn(f64, f64) -> Vec3) -> Mesh {
    let rows = if closed_v { nv } else { nv + 1 };
    let mut v = Vec::new();
    for j in 0..rows {
        for i in 0..nu {
            v.push(point(i as f64 / nu as f64, j as f64 / nv as f64));
        }
    }
    let id = |i: usize, j: usize| ((j % rows) * nu + (i % nu)) as u32;
    let mut f = Vec::new();
    for j in 0..nv {
        for i in 0..nu {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            // Alternate the diagonal so the triangulation has no preferred direction.
            if (i + j) % 2 == 0 {
                f.extend([[a, b, c], [a, c, d]]);
            } else {
                f.extend([[a, b, d], [b, c, d]]);
            }
        }
    }
    Mesh::new(v, f).unwrap()
}

fn torus() -> Mesh {
    use std::f64::consts::TAU;
    param_grid(48, 24, true, |u, v| {
        let (r, s) = (1.0, 0.35);
        let (cu, su, cv, sv) = ((TAU * u).cos(), (TAU * u).sin(), (TAU * v).cos(), (TAU * v).sin());
        // Outward normal with counter-clockwise faces.
        Vec3::new((r + s * cv) * cu, (r + s * cv) * su, s * sv)
    })
}

fn open_cylinder() -> Mesh {
    use std::f64::consts::TAU;
    param_grid(40, 20, false, |u, v| Vec3::new((TAU * u).cos(), (TAU * u).sin(), 2.0 * v))
}

/// A wavy height field over the unit square (an open disk with one boundary loop).
fn height_field(flat: bool) -> Mesh {
    let n = 30;
    let mut v = Vec::new();
    for j in 0..=n {
        for i in 0..=n {
            let (x, y) = (i as f64 / n as f64, j as f64 / n as f64);
            let z = if flat { 0.0 } else { 0.1 * (6.0 * x).sin() * (4.0 * y).cos() };
            v.push(Vec3::new(x, y, z));
        }
    }
    let id = |i: usize, j: usize| (j * (n + 1) + i) as u32;
    let mut f = Vec::new();
    for j in 0..n {
        for i in 0..n {
            f.extend([[id(i, j), id(i + 1, j), id(i + 1, j + 1)], [id(i, j), id(i + 1, j + 1), id(i, j + 1)]]);
        }
    }
    Mesh::new(v, f).unwrap()
}

fn two_spheres() -> Mesh {
    let a = icosphere(3);
    let b = icosphere(2);
    let n = a.n_vertices() as u32;
    let (mut v, mut f) = a.into_parts();
    let (vb, fb) = b.into_parts();
    v.extend(vb.iter().map(|p| p * 0.5 + Vec3::new(3.0, 0.0, 0.0)));
    f.extend(fb.iter().map(|t| t.map(|k| k + n)));
    Mesh::new(v, f).unwrap()
}

fn tetrahedron() -> Mesh {
    Mesh::from_arrays(
        &[[0., 0., 0.], [1., 0., 0.], [0., 1., 0.], [0., 0., 1.]],
        &[[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    )
    .unwrap()
}

fn faust_shapes(k: usize) -> Option<Vec<(String, Mesh)>> {
    let dir: PathBuf = common::shared_dir()?.join("data/faust_r/shapes");
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&dir).ok()?.filter_map(|e| e.ok().map(|e| e.path())).collect();
    paths.retain(|p| p.extension().is_some_and(|e| e == "off"));
    paths.sort();
    if paths.len() < k {
        return None;
    }
    // Spread over the dataset: different subjects and poses.
    let step = paths.len() / k;
    Some(
        (0..k)
            .map(|i| {
                let p = &paths[i * step];
                (p.file_name().unwrap().to_string_lossy().into_owned(), neuromorph::mesh::io::read_mesh(p).unwrap())
            })
            .collect(),
    )
}

// ---------------------------------------------------------------------------------------------
// Checks

fn opts(target: usize) -> DecimateOptions {
    DecimateOptions { target_vertices: target, ..DecimateOptions::default() }
}

fn normalized_faces(faces: impl IntoIterator<Item = [u32; 3]>) -> BTreeSet<[u32; 3]> {
    // Rotate each triangle to start at its smallest index (orientation kept).
    faces
        .into_iter()
        .map(|t| {
            let k = (0..3).min_by_key(|&k| t[k]).unwrap();
            [t[k], t[(k + 1) % 3], t[(k + 2) % 3]]
        })
        .collect()
}

/// Everything `decimate` promises about `d` as a decimation of `input` to `target` vertices.
fn check_decimation(name: &str, input: &Mesh, d: &Decimation, target: usize) {
    let out = &d.mesh;
    assert_eq!(out.n_vertices(), target, "{name}: vertex count");
    assert_eq!(d.samples.len(), target, "{name}: samples length");
    assert!(d.samples.windows(2).all(|w| w[0] < w[1]), "{name}: samples strictly ascending");
    assert!(d.samples.iter().all(|&s| (s as usize) < input.n_vertices()), "{name}: samples in range");
    for (k, &s) in d.samples.iter().enumerate() {
        let (a, b) = (out.vertices()[k], input.vertices()[s as usize]);
        assert!(
            (0..3).all(|c| a[c].to_bits() == b[c].to_bits()),
            "{name}: output vertex {k} is not bitwise input vertex {s}"
        );
    }

    let ti = Topology::of(input);
    let to = Topology::of(out);
    assert!(to.is_edge_manifold(), "{name}: {} non-manifold edges", to.n_non_manifold_edges());
    assert!(to.index_degenerate_faces.is_empty(), "{name}: index-degenerate faces");
    assert!(to.unreferenced.is_empty(), "{name}: unreferenced output vertices");
    assert_eq!(to.is_closed(), ti.is_closed(), "{name}: closedness changed");
    assert_eq!(to.n_components, ti.n_components, "{name}: component count");
    assert_eq!(
        to.euler_characteristic(out.n_faces()),
        ti.euler_characteristic(input.n_faces()),
        "{name}: Euler characteristic (genus / boundary loops) changed"
    );
    assert_eq!(to.genus(out.n_faces()), ti.genus(input.n_faces()), "{name}: genus");
    assert_eq!(normalized_faces(out.faces().iter().copied()).len(), out.n_faces(), "{name}: duplicate faces");

    // No flipped or degenerate face: each output face agrees with the input surface normal at its
    // corners (area-weighted input normals of the original vertices).
    // Faces kept verbatim from the input are exempt (a coarse input may already have faces that
    // disagree with its own vertex normals); every new face must agree.
    let n0 = vertex_normals(input, NormalWeighting::Area);
    let input_faces = normalized_faces(input.faces().iter().copied());
    let mut corners_agree = 0usize;
    let mut n_new = 0usize;
    for (f, t) in out.faces().iter().enumerate() {
        let p = out.triangle(f);
        let nf = (p[1] - p[0]).cross(&(p[2] - p[0]));
        assert!(nf.norm() > 0.0, "{name}: face {f} has zero area");
        let orig = t.map(|k| d.samples[k as usize]);
        if input_faces.contains(&normalized_faces([orig]).into_iter().next().unwrap()) {
            continue;
        }
        n_new += 1;
        let ns: Vec<Vec3> = orig.iter().map(|&s| n0[s as usize]).collect();
        let sum: Vec3 = ns.iter().sum();
        assert!(nf.dot(&sum) > 0.0, "{name}: face {f} faces away from the input surface");
        corners_agree += ns.iter().filter(|n| nf.dot(n) > 0.0).count();
    }
    let frac = if n_new == 0 { 1.0 } else { corners_agree as f64 / (3 * n_new) as f64 };
    // Coarse meshes of thin parts (fingers at a few hundred vertices) legitimately have faces that
    // span regions whose normals differ by more than 90°, so single corners may disagree.
    // (A fraction over a handful of new faces says nothing, hence the minimum count.)
    assert!(
        n_new < 50 || frac > 0.9,
        "{name}: only {frac:.4} of {n_new} new faces' corners agree with the input normal"
    );
}

// ---------------------------------------------------------------------------------------------
// Analytic tests

#[test]
fn analytic_meshes_keep_topology_and_exact_count() {
    let cases: Vec<(&str, Mesh, Vec<usize>)> = vec![
        ("icosphere", icosphere(3), vec![600, 300, 100, 20, 4]),
        ("torus", torus(), vec![1000, 400, 100, 30]),
        ("two_spheres", two_spheres(), vec![700, 300, 60, 8]),
        ("open_cylinder", open_cylinder(), vec![700, 300, 100, 40]),
        ("height_field", height_field(false), vec![800, 300, 60, 10]),
        ("flat_grid", height_field(true), vec![800, 300, 60]),
    ];
    for (name, mesh, targets) in cases {
        for &target in &targets {
            for randomize in [0.0, 1.0] {
                let o = DecimateOptions { randomize, seed: 7, ..opts(target) };
                let d = decimate(&mesh, &o).unwrap_or_else(|e| panic!("{name} → {target}: {e}"));
                check_decimation(&format!("{name}→{target} (randomize {randomize})"), &mesh, &d, target);
            }
        }
    }
}

#[test]
fn boundary_shape_is_kept_on_open_meshes() {
    // With boundary planes the boundary loops stay on the input boundary: every output boundary
    // vertex is an input boundary vertex.
    for mesh in [open_cylinder(), height_field(false)] {
        let d = decimate(&mesh, &opts(150)).unwrap();
        let ti = Topology::of(&mesh);
        let mut boundary_in = vec![false; mesh.n_vertices()];
        ti.edges.iter().filter(|e| e.faces == 1).for_each(|e| {
            boundary_in[e.a as usize] = true;
            boundary_in[e.b as usize] = true;
        });
        let to = Topology::of(&d.mesh);
        for e in to.edges.iter().filter(|e| e.faces == 1) {
            for k in [e.a, e.b] {
                assert!(boundary_in[d.samples[k as usize] as usize], "output boundary vertex {k} was interior");
            }
        }
    }
}

#[test]
fn minimum_sizes_and_unreachable_targets() {
    // A tetrahedron cannot lose a vertex without ceasing to be a closed surface.
    let tet = tetrahedron();
    assert_eq!(decimate(&tet, &opts(3)), Err(DecimateError::Unreachable { target: 3, reached: 4 }));
    let sphere = icosphere(2);
    let d = decimate(&sphere, &opts(4)).unwrap();
    check_decimation("icosphere→4", &sphere, &d, 4);
    assert!(matches!(decimate(&sphere, &opts(3)), Err(DecimateError::Unreachable { target: 3, reached: 4 })));
    // Two components stop at two tetrahedra.
    let two = two_spheres();
    assert!(matches!(decimate(&two, &opts(7)), Err(DecimateError::Unreachable { target: 7, reached: 8 })));
    // A torus cannot be reduced to a handful of vertices; the error says where it stopped.
    match decimate(&torus(), &opts(4)) {
        Err(DecimateError::Unreachable { target: 4, reached }) => assert!(reached >= 7, "torus stopped at {reached}"),
        other => panic!("torus → 4 should be unreachable, got {other:?}"),
    }
}

#[test]
fn identity_unreferenced_and_invalid_inputs() {
    let sphere = icosphere(2);
    let n = sphere.n_vertices();
    for target in [n, n + 10] {
        let d = decimate(&sphere, &opts(target)).unwrap();
        assert_eq!(d.mesh, sphere);
        assert_eq!(d.samples, (0..n as u32).collect::<Vec<_>>());
    }
    // An unreferenced vertex is dropped and does not count.
    let (mut v, f) = sphere.clone().into_parts();
    v.insert(0, Vec3::new(9.0, 9.0, 9.0));
    let shifted = Mesh::new(v, f.iter().map(|t| t.map(|k| k + 1)).collect()).unwrap();
    let d = decimate(&shifted, &opts(n)).unwrap();
    assert_eq!(d.samples, (1..=n as u32).collect::<Vec<_>>());
    assert_eq!(d.mesh, sphere);
    let d = decimate(&shifted, &opts(50)).unwrap();
    assert!(!d.samples.contains(&0));
    check_decimation("sphere+stray→50", &shifted, &d, 50);

    let empty = Mesh::new(vec![Vec3::zeros(); 3], vec![]).unwrap();
    assert_eq!(decimate(&empty, &opts(2)), Err(DecimateError::Empty { n_vertices: 3 }));
    let fin = Mesh::from_arrays(
        &[[0., 0., 0.], [1., 0., 0.], [0., 1., 0.], [0., -1., 0.], [0., 0., 1.]],
        &[[0, 1, 2], [1, 0, 3], [0, 1, 4]],
    )
    .unwrap();
    assert!(matches!(decimate(&fin, &opts(3)), Err(DecimateError::NonManifoldEdge { a: 0, b: 1, faces: 3 })));
    let bowtie = Mesh::from_arrays(
        &[[0., 0., 0.], [1., 0., 0.], [1., 1., 0.], [-1., 0., 0.], [-1., -1., 0.]],
        &[[0, 1, 2], [0, 3, 4]],
    )
    .unwrap();
    assert!(matches!(decimate(&bowtie, &opts(3)), Err(DecimateError::NonManifoldVertex { vertex: 0, fans: 2 })));
    let degenerate = Mesh::from_arrays(&[[0., 0., 0.], [1., 0., 0.], [0., 1., 0.]], &[[0, 1, 1]]).unwrap();
    assert!(matches!(decimate(&degenerate, &opts(2)), Err(DecimateError::DegenerateFace { face: 0, .. })));
    let bad = DecimateOptions { randomize: -1.0, ..opts(10) };
    assert!(matches!(decimate(&sphere, &bad), Err(DecimateError::InvalidOption { name: "randomize", .. })));
}

#[test]
fn deterministic_per_seed_and_seed_sensitive() {
    for mesh in [icosphere(3), torus(), height_field(true)] {
        let greedy = decimate(&mesh, &opts(200)).unwrap();
        let greedy_other_seed = decimate(&mesh, &DecimateOptions { seed: 99, ..opts(200) }).unwrap();
        assert_eq!(greedy, greedy_other_seed, "randomize = 0 must ignore the seed");
        let r = |seed| decimate(&mesh, &DecimateOptions { seed, randomize: 1.0, ..opts(200) }).unwrap();
        let (a, a2, b) = (r(1), r(1), r(2));
        assert_eq!(a, a2, "same seed, same result");
        assert_ne!(a.samples, b.samples, "different seeds should pick different vertices");
        assert_ne!(a.mesh.faces(), b.mesh.faces());
        assert_ne!(a.samples, greedy.samples);
    }
}

// ---------------------------------------------------------------------------------------------
// Remeshings

fn check_remeshing(name: &str, sub: &Mesh, r: &Remeshing) {
    let n = r.idx.len();
    assert!(r.idx.iter().all(|&i| (i as usize) < sub.n_vertices()), "{name}: idx out of range");
    assert!(r.idx.windows(2).all(|w| w[0] < w[1]), "{name}: idx not strictly ascending");
    assert!(r.faces.iter().flatten().all(|&k| (k as usize) < n), "{name}: face refers to an unlisted vertex");
    let m = Mesh::new(r.idx.iter().map(|&i| sub.vertices()[i as usize]).collect(), r.faces.clone()).unwrap();
    let d = Decimation { mesh: m, samples: r.idx.clone() };
    check_decimation(name, sub, &d, n);
}

/// Face set in sub-mesh numbering.
fn face_set(r: &Remeshing) -> BTreeSet<[u32; 3]> {
    normalized_faces(r.faces.iter().map(|t| t.map(|k| r.idx[k as usize])))
}

fn remeshings_valid_and_distinct(sub: &Mesh) {
    let n = sub.n_vertices();
    let o =
        RemeshOptions { count: 6, r_min: 200, r_max: None, draw: ResolutionDraw::Grid, seed: 3, ..Default::default() };
    let rs = random_remeshings(sub, &o).unwrap();
    let expected: Vec<usize> = (0..6).map(|k| (200.0 + k as f64 / 5.0 * (n - 200) as f64).round() as usize).collect();
    assert_eq!(rs.iter().map(Remeshing::resolution).collect::<Vec<_>>(), expected);
    for (k, r) in rs.iter().enumerate() {
        check_remeshing(&format!("grid remeshing {k}"), sub, r);
    }
    assert_eq!(rs[5].idx, (0..n as u32).collect::<Vec<_>>(), "r = n gives the sub-mesh itself");
    assert_eq!(rs[5].faces, sub.faces());

    // Several remeshings at one resolution: pairwise different triangulations.
    let same = RemeshOptions {
        count: 4,
        r_min: 500,
        r_max: Some(500),
        draw: ResolutionDraw::Uniform,
        seed: 11,
        ..Default::default()
    };
    let rs = random_remeshings(sub, &same).unwrap();
    let sets: Vec<_> = rs.iter().map(face_set).collect();
    for i in 0..rs.len() {
        check_remeshing(&format!("r=500 #{i}"), sub, &rs[i]);
        assert_eq!(rs[i].resolution(), 500);
        for j in 0..i {
            assert_ne!(sets[i], sets[j], "remeshings {i} and {j} at r = 500 have the same faces");
            let shared = sets[i].intersection(&sets[j]).count();
            assert!(shared < sets[i].len() * 9 / 10, "remeshings {i}, {j} share {shared}/{} faces", sets[i].len());
            assert_ne!(rs[i].idx, rs[j].idx);
        }
    }
    // Independent of the thread count.
    let single =
        rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap().install(|| random_remeshings(sub, &same));
    assert_eq!(single.unwrap(), rs);
    assert_eq!(random_remeshings(sub, &same).unwrap(), rs);
}

#[test]
fn remeshings_of_an_icosphere() {
    remeshings_valid_and_distinct(&icosphere(4));
}

#[test]
fn remesh_resolution_draws() {
    let o = RemeshOptions { count: 500, r_min: 200, r_max: Some(300), seed: 5, ..Default::default() };
    let rs = neuromorph::geometry::random_remeshing::draw_resolutions(2000, &o).unwrap();
    assert!(rs.iter().all(|&r| (200..=300).contains(&r)));
    assert!(rs.contains(&200) && rs.contains(&300), "endpoints are drawn");
    let bad = RemeshOptions { r_min: 0, ..o };
    assert!(neuromorph::geometry::random_remeshing::draw_resolutions(2000, &bad).is_err());
}

// ---------------------------------------------------------------------------------------------
// FAUST_r

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn faust_decimation_properties() {
    let Some(shapes) = faust_shapes(5) else {
        common::skip("../shared/data/faust_r/shapes not found");
        return;
    };
    for (name, mesh) in &shapes {
        for target in [2000, 500] {
            let t0 = std::time::Instant::now();
            let d = decimate(mesh, &opts(target)).unwrap_or_else(|e| panic!("{name} → {target}: {e}"));
            eprintln!("{name}: {} → {target} in {:.1} ms", mesh.n_vertices(), t0.elapsed().as_secs_f64() * 1e3);
            check_decimation(&format!("{name}→{target}"), mesh, &d, target);
        }
        let r = decimate(mesh, &DecimateOptions { randomize: 1.0, seed: 4, ..opts(2000) }).unwrap();
        check_decimation(&format!("{name}→2000 randomized"), mesh, &r, 2000);
    }
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn faust_remeshings_valid_and_distinct() {
    let Some(shapes) = faust_shapes(1) else {
        common::skip("../shared/data/faust_r/shapes not found");
        return;
    };
    let sub = decimate(&shapes[0].1, &opts(2000)).unwrap().mesh;
    remeshings_valid_and_distinct(&sub);
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn default_remeshings_of_real_sub_meshes_are_valid() {
    let Some(shared) = common::shared_dir() else {
        common::skip("../shared not found");
        return;
    };
    let paths = [
        shared.join("data/faust_r/shapes/000.off"),
        shared.join("data/faust_r/shapes/099.off"),
        shared.join("data/smal_r/shapes_train/dog2.off"),
    ];
    if !paths.iter().all(|p| p.is_file()) {
        common::skip("FAUST_r / SMAL_r shapes not found");
        return;
    }
    for path in &paths {
        let full = neuromorph::mesh::io::read_mesh(path).unwrap();
        let sub = decimate(&full, &opts(2000)).unwrap().mesh;
        let t0 = std::time::Instant::now();
        let rs = random_remeshings(&sub, &RemeshOptions { seed: 17, ..Default::default() })
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        eprintln!("{}: 64 remeshings in {:.0} ms", path.display(), t0.elapsed().as_secs_f64() * 1e3);
        assert_eq!(rs.len(), 64);
        let res: Vec<usize> = rs.iter().map(Remeshing::resolution).collect();
        assert!(res.iter().all(|&r| (200..=2000).contains(&r)));
        assert!(
            res.iter().min() < Some(&400) && res.iter().max() > Some(&1600),
            "uniform draw covers the range: {res:?}"
        );
        for (i, r) in rs.iter().enumerate() {
            check_remeshing(&format!("{} remeshing {i}", path.display()), &sub, r);
        }
    }
}

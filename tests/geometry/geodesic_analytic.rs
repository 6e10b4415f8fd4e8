//! Geodesics on meshes with known distances: planar grids (Euclidean), a plane of obtuse
//! triangles, an icosphere (great circles), plus components, matrix properties and determinism.

use crate::common;
use crate::geodesic_support;

use geodesic_support::{great_circle, mean_rel_error, obtuse_plane, plane_grid};
use neuromorph::geometry::geodesic::{
    distance_matrix, distances_from_points, geodesic_distances, FastMarching, FastMarchingOptions, FrontModel,
    GeodesicError, GeodesicMethod, GeodesicSolver,
};
use neuromorph::math::Vec3;
use neuromorph::mesh::Mesh;

fn euclid(mesh: &Mesh, s: usize) -> Vec<f64> {
    let p = mesh.vertices()[s];
    mesh.vertices().iter().map(|v| (v - p).norm()).collect()
}

fn max_rel(got: &[f64], exact: &[f64], min: f64) -> f64 {
    got.iter().zip(exact).filter(|(_, e)| **e >= min).map(|(g, e)| (g - e).abs() / e).fold(0.0, f64::max)
}

#[test]
fn plane_grid_fmm_close_dijkstra_worse() {
    let m = plane_grid(40, 40, 1.0, 1.0);
    let src = 20 * 41 + 20; // the centre: fronts run against and along the diagonals
    let exact = euclid(&m, src);
    let fmm = geodesic_distances(&m, &[src as u32], GeodesicMethod::FastMarching).unwrap();
    let dij = geodesic_distances(&m, &[src as u32], GeodesicMethod::Dijkstra).unwrap();
    let planar = planar_fmm(&m).distances_from(&[src as u32]).unwrap();
    let (e_fmm, e_planar, e_dij) =
        (mean_rel_error(&fmm, &exact, 0.01), mean_rel_error(&planar, &exact, 0.01), mean_rel_error(&dij, &exact, 0.01));
    eprintln!("plane grid 41x41: mean rel error FMM {e_fmm:.2e}, planar-front FMM {e_planar:.4}, Dijkstra {e_dij:.4}");
    // The point-source update reproduces a planar point source exactly.
    assert!(e_fmm < 1e-12, "FMM error {e_fmm}");
    assert!(e_planar < 0.03, "planar-front FMM error {e_planar}");
    assert!(e_dij > 3.0 * e_planar, "Dijkstra {e_dij} should be visibly worse than FMM {e_planar}");
    assert!(planar.iter().zip(&exact).all(|(g, e)| *g >= e - 1e-9));
    // Never shorter than the straight line (up to rounding), exact along the axes.
    assert!(fmm.iter().zip(&exact).all(|(g, e)| *g >= e - 1e-9));
    assert!((fmm[20 * 41 + 40] - 0.5).abs() < 1e-12);
    // Multi-source is the pointwise minimum of the single-source fields.
    let two = geodesic_distances(&m, &[0, 40 * 41 + 40], GeodesicMethod::FastMarching).unwrap();
    let a = geodesic_distances(&m, &[0], GeodesicMethod::FastMarching).unwrap();
    let b = geodesic_distances(&m, &[40 * 41 + 40], GeodesicMethod::FastMarching).unwrap();
    let worst = (0..m.n_vertices())
        .map(|i| two[i] - a[i].min(b[i]))
        .fold(0.0, |w: f64, x| if x.abs() > w.abs() { x } else { w });
    eprintln!("two sources vs min of single-source fields: worst difference {worst:.3e}");
    assert!(worst.abs() < 1e-12);
}

fn planar_fmm(m: &Mesh) -> GeodesicSolver {
    GeodesicSolver::FastMarching(FastMarching::with_options(
        m,
        FastMarchingOptions { front: FrontModel::Planar, ..Default::default() },
    ))
}

#[test]
fn planar_front_converges_under_refinement_dijkstra_does_not() {
    let errs: Vec<(f64, f64)> = [10usize, 20, 40]
        .iter()
        .map(|&k| {
            let m = plane_grid(k, k, 1.0, 1.0);
            let exact = euclid(&m, 0);
            let fmm = planar_fmm(&m).distances_from(&[0]).unwrap();
            let dij = geodesic_distances(&m, &[0], GeodesicMethod::Dijkstra).unwrap();
            (max_rel(&fmm, &exact, 0.3), max_rel(&dij, &exact, 0.3))
        })
        .collect();
    eprintln!("max rel error (d ≥ 0.3) planar-front FMM / Dijkstra at 10, 20, 40 cells: {errs:?}");
    assert!(errs[2].0 < errs[0].0 * 0.7, "FMM error must shrink: {errs:?}");
    assert!(errs[2].1 > 0.05, "Dijkstra keeps its zig-zag error: {errs:?}");
}

#[test]
fn obtuse_triangles_are_unfolded() {
    let m = obtuse_plane(60, 120);
    let fm = FastMarching::new(&m);
    let stats = fm.stats();
    assert!(stats.obtuse_corners > 0 && stats.obtuse_unfolded * 10 > stats.obtuse_corners * 9, "{stats:?}");
    let src = 60 * 61 + 30; // the middle row
    let exact = euclid(&m, src);
    let dij = geodesic_distances(&m, &[src as u32], GeodesicMethod::Dijkstra).unwrap();
    eprintln!("obtuse plane, Dijkstra: mean rel error {:.4}", mean_rel_error(&dij, &exact, 0.05));
    for (front, bound) in [(FrontModel::PointSource, 1e-9), (FrontModel::Planar, 0.03)] {
        let run = |unfold_obtuse| {
            let opts = FastMarchingOptions { unfold_obtuse, front, ..Default::default() };
            let d = GeodesicSolver::FastMarching(FastMarching::with_options(&m, opts)).distances_from(&[src as u32]);
            d.unwrap()
        };
        let (with, without) = (run(true), run(false));
        let (e_with, e_without) = (mean_rel_error(&with, &exact, 0.05), mean_rel_error(&without, &exact, 0.05));
        eprintln!("obtuse plane, {front:?} front: mean rel error unfolded {e_with:.2e}, not unfolded {e_without:.4}");
        assert!(e_with < bound, "unfolded FMM error {e_with}");
        assert!(e_with * 2.0 < e_without, "unfolding must help: {e_with} vs {e_without}");
        assert!(with.iter().zip(&exact).all(|(g, e)| *g >= e - 1e-9), "never below the straight line");
    }
    assert!(fm.stats().degenerate_corners == 0);
}

#[test]
fn sphere_great_circles() {
    let m = common::icosphere(4);
    let v = m.vertices();
    let solver = GeodesicSolver::new(&m, GeodesicMethod::FastMarching).unwrap();
    let dsolver = GeodesicSolver::new(&m, GeodesicMethod::Dijkstra).unwrap();
    let sources: Vec<u32> = (0..m.n_vertices() as u32).step_by(251).collect();
    let fields = distances_from_points(&solver, &sources).unwrap();
    let dfields = distances_from_points(&dsolver, &sources).unwrap();
    let (mut e, mut ed) = (0.0, 0.0);
    for (k, &s) in sources.iter().enumerate() {
        let exact: Vec<f64> = v.iter().map(|p| great_circle(&v[s as usize], p)).collect();
        e += mean_rel_error(&fields[k], &exact, 0.01);
        ed += mean_rel_error(&dfields[k], &exact, 0.01);
    }
    let (e, ed) = (e / sources.len() as f64, ed / sources.len() as f64);
    eprintln!("icosphere 2562: mean rel error vs great circle FMM {e:.4}, Dijkstra {ed:.4}");
    assert!(e < 0.005, "FMM vs great circles {e}");
    assert!(ed > e);
    // The antipode is at π (up to the inscribed polyhedron's shortening and first-order error).
    let anti = (0..v.len()).min_by(|&a, &b| v[a].dot(&v[0]).total_cmp(&v[b].dot(&v[0]))).unwrap();
    let d = fields[0][anti];
    assert!((d - std::f64::consts::PI).abs() / std::f64::consts::PI < 0.02, "antipode at {d}");
}

fn two_triangles_apart() -> Mesh {
    Mesh::from_arrays(
        &[[0., 0., 0.], [1., 0., 0.], [0., 1., 0.], [5., 0., 0.], [6., 0., 0.], [5., 1., 0.], [9., 9., 9.]],
        &[[0, 1, 2], [3, 4, 5]],
    )
    .unwrap()
}

#[test]
fn components_and_unreferenced_are_infinite() {
    let m = two_triangles_apart();
    for method in [GeodesicMethod::FastMarching, GeodesicMethod::Dijkstra] {
        let d = geodesic_distances(&m, &[0], method).unwrap();
        assert_eq!(&d[..3], &[0.0, 1.0, 1.0]);
        assert!(d[3..].iter().all(|x| x.is_infinite()));
        let dm = distance_matrix(&m, method).unwrap();
        assert_eq!(dm.n, 7);
        assert!(dm.get(0, 4).is_infinite() && dm.get(6, 6) == 0.0 && dm.get(6, 0).is_infinite());
        assert_eq!(dm.clamped().get(0, 4), 2.0);
        assert_eq!(dm.clamped().get(0, 1), 1.0);
    }
}

#[test]
fn errors_not_panics() {
    let m = two_triangles_apart();
    let s = GeodesicSolver::new(&m, GeodesicMethod::FastMarching).unwrap();
    assert_eq!(s.distances_from(&[7]), Err(GeodesicError::SourceOutOfRange { source_vertex: 7, n_vertices: 7 }));
    assert!(distances_from_points(&s, &[0, 99]).is_err());
    assert!(s.distances_from(&[]).unwrap().iter().all(|d| d.is_infinite()));
    // Degenerate and non-manifold input: repeated indices, zero-area faces, a fin on one edge.
    let bad = Mesh::from_arrays(
        &[[0., 0., 0.], [1., 0., 0.], [0., 1., 0.], [0., -1., 0.], [0., 0., 1.], [2., 0., 0.]],
        &[[0, 1, 2], [1, 0, 3], [0, 1, 4], [2, 2, 4], [0, 1, 5]],
    )
    .unwrap();
    let empty = Mesh::new(vec![], vec![]).unwrap();
    for method in [GeodesicMethod::FastMarching, GeodesicMethod::Dijkstra] {
        let d = geodesic_distances(&bad, &[0], method).unwrap();
        assert!(d.iter().all(|x| x.is_finite() && *x >= 0.0), "{d:?}");
        assert_eq!(distance_matrix(&empty, method).unwrap().n, 0);
    }
}

#[test]
fn matrix_symmetric_zero_diagonal_deterministic() {
    let m = common::icosphere(2);
    let n = m.n_vertices();
    let d1 = distance_matrix(&m, GeodesicMethod::FastMarching).unwrap();
    let d2 = distance_matrix(&m, GeodesicMethod::FastMarching).unwrap();
    assert_eq!(d1, d2, "parallel matrix must be bit-identical run to run");
    let solver = GeodesicSolver::new(&m, GeodesicMethod::FastMarching).unwrap();
    let mut asym: f64 = 0.0;
    for i in 0..n {
        assert_eq!(d1.get(i, i), 0.0);
        let row = solver.distances_from(&[i as u32]).unwrap();
        for (j, &r) in row.iter().enumerate() {
            assert_eq!(d1.get(i, j), d1.get(j, i));
            assert!(d1.get(i, j).is_finite());
            asym = asym.max((r - d1.get(i, j) as f64).abs());
        }
    }
    // The raw fields are nearly symmetric already: symmetrising only averages first-order errors.
    eprintln!("largest |D_ij − ½(D_ij + D_ji)| = {asym:.2e}");
    assert!(asym < 0.02);
    // The matrix rows agree with the single-source API.
    let rows = distances_from_points(&solver, &[5, 17]).unwrap();
    assert_eq!(rows[0], solver.distances_from(&[5]).unwrap());
    assert_eq!(rows.len(), 2);
}

#[test]
fn method_serde_snake_case() {
    assert_eq!(serde_json::to_string(&GeodesicMethod::FastMarching).unwrap(), "\"fast_marching\"");
    let m: GeodesicMethod = serde_json::from_str("\"dijkstra\"").unwrap();
    assert_eq!(m, GeodesicMethod::Dijkstra);
    assert_eq!(GeodesicMethod::default(), GeodesicMethod::FastMarching);
    let _ = Vec3::zeros();
}

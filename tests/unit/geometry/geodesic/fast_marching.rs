//! Unit tests of `src/geometry/geodesic/fast_marching.rs`.

use neuromorph::geometry::geodesic::fast_marching::*;

#[test]
fn stencil_recovers_planar_fronts() {
    // C at the origin, P = (1, 0), Q = (0.3, 0.9) in 3-D on z = 0; plane waves from many directions.
    let (p, q) = ([1.0f64, 0.0], [0.3f64, 0.9]);
    let (a, b) = (1.0, (0.09f64 + 0.81).sqrt());
    let st = Stencil::new(0, 1, a, b, 0.3 / b, 0.9 / b);
    for k in 0..32 {
        let phi = std::f64::consts::PI * (k as f64 / 32.0) * 2.0;
        let g = [phi.cos(), phi.sin()]; // direction of propagation
        let d = |x: [f64; 2]| 10.0 + g[0] * x[0] + g[1] * x[1];
        let got = st.solve_planar(d(p), d(q));
        // Upwind if −g lies in the cone of P and Q.
        let w = [-g[0], -g[1]];
        let inside = cross(p, w) >= 0.0 && cross(w, q) >= 0.0;
        if inside {
            assert!((got - d([0.0, 0.0])).abs() < 1e-12, "phi {phi}: {got} vs {}", d([0.0, 0.0]));
        } else {
            assert!(got >= d([0.0, 0.0]) - 1e-12);
        }
    }
}

#[test]
fn point_source_stencil_is_exact_in_the_plane() {
    let (p, q) = ([1.0f64, 0.0], [0.3f64, 0.9]);
    let b = (0.09f64 + 0.81).sqrt();
    let st = Stencil::new(0, 1, 1.0, b, 0.3 / b, 0.9 / b);
    let dist = |s: [f64; 2], x: [f64; 2]| ((s[0] - x[0]).powi(2) + (s[1] - x[1]).powi(2)).sqrt();
    // Sources beyond PQ, seen through it from C: exact; sources off to the side: no answer.
    for s in [[2.0, 2.0], [0.9, 1.5], [3.0, 0.2], [0.8, 1.2]] {
        let got = st.solve_point_source(dist(s, p), dist(s, q)).unwrap();
        assert!((got - dist(s, [0.0, 0.0])).abs() < 1e-12, "{s:?}");
    }
    assert!(st.solve_point_source(dist([3.0, -1.0], p), dist([3.0, -1.0], q)).is_none());
}

#[test]
fn unfold_point_is_on_far_side() {
    let r = unfold_point([1.0, 0.0], [0.0, 1.0], 1.0, 1.0).unwrap();
    assert!((r[0] - 1.0).abs() < 1e-12 && (r[1] - 1.0).abs() < 1e-12);
}

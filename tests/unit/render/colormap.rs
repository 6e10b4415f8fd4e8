//! Unit tests of `src/render/colormap.rs`.

use neuromorph::render::colormap::*;

#[test]
fn turbo_matches_reference_table_at_known_points() {
    // Entries 0, 64, 128, 192 and 255 of the published 256-entry Turbo table, ×255 rounded.
    let reference =
        [(0, [48, 18, 59]), (64, [40, 188, 235]), (128, [164, 252, 60]), (192, [251, 126, 33]), (255, [122, 4, 3])];
    for (i, want) in reference {
        let got = turbo(i as f64 / 255.0);
        assert!(got.iter().zip(want).all(|(&x, y): (&u8, i32)| (x as i32 - y).abs() <= 7), "{i}: {got:?} vs {want:?}");
    }
    assert_eq!(turbo(-3.0), turbo(0.0));
    assert_eq!(turbo(f64::NAN), turbo(0.0));
}

#[test]
fn viridis_endpoints_and_monotone_lightness() {
    assert_eq!(viridis(0.0), [68, 1, 84]);
    assert_eq!(viridis(1.0), [253, 231, 37]);
    let luma = |c: [u8; 3]| 0.3 * c[0] as f64 + 0.59 * c[1] as f64 + 0.11 * c[2] as f64;
    let l: Vec<f64> = (0..=20).map(|i| luma(viridis(i as f64 / 20.0))).collect();
    assert!(l.windows(2).all(|w| w[1] >= w[0] - 1e-9));
    let m = map_values(&[0.0, 5.0, 10.0, f64::NAN], 0.0, 10.0, viridis);
    assert_eq!(m[0], viridis(0.0));
    assert_eq!(m[2], viridis(1.0));
    assert_eq!(m[3], viridis(0.0));
    let bar = colorbar(11, 3, turbo);
    assert_eq!(bar.pixel(0, 2), Some(turbo(0.0)));
    assert_eq!(bar.pixel(5, 1), Some(turbo(0.5)));
    assert_eq!(bar.pixel(10, 0), Some(turbo(1.0)));
}

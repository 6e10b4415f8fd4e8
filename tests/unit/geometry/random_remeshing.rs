//! Unit tests of `src/geometry/random_remeshing.rs`.

use neuromorph::geometry::random_remeshing::*;

#[test]
fn grid_draw_spans_the_range_and_seeds_differ_per_index() {
    let o = RemeshOptions { count: 5, r_min: 200, r_max: None, draw: ResolutionDraw::Grid, ..Default::default() };
    assert_eq!(draw_resolutions(1000, &o).unwrap(), vec![200, 400, 600, 800, 1000]);
    let one = RemeshOptions { count: 1, ..o };
    assert_eq!(draw_resolutions(1000, &one).unwrap(), vec![1000]);
    let seeds: std::collections::BTreeSet<u64> = (0..100).map(|i| remeshing_seed(7, i)).collect();
    assert_eq!(seeds.len(), 100);
    assert_eq!(remeshing_seed(7, 3), remeshing_seed(7, 3));
    assert_ne!(remeshing_seed(7, 3), remeshing_seed(8, 3));
}

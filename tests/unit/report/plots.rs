//! Unit tests of `src/report/plots.rs`.

use neuromorph::report::plots::*;

#[test]
fn svg_has_lines_and_legend() {
    let spec = PlotSpec {
        title: "t".into(),
        x_label: "x".into(),
        y_label: "y".into(),
        x_range: (0.0, 1.0),
        y_range: (0.0, 1.0),
        size: (400, 300),
        markers: true,
    };
    let lines = vec![
        Line { label: "alpha".into(), points: vec![(0.0, 0.0), (1.0, 1.0)] },
        Line { label: "beta".into(), points: vec![(0.0, 1.0), (1.0, 0.0)] },
    ];
    let s = line_plot_svg(&spec, &lines).unwrap();
    assert!(s.starts_with("<svg"));
    assert!(s.contains("alpha") && s.contains("beta"));
    assert!(s.contains("<polyline"));
}

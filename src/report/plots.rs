//! Line plots as SVG text (plotters' SVG backend): cumulative geodesic-error curves of several
//! methods, and per-frame interpolation metrics of several sequences.

use plotters::prelude::*;

use super::colormap::{method_color, Rgb};
use super::error::ReportError;

/// One line of a plot.
#[derive(Debug, Clone, PartialEq)]
pub struct Line {
    /// Legend label.
    pub label: String,
    /// Points (x, y).
    pub points: Vec<(f64, f64)>,
}

/// Axes and size of a line plot.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotSpec {
    /// Title.
    pub title: String,
    /// x axis label.
    pub x_label: String,
    /// y axis label.
    pub y_label: String,
    /// x range.
    pub x_range: (f64, f64),
    /// y range.
    pub y_range: (f64, f64),
    /// Size in pixels.
    pub size: (u32, u32),
    /// Draw a marker at every point.
    pub markers: bool,
}

fn plot_err<E: std::fmt::Debug>(e: E) -> ReportError {
    ReportError::Plot(format!("{e:?}"))
}

fn color(c: Rgb) -> RGBColor {
    RGBColor(c.0, c.1, c.2)
}

/// A line plot with a legend, as `<svg>` text.
pub fn line_plot_svg(spec: &PlotSpec, lines: &[Line]) -> Result<String, ReportError> {
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, spec.size).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let (x0, x1) = spec.x_range;
        let (y0, y1) = spec.y_range;
        let (x1, y1) = (if x1 > x0 { x1 } else { x0 + 1.0 }, if y1 > y0 { y1 } else { y0 + 1.0 });
        let mut chart = ChartBuilder::on(&root)
            .caption(&spec.title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(48)
            .y_label_area_size(64)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc(spec.x_label.as_str())
            .y_desc(spec.y_label.as_str())
            .light_line_style(RGBColor(235, 235, 235))
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 15))
            .draw()
            .map_err(plot_err)?;
        for (i, l) in lines.iter().enumerate() {
            let c = color(method_color(i));
            let style = ShapeStyle { color: c.to_rgba(), filled: false, stroke_width: 2 };
            chart
                .draw_series(LineSeries::new(l.points.iter().copied(), style))
                .map_err(plot_err)?
                .label(l.label.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], style));
            if spec.markers {
                chart.draw_series(l.points.iter().map(|&p| Circle::new(p, 3, c.filled()))).map_err(plot_err)?;
            }
        }
        if !lines.is_empty() {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::LowerRight)
                .label_font(("sans-serif", 14))
                .border_style(RGBColor(160, 160, 160))
                .background_style(WHITE.mix(0.85))
                .draw()
                .map_err(plot_err)?;
        }
        root.present().map_err(plot_err)?;
    }
    Ok(s)
}

//! The self-contained HTML page: tables plus four inline SVG figures (no external file, no script).
//!
//! Section ids (stable, for tests and links): `summary`, `cumulative-curves`, `heat-map`,
//! `conformal-distortion`, `interpolation-strip`, `failures`, `inputs`, `config`, and with
//! keypoint ground truth `keypoint-pairs`.

use std::fmt::Write;

use crate::eval::run::{EvaluationResult, HeatMap};
use crate::eval::sequence::{MeshData, SequenceResult};
use crate::eval::summary::quantile_sorted;

use super::colormap::{viridis, viridis_stops, Rgb};
use super::error::ReportError;
use super::mesh_svg::{face_colors_from_vertices, mesh_svg, uniform_colors, view_box, view_positions, MeshView};
use super::plots::{line_plot_svg, Line, PlotSpec};

/// Methods drawn in the heat-map section (the first ones in config order).
pub const MAX_HEAT_MAP_METHODS: usize = 4;

/// Escapes text for HTML element content and attribute values.
pub fn escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            c => o.push(c),
        }
    }
    o
}

fn f2(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.2}")
    } else {
        "–".into()
    }
}

fn f4(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.4}")
    } else {
        "–".into()
    }
}

const STYLE: &str = "body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;margin:24px auto;max-width:1200px;color:#222}\
h1{font-size:1.6em}h2{font-size:1.25em;border-bottom:1px solid #ddd;padding-bottom:4px;margin-top:32px}\
table{border-collapse:collapse;margin:8px 0;font-size:0.9em}td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}\
th{background:#f3f3f3}td.l,th.l{text-align:left}.row{display:flex;flex-wrap:wrap;gap:10px;align-items:flex-end}\
figure{margin:0;text-align:center}figcaption{font-size:0.85em;color:#555}.note{color:#555;font-size:0.9em}\
pre{background:#f7f7f7;padding:8px;overflow:auto;font-size:0.8em}";

/// `page` (a whole report) with `sections` inserted before its end.
pub fn with_sections(mut page: String, sections: &[String]) -> String {
    let at = page.rfind("</body>").unwrap_or(page.len());
    page.insert_str(at, &sections.concat());
    page
}

/// `page` with `sections` inserted right after its title (`</h1>`).
pub fn with_lead_sections(mut page: String, sections: &[String]) -> String {
    if let Some(at) = page.find("</h1>") {
        page.insert_str(at + "</h1>".len(), &sections.concat());
    } else {
        page = with_sections(page, sections);
    }
    page
}

/// A page holding only `sections` (an augment-only report).
pub fn sections_page(title: &str, sections: &[String]) -> String {
    format!(
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>{0}</title><style>{STYLE}</style>\
         </head><body><h1>{0}</h1>{1}</body></html>",
        escape(title),
        sections.concat()
    )
}

/// The whole page.
pub fn report_html(r: &EvaluationResult) -> Result<String, ReportError> {
    let c = &r.config;
    let mut h = String::new();
    let n_pairs = c.pair_indices().len();
    let gt_kind = match &c.ground_truth {
        crate::eval::GroundTruthConfig::Template { .. } => "template points",
        crate::eval::GroundTruthConfig::SharedTopology => "shared topology (identity)",
        crate::eval::GroundTruthConfig::DenseMaps { .. } => "dense maps",
        crate::eval::GroundTruthConfig::Keypoints { .. } => "sparse keypoints",
    };
    let _ = write!(
        h,
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>NeuroMorph evaluation</title>\
         <style>{STYLE}</style></head><body><h1>NeuroMorph evaluation report</h1>\
         <p class=\"note\">{} shapes from <code>{}</code>, {} pairs ({}), ground truth: {}, geodesics: {} on the \
         full-resolution target, errors divided by √(target area){}. Config hash <code>{}</code>.</p>",
        c.shapes.names().len(),
        escape(&c.shapes_dir.display().to_string()),
        n_pairs,
        c.pairs_label(),
        gt_kind,
        c.geodesics.method,
        c.max_points.map_or(String::new(), |m| format!("; at most {m} points per pair (strided subset)")),
        escape(&r.config_hash[..16.min(r.config_hash.len())]),
    );

    // Summary table.
    h.push_str("<h2 id=\"summary\">Geodesic error per method</h2><table><tr><th class=\"l\">method</th><th>pairs</th><th>failed</th><th>mean ×100</th><th>median of pair means</th><th>pooled median</th>");
    for t in &c.curve.report_thresholds {
        let _ = write!(h, "<th>≤ {t}</th>");
    }
    h.push_str("<th>AUC</th></tr>");
    for m in &r.methods {
        let s = &m.summary;
        let pooled_median = s.pooled_quantiles.iter().find(|q| q.0 == 0.5).map_or(f64::NAN, |q| q.1);
        let _ = write!(
            h,
            "<tr><td class=\"l\">{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td>",
            escape(&m.label),
            s.n_pairs,
            s.n_failed,
            f2(100.0 * s.mean_error),
            f4(s.median_pair_mean),
            f4(pooled_median)
        );
        for u in &s.under {
            let _ = write!(h, "<td>{:.1}%</td>", 100.0 * u.fraction);
        }
        let _ = write!(h, "<td>{}</td></tr>", f4(s.auc));
    }
    h.push_str("</table>");

    // 1. Cumulative curves.
    h.push_str("<h2 id=\"cumulative-curves\">Cumulative geodesic error</h2>");
    // A method without any scored pair has no curve (its summary is all NaN).
    let lines: Vec<Line> = r
        .methods
        .iter()
        .filter(|m| m.summary.n_pairs > 0)
        .map(|m| Line {
            label: format!("{} (mean {:.2})", m.label, 100.0 * m.summary.mean_error),
            points: r.thresholds.iter().zip(&m.summary.curve).map(|(&t, &f)| (t, 100.0 * f)).collect(),
        })
        .collect();
    let spec = PlotSpec {
        title: "Fraction of points within a geodesic error".into(),
        x_label: "geodesic error (÷ √area)".into(),
        y_label: "% of points".into(),
        x_range: (0.0, c.curve.max_threshold),
        y_range: (0.0, 101.0),
        size: (760, 440),
        markers: false,
    };
    let _ = write!(
        h,
        "<figure>{}<figcaption>Mean over pairs of each pair's cumulative curve.</figcaption></figure>",
        line_plot_svg(&spec, &lines)?
    );

    if matches!(c.ground_truth, crate::eval::GroundTruthConfig::Keypoints { .. }) {
        h.push_str(&keypoint_pairs_section(r));
    }

    // 2. Heat map.
    h.push_str("<h2 id=\"heat-map\">Per-vertex mean geodesic error</h2>");
    match &r.heat_map {
        Some(hm) => h.push_str(&heat_map_section(hm, c.curve.max_threshold)),
        None => h.push_str("<p class=\"note\">No method produced per-point errors.</p>"),
    }

    // 3. Conformal distortion per frame.
    h.push_str("<h2 id=\"conformal-distortion\">Conformal distortion per frame</h2>");
    if r.sequences.is_empty() {
        h.push_str("<p class=\"note\">No interpolation sequence was evaluated.</p>");
    } else {
        h.push_str(&distortion_section(&r.sequences)?);
    }

    // 4. Frame strip.
    h.push_str("<h2 id=\"interpolation-strip\">Interpolation frames</h2>");
    if r.sequences.is_empty() {
        h.push_str("<p class=\"note\">No interpolation sequence was evaluated.</p>");
    }
    for s in &r.sequences {
        h.push_str(&strip_section(s));
    }

    if !r.failures.is_empty() {
        let _ = write!(h, "<h2 id=\"failures\">Failures ({})</h2><table><tr><th class=\"l\">method</th><th class=\"l\">pair</th><th class=\"l\">error</th></tr>", r.failures.len());
        for f in r.failures.iter().take(200) {
            let _ = write!(
                h,
                "<tr><td class=\"l\">{}</td><td class=\"l\">{} → {}</td><td class=\"l\">{}</td></tr>",
                escape(&f.method),
                escape(&f.source),
                escape(&f.target),
                escape(&f.error)
            );
        }
        h.push_str("</table>");
    }
    let _ = write!(h, "<h2 id=\"inputs\">Inputs</h2><details><summary>{} files (blake3)</summary><table><tr><th class=\"l\">file</th><th>bytes</th><th class=\"l\">blake3</th></tr>", r.inputs.len());
    for i in &r.inputs {
        let _ = write!(
            h,
            "<tr><td class=\"l\">{}</td><td>{}</td><td class=\"l\"><code>{}</code></td></tr>",
            escape(&i.path),
            i.bytes,
            &i.blake3
        );
    }
    h.push_str("</table></details>");
    let cfg = serde_json::to_string_pretty(&r.config).map_err(|e| ReportError::Result(e.to_string()))?;
    let _ = write!(
        h,
        "<h2 id=\"config\">Configuration</h2><details><summary>JSON</summary><pre>{}</pre></details></body></html>",
        escape(&cfg)
    );
    Ok(h)
}

/// The threshold of the keypoint benchmark's measure (SHREC'20: "fraction within 0.25").
pub const KEYPOINT_THRESHOLD: f64 = 0.25;

/// Keypoint evaluations: per pair, the shared keypoints and each method's fraction within
/// [`KEYPOINT_THRESHOLD`] (or the largest reported threshold when 0.25 is not reported).
fn keypoint_pairs_section(r: &EvaluationResult) -> String {
    let reported = &r.config.curve.report_thresholds;
    let Some(at) = reported
        .iter()
        .position(|&t| (t - KEYPOINT_THRESHOLD).abs() < 1e-12)
        .or_else(|| (0..reported.len()).max_by(|&a, &b| reported[a].total_cmp(&reported[b])))
    else {
        return String::new();
    };
    let names = r.config.shapes.names();
    let mut h = format!(
        "<h2 id=\"keypoint-pairs\">Keypoints within {} per pair</h2><p class=\"note\">Fraction of the keypoints \
         both shapes have whose error is at most {0} (÷ √area); – where the method failed on the pair. Also in \
         <code>pairs.csv</code> (<code>under_{0}</code>).</p><table><tr><th class=\"l\">pair</th><th>keypoints</th>",
        reported[at]
    );
    for m in &r.methods {
        let _ = write!(h, "<th>{}</th>", escape(&m.label));
    }
    h.push_str("</tr>");
    for (s, t) in r.config.pair_indices() {
        let (src, tgt) = (&names[s], &names[t]);
        let found: Vec<Option<&crate::eval::summary::PairStats>> = r
            .methods
            .iter()
            .map(|m| m.pairs.iter().find(|p| &p.source == src && &p.target == tgt).map(|p| &p.stats))
            .collect();
        let n = found.iter().flatten().map(|st| st.n_points).next();
        let _ = write!(
            h,
            "<tr><td class=\"l\">{} → {}</td><td>{}</td>",
            escape(src),
            escape(tgt),
            n.map_or("–".into(), |n| n.to_string())
        );
        for st in &found {
            match st.and_then(|st| st.under.get(at)) {
                Some(u) => {
                    let _ = write!(h, "<td>{:.1}%</td>", 100.0 * u.fraction);
                }
                None => h.push_str("<td>–</td>"),
            }
        }
        h.push_str("</tr>");
    }
    h.push_str("</table>");
    h
}

fn colorbar_svg(lo: f64, hi: f64) -> String {
    let mut s = String::from(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="90" height="300" class="colorbar"><defs><linearGradient id="viridis-bar" x1="0" y1="1" x2="0" y2="0">"#,
    );
    for (o, c) in viridis_stops() {
        let _ = write!(s, r#"<stop offset="{o:.3}" stop-color="{}"/>"#, c.hex());
    }
    let _ = write!(
        s,
        r##"</linearGradient></defs><rect x="8" y="20" width="22" height="260" fill="url(#viridis-bar)" stroke="#666"/>\
<text x="36" y="28" font-size="12" font-family="sans-serif">{}</text><text x="36" y="154" font-size="12" font-family="sans-serif">{}</text>\
<text x="36" y="284" font-size="12" font-family="sans-serif">{}</text><text x="4" y="12" font-size="11" font-family="sans-serif">error</text>\
<rect x="8" y="288" width="10" height="10" fill="#b4b4b4"/><text x="22" y="297" font-size="10" font-family="sans-serif">no point</text></svg>"##,
        f4(hi),
        f4(0.5 * (lo + hi)),
        f4(lo)
    );
    s.replace("\\\n", "")
}

fn heat_map_section(hm: &HeatMap, fallback_hi: f64) -> String {
    let mut known: Vec<f64> =
        hm.per_vertex.iter().take(MAX_HEAT_MAP_METHODS).flat_map(|(_, v)| v.iter().flatten().copied()).collect();
    known.sort_by(f64::total_cmp);
    // One scale for all methods; the 95th percentile keeps a few outliers from washing it out.
    let hi = quantile_sorted(&known, 0.95);
    let hi = if hi.is_finite() && hi > 0.0 { hi } else { fallback_hi };
    let mut s = format!(
        "<p class=\"note\">Shape <b>{}</b>: each vertex shows the mean error of the ground-truth points on it \
         over all pairs the shape is part of (as source: at the point's source vertex; as target: at its true vertex); a vertex without a point shows its nearest (3-D) vertex's \
         value (front and back; colour scale 0 – {} shared by all methods, \
         values above are drawn at the top colour).</p><div class=\"row\">",
        escape(&hm.shape),
        f4(hi)
    );
    for (label, values) in hm.per_vertex.iter().take(MAX_HEAT_MAP_METHODS) {
        let filled = fill_from_nearest(&hm.mesh, values);
        let cols = face_colors_from_vertices(&hm.mesh, &filled, 0.0, hi, viridis, Rgb(180, 180, 180));
        let mut views = String::new();
        for yaw in [0.0, 180.0] {
            views.push_str(&mesh_svg(
                &hm.mesh,
                &cols,
                &MeshView { width: 170, height: 300, yaw_deg: yaw, ..Default::default() },
            ));
        }
        let _ = write!(s, "<figure><div>{views}</div><figcaption>{}</figcaption></figure>", escape(label));
    }
    s.push_str(&colorbar_svg(0.0, hi));
    s.push_str("</div>");
    s
}

/// For display: every vertex without a value takes the value of the nearest vertex (3-D) that has one.
pub fn fill_from_nearest(mesh: &MeshData, values: &[Option<f64>]) -> Vec<Option<f64>> {
    use kiddo::{ImmutableKdTree, SquaredEuclidean};
    let known: Vec<usize> = (0..mesh.vertices.len()).filter(|&i| values.get(i).copied().flatten().is_some()).collect();
    if known.is_empty() {
        return values.to_vec();
    }
    let pts: Vec<[f64; 3]> = known.iter().map(|&i| mesh.vertices[i]).collect();
    let tree: ImmutableKdTree<f64, 3> = ImmutableKdTree::new_from_slice(&pts);
    (0..mesh.vertices.len())
        .map(|i| match values.get(i).copied().flatten() {
            Some(v) => Some(v),
            None => values[known[tree.nearest_one::<SquaredEuclidean>(&mesh.vertices[i]).item as usize]],
        })
        .collect()
}

fn distortion_section(seqs: &[SequenceResult]) -> Result<String, ReportError> {
    let n_max = seqs.iter().map(|s| s.conformal_distortion.len()).max().unwrap_or(1);
    let y_max =
        seqs.iter().flat_map(|s| s.conformal_distortion.iter().copied()).filter(|v| v.is_finite()).fold(0.0, f64::max);
    let lines: Vec<Line> = seqs
        .iter()
        .map(|s| {
            let n = s.conformal_distortion.len();
            Line {
                label: format!("{} (mean {:.3})", s.name, s.mean_conformal_distortion),
                points: s.conformal_distortion.iter().enumerate().map(|(k, &d)| (frame_time(k, n), d)).collect(),
            }
        })
        .collect();
    let spec = PlotSpec {
        title: "Official conformal distortion (mean over all triangles)".into(),
        x_label: "frame time t".into(),
        y_label: "conformal distortion".into(),
        x_range: (0.0, 1.0),
        y_range: (0.0, (1.15 * y_max).max(1e-3)),
        size: (760, 380),
        markers: n_max <= 40,
    };
    let mut s = format!(
        "<figure>{}<figcaption>Frame k of n at t = (k+1)/n.</figcaption></figure>",
        line_plot_svg(&spec, &lines)?
    );
    s.push_str("<table><tr><th class=\"l\">sequence</th><th>frames</th><th>mean conformal distortion</th><th>mean MIPS</th><th>last-frame volume change</th><th>last-frame Chamfer to target</th></tr>");
    for q in seqs {
        let mips = q.mips.iter().sum::<f64>() / q.mips.len().max(1) as f64;
        let _ = write!(
            s,
            "<tr><td class=\"l\">{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            escape(&q.name),
            q.conformal_distortion.len(),
            f4(q.mean_conformal_distortion),
            f4(mips),
            q.volume_change.last().copied().flatten().map_or("–".into(), f4),
            q.chamfer_to_target.last().map_or("–".into(), |&c| f4(c))
        );
    }
    s.push_str("</table>");
    Ok(s)
}

/// Time of frame k of n frames that end at the target (t = (k+1)/n, NeuroMorph's saved frames).
fn frame_time(k: usize, n: usize) -> f64 {
    (k + 1) as f64 / n.max(1) as f64
}

fn strip_section(s: &SequenceResult) -> String {
    let n = s.conformal_distortion.len();
    let mut all: Vec<&MeshData> = s.strip.iter().map(|(_, m)| m).collect();
    all.extend(s.target.iter());
    // One view box for the whole strip, so motion and size changes stay visible.
    let boxes: Vec<_> = all.iter().filter_map(|m| view_box(&view_positions(m, 0.0))).collect();
    let frame = boxes
        .iter()
        .copied()
        .reduce(|a, b| ([a.0[0].min(b.0[0]), a.0[1].min(b.0[1])], [a.1[0].max(b.1[0]), a.1[1].max(b.1[1])]));
    let view = MeshView { width: 150, height: 240, frame, ..Default::default() };
    let mut h = format!(
        "<p class=\"note\">{}: {} of {} frames, then the target.</p><div class=\"row\">",
        escape(&s.name),
        s.strip.len(),
        n
    );
    for (k, m) in &s.strip {
        let svg = mesh_svg(m, &uniform_colors(m, Rgb(150, 180, 225)), &view);
        let _ = write!(
            h,
            "<figure>{svg}<figcaption>t = {:.2}, CD {}</figcaption></figure>",
            frame_time(*k, n),
            f4(s.conformal_distortion.get(*k).copied().unwrap_or(f64::NAN))
        );
    }
    if let Some(t) = &s.target {
        let _ = write!(
            h,
            "<figure>{}<figcaption>target</figcaption></figure>",
            mesh_svg(t, &uniform_colors(t, Rgb(225, 190, 150)), &view)
        );
    }
    h.push_str("</div>");
    h
}

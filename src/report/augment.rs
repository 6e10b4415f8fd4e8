//! The report's augment section: per augment stage, the pose metrics by interpolation and time
//! (means and quantiles), their distributions as cumulative curves (model next to linear), the
//! failed items, and a strip of poses of the first pairs.

use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::Path;

use crate::augment::{read_poses_csv, PoseRecord};
use crate::eval::sequence::MeshData;

use super::colormap::Rgb;
use super::error::ReportError;
use super::html::escape;
use super::mesh_svg::{mesh_svg, uniform_colors, MeshView};
use super::plots::{line_plot_svg, Line, PlotSpec};

/// Pairs shown in the pose strip.
pub const STRIP_PAIRS: usize = 3;

/// One augment stage's outputs, as the report reads them.
#[derive(Debug, Clone)]
pub struct AugmentOutputs {
    /// Label (the folder as given).
    pub label: String,
    /// `poses.csv`.
    pub poses: Vec<PoseRecord>,
    /// `failures.csv`: (item, error).
    pub failures: Vec<(String, String)>,
    /// Meshes of the strip: (pair label, [(t, mesh)]).
    pub strip: Vec<(String, Vec<(f64, MeshData)>)>,
}

/// Reads `poses.csv`, `failures.csv` and the strip's pose files of the stage folder `dir`.
pub fn read_augment(dir: &Path, label: &str) -> Result<AugmentOutputs, ReportError> {
    let poses = read_poses_csv(&dir.join(crate::augment::table::POSES_CSV))
        .map_err(|e| ReportError::Result(format!("{}: {e}", dir.join("poses.csv").display())))?;
    let mut failures = Vec::new();
    let fpath = dir.join(crate::augment::table::FAILURES_CSV);
    if fpath.is_file() {
        let mut r = csv::Reader::from_path(&fpath).map_err(|e| ReportError::io(&fpath, e))?;
        for rec in r.records() {
            let rec = rec.map_err(|e| ReportError::io(&fpath, e))?;
            failures.push((rec.get(0).unwrap_or("").to_string(), rec.get(1).unwrap_or("").to_string()));
        }
    }
    let mut strip: Vec<(String, Vec<(f64, MeshData)>)> = Vec::new();
    for p in poses.iter().filter(|p| !p.file.is_empty()) {
        let label = format!("{} → {}", p.source, p.target);
        if strip.last().is_none_or(|(l, _)| *l != label) {
            if strip.len() == STRIP_PAIRS {
                break;
            }
            strip.push((label, Vec::new()));
        }
        let mesh = crate::mesh::io::read_mesh(&dir.join(&p.file)).map_err(|e| ReportError::Result(e.to_string()))?;
        if let Some(last) = strip.last_mut() {
            last.1.push((p.t, MeshData::of(&display_mesh(mesh))));
        }
    }
    Ok(AugmentOutputs { label: label.into(), poses, failures, strip })
}

/// Vertices of a pose as drawn in the strip: finer poses are decimated to this many, which keeps
/// an inline-SVG strip of full-resolution registrations at a few hundred kB instead of megabytes.
pub const STRIP_VERTICES: usize = 1500;

fn display_mesh(mesh: crate::mesh::Mesh) -> crate::mesh::Mesh {
    if mesh.n_vertices() <= STRIP_VERTICES {
        return mesh;
    }
    let opts = crate::geometry::DecimateOptions { target_vertices: STRIP_VERTICES, ..Default::default() };
    crate::geometry::decimate(&mesh, &opts).map(|d| d.mesh).unwrap_or(mesh)
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    crate::eval::summary::quantile_sorted(sorted, q)
}

fn f4(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.4}")
    } else {
        "–".into()
    }
}

/// The section's HTML.
pub fn augment_section(a: &AugmentOutputs) -> Result<String, ReportError> {
    let mut h = String::new();
    let pairs: std::collections::BTreeSet<(&str, &str)> =
        a.poses.iter().map(|p| (p.source.as_str(), p.target.as_str())).collect();
    let corr = a.poses.first().map_or("–", |p| p.correspondence.as_str());
    let _ = write!(
        h,
        "<h2 id=\"augment-{0}\">Augment: <code>{0}</code></h2><p class=\"note\">{1} pairs, {2} pose rows, \
         correspondences <b>{3}</b>, {4} failed items. Metrics of each full-resolution pose against its \
         source in normalised coordinates (area 0.44): the official conformal distortion (0 for an isometry), \
         MIPS (2 for a conformal map), volume ratio, and at t = 1 the symmetric Chamfer distance to the target and the official one-sided one \
         (X(1) → Y: a pose that does not move scores low distortion and a high Chamfer, so read them together); \
         <i>sub-mesh</i> is the conformal distortion of the frame at the network's resolution, before lifting \
         (where the official evaluation measures it). <i>linear</i> is (1 − t)·X + t·ΠY on the same ΠY: the baseline.</p>",
        escape(&a.label),
        pairs.len(),
        a.poses.len(),
        escape(corr),
        a.failures.len()
    );
    // (interpolation, t) → rows.
    let mut groups: BTreeMap<(String, i64), Vec<&PoseRecord>> = BTreeMap::new();
    for p in &a.poses {
        groups.entry((p.interpolation.clone(), (p.t * 1e4).round() as i64)).or_default().push(p);
    }
    h.push_str(
        "<table><tr><th class=\"l\">interpolation</th><th>t</th><th>poses</th><th>conformal mean</th>\
         <th>p10</th><th>median</th><th>p90</th><th>sub-mesh mean</th><th>MIPS mean</th><th>volume ratio mean</th>\
         <th>Chamfer to target</th><th>Chamfer X(1)→Y</th></tr>",
    );
    let sorted = |rows: &[&PoseRecord], f: fn(&PoseRecord) -> Option<f64>| {
        let mut v: Vec<f64> = rows.iter().filter_map(|r| f(r)).filter(|x| x.is_finite()).collect();
        v.sort_by(f64::total_cmp);
        v
    };
    let mean = |v: &[f64]| if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 };
    for ((interp, t), rows) in &groups {
        let cd = sorted(rows, |r| r.conformal_distortion);
        let _ = write!(
            h,
            "<tr><td class=\"l\">{}</td><td>{:.4}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td>\
             <td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            escape(interp),
            *t as f64 / 1e4,
            rows.len(),
            f4(mean(&cd)),
            f4(quantile(&cd, 0.1)),
            f4(quantile(&cd, 0.5)),
            f4(quantile(&cd, 0.9)),
            f4(mean(&sorted(rows, |r| r.conformal_distortion_sub))),
            f4(mean(&sorted(rows, |r| r.mips))),
            f4(mean(&sorted(rows, |r| r.volume_ratio))),
            f4(mean(&sorted(rows, |r| r.chamfer_to_target))),
            f4(mean(&sorted(rows, |r| r.chamfer_x1_to_y))),
        );
    }
    h.push_str("</table>");

    // Mean conformal distortion against t, one line per interpolation; then the distributions.
    let mut by_interp: BTreeMap<&str, Vec<(f64, f64)>> = BTreeMap::new();
    for ((interp, t), rows) in &groups {
        let m = mean(&sorted(rows, |r| r.conformal_distortion));
        if m.is_finite() {
            by_interp.entry(interp.as_str()).or_default().push((*t as f64 / 1e4, m));
        }
    }
    let y_max = by_interp.values().flatten().map(|p| p.1).fold(0.0, f64::max).max(1e-3) * 1.1;
    let lines: Vec<Line> =
        by_interp.iter().map(|(k, pts)| Line { label: k.to_string(), points: pts.clone() }).collect();
    h.push_str("<div class=\"row\">");
    if !lines.is_empty() {
        h.push_str(&line_plot_svg(
            &PlotSpec {
                title: "mean conformal distortion".into(),
                x_label: "t".into(),
                y_label: "distortion".into(),
                x_range: (0.0, 1.0),
                y_range: (0.0, y_max),
                size: (420, 300),
                markers: true,
            },
            &lines,
        )?);
    }
    for (title, f, lo_is_zero) in [
        ("conformal distortion", (|r: &PoseRecord| r.conformal_distortion) as fn(&PoseRecord) -> Option<f64>, true),
        ("volume ratio", |r: &PoseRecord| r.volume_ratio, false),
    ] {
        let mut lines = Vec::new();
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for ((interp, t), rows) in &groups {
            let v = sorted(rows, f);
            if v.is_empty() || *t == 0 {
                continue;
            }
            lo = lo.min(v[0]);
            hi = hi.max(quantile(&v, 0.98));
            let n = v.len() as f64;
            let points = v.iter().enumerate().map(|(i, &x)| (x, (i + 1) as f64 / n)).collect();
            lines.push(Line { label: format!("{interp} t={:.2}", *t as f64 / 1e4), points });
        }
        if lines.is_empty() || hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) {
            continue;
        }
        let lo = if lo_is_zero { 0.0 } else { lo };
        h.push_str(&line_plot_svg(
            &PlotSpec {
                title: format!("distribution of {title}"),
                x_label: title.into(),
                y_label: "fraction of poses ≤ x".into(),
                x_range: (lo, hi),
                y_range: (0.0, 1.0),
                size: (420, 300),
                markers: false,
            },
            &lines,
        )?);
    }
    h.push_str("</div>");

    if !a.strip.is_empty() {
        h.push_str("<h3>Poses of the first pairs (written interpolation)</h3>");
        for (label, frames) in &a.strip {
            let _ = write!(h, "<div class=\"row\"><figure><figcaption>{}</figcaption></figure>", escape(label));
            for (t, m) in frames {
                let svg = mesh_svg(
                    m,
                    &uniform_colors(m, Rgb(150, 170, 200)),
                    &MeshView { width: 140, height: 220, ..Default::default() },
                );
                let _ = write!(h, "<figure>{svg}<figcaption>t = {t:.2}</figcaption></figure>");
            }
            h.push_str("</div>");
        }
    }
    if !a.failures.is_empty() {
        h.push_str("<h3>Failed items</h3><table><tr><th class=\"l\">item</th><th class=\"l\">error</th></tr>");
        for (item, err) in a.failures.iter().take(50) {
            let _ = write!(h, "<tr><td class=\"l\">{}</td><td class=\"l\">{}</td></tr>", escape(item), escape(err));
        }
        h.push_str("</table>");
    }
    Ok(h)
}

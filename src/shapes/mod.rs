//! Generated articulated figures (the embedded default data set): a humanoid and a quadruped built
//! from limbs on a skeleton, posed by linear-blend skinning, all poses of one kind sharing one
//! triangulation (so ground-truth correspondence is the identity). Fully determined by the seed.
//!
//! Construction: the rest-pose solid is a smooth union of rounded cones and ellipsoids on the
//! bones ([`implicit`]); it is polygonised by marching tetrahedra on a fine grid ([`tetra`],
//! watertight by construction), decimated to the target vertex count by shortest-edge collapses,
//! improved by Delaunay flips and tangential relaxation projected back onto the surface (the
//! edge-collapse engine and edit mesh of `geometry`), and checked to be closed, connected and of
//! genus 0. Skinning weights come from the parts' signed distances ([`skeleton`]); poses draw
//! joint angles uniformly from the ranges of [`figures`] with a ChaCha8 generator. Pose 0 is the
//! rest pose.

pub mod figures;
pub mod implicit;
pub mod skeleton;
#[doc(hidden)]
pub mod tetra;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::geometry::edge_collapse::ShortestEdge;
use crate::geometry::edit_mesh::{keep_largest_component, EditMesh};
use crate::geometry::measures::{surface_area, triangle_min_angle};
use crate::math::{Mat3, Vec3};
use crate::mesh::{Mesh, Topology};

pub use figures::Figure;

/// Which figure to generate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum FigureKind {
    /// Two legs, two arms, torso, head.
    Humanoid,
    /// Four legs, body, neck, head, tail.
    Quadruped,
}

impl FigureKind {
    /// Lower-case name used in file stems.
    pub fn name(self) -> &'static str {
        match self {
            FigureKind::Humanoid => "humanoid",
            FigureKind::Quadruped => "quadruped",
        }
    }

    /// The figure's skeleton, rest solid and angle ranges.
    pub fn figure(self) -> Figure {
        match self {
            FigureKind::Humanoid => figures::humanoid(),
            FigureKind::Quadruped => figures::quadruped(),
        }
    }
}

/// Default number of vertices of a generated mesh.
pub const DEFAULT_TARGET_VERTICES: usize = 2000;
/// Accepted range of `target_vertices` (checked to give well-shaped meshes for both figures).
pub const TARGET_VERTICES_RANGE: std::ops::RangeInclusive<usize> = 500..=10_000;
/// Largest accepted `count`.
pub const MAX_COUNT: usize = 100_000;

/// Parameters of a generated collection.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GenerateConfig {
    /// Figure kind.
    pub kind: FigureKind,
    /// Number of posed shapes (pose 0 is the rest pose).
    pub count: usize,
    /// Seed of every random choice (the joint angles of poses 1..count).
    pub seed: u64,
}

impl GenerateConfig {
    /// A config.
    pub fn new(kind: FigureKind, count: usize, seed: u64) -> Self {
        Self { kind, count, seed }
    }
}

/// Mesh resolution of the generator (kept apart from [`GenerateConfig`] so configs written as
/// struct literals stay valid).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GenerateOptions {
    /// Vertex count of every mesh, in [`TARGET_VERTICES_RANGE`]: the decimation target, met
    /// exactly for both figures at the default; a few vertices fewer where thin faces had to be
    /// collapsed after decimation.
    #[serde(default = "default_target_vertices")]
    pub target_vertices: usize,
}

fn default_target_vertices() -> usize {
    DEFAULT_TARGET_VERTICES
}

impl Default for GenerateOptions {
    fn default() -> Self {
        Self { target_vertices: DEFAULT_TARGET_VERTICES }
    }
}

/// One generated shape: a stable name (`humanoid_000`) and its mesh.
#[derive(Debug, Clone)]
pub struct GeneratedShape {
    /// File stem.
    pub name: String,
    /// The posed mesh.
    pub mesh: Mesh,
}

/// Errors of the generator.
#[derive(Debug, thiserror::Error)]
pub enum ShapeError {
    /// Invalid parameters.
    #[error("invalid generator parameters: {0}")]
    InvalidConfig(String),
    /// The polygonised rest surface failed a topology check (a bug in a figure definition).
    #[error("generated {kind} rest mesh is not a closed genus-0 surface: {detail}")]
    BadTopology {
        /// Figure name.
        kind: &'static str,
        /// What failed.
        detail: String,
    },
    /// Internal mesh construction failed.
    #[error(transparent)]
    Mesh(#[from] crate::mesh::MeshError),
}

/// The rest-pose mesh of a figure with `target_vertices` vertices (closed, genus 0, outward faces).
pub fn rest_mesh(kind: FigureKind, target_vertices: usize) -> Result<Mesh, ShapeError> {
    check_target(target_vertices)?;
    build_rest_mesh(kind.name(), &kind.figure(), target_vertices)
}

fn check_target(target_vertices: usize) -> Result<(), ShapeError> {
    if TARGET_VERTICES_RANGE.contains(&target_vertices) {
        Ok(())
    } else {
        Err(ShapeError::InvalidConfig(format!(
            "target_vertices must be in {}..={}, got {target_vertices}",
            TARGET_VERTICES_RANGE.start(),
            TARGET_VERTICES_RANGE.end()
        )))
    }
}

/// Smallest interior angle a rest mesh should have, degrees.
const GOOD_MIN_ANGLE_DEG: f64 = 8.0;
/// Grid steps tried (as factors of the first) before settling for the best mesh seen.
const STEP_FACTORS: [f64; 6] = [1.0, 0.96, 1.04, 0.92, 1.08, 0.88];

fn build_rest_mesh(name: &'static str, fig: &Figure, target: usize) -> Result<Mesh, ShapeError> {
    let body = &fig.body;
    let (lo, hi) = body.bounds();
    let pad = Vec3::repeat(0.05);
    let (lo, hi) = (lo - pad, hi + pad);
    // A coarse pass measures the vertex density, then the fine grid gives ~4× the target so thin
    // limbs are resolved before decimation (the step cap keeps the thinnest parts, radius ≥ 2 cm, whole).
    let coarse_step = (hi - lo).max() / 60.0;
    let coarse = tetra::polygonize(|p| body.value(p), lo, hi, coarse_step);
    let ratio = coarse.vertices.len().max(1) as f64 / (4.0 * target as f64);
    let step = (coarse_step * ratio.sqrt()).min(0.02);
    // Remeshing occasionally leaves a thin face in a crease of the smooth union, depending on how
    // the grid happens to cut it; a slightly different grid step almost always avoids it. The
    // sequence of steps is fixed, so the result stays a pure function of the inputs.
    let mut best: Option<(f64, Mesh)> = None;
    let mut last_err = None;
    for factor in STEP_FACTORS {
        match remesh_at_step(name, body, lo, hi, step * factor, target) {
            Ok(mesh) => {
                let angle = smallest_angle_deg(&mesh);
                if angle >= GOOD_MIN_ANGLE_DEG {
                    return Ok(mesh);
                }
                if best.as_ref().is_none_or(|(a, _)| angle > *a) {
                    best = Some((angle, mesh));
                }
            }
            Err(e) => last_err = Some(e),
        }
    }
    match (best, last_err) {
        (Some((angle, mesh)), _) => {
            tracing::warn!("{name} rest mesh: smallest angle {angle:.2}° after all grid steps");
            Ok(mesh)
        }
        (None, Some(e)) => Err(e),
        (None, None) => Err(ShapeError::BadTopology { kind: name, detail: "no grid step tried".into() }),
    }
}

fn smallest_angle_deg(mesh: &Mesh) -> f64 {
    (0..mesh.n_faces())
        .map(|f| {
            let [a, b, c] = mesh.triangle(f);
            triangle_min_angle(&a, &b, &c)
        })
        .fold(f64::INFINITY, f64::min)
        .to_degrees()
}

fn remesh_at_step(
    name: &'static str,
    body: &implicit::Body,
    lo: Vec3,
    hi: Vec3,
    step: f64,
    target: usize,
) -> Result<Mesh, ShapeError> {
    let fine = tetra::polygonize(|p| body.value(p), lo, hi, step);
    let (pos, faces) = keep_largest_component(fine.vertices, fine.faces);
    let area = surface_area(&pos, &faces);
    // Edge length of an equilateral triangulation of that area with 2·target faces.
    let edge = (4.0 * area / (3f64.sqrt() * 2.0 * target as f64)).sqrt();
    let grad_step = step * 1e-2;
    let project = |p: &Vec3| body.project(p, grad_step);
    let mut rule = ShortestEdge { project, max_edge: 2.0 * edge };
    let mut em = EditMesh::new(pos, faces);
    rule.decimate(&mut em, target);
    for _ in 0..8 {
        for _ in 0..4 {
            if em.flip_pass() == 0 {
                break;
            }
        }
        em.relax(0.5, project);
    }
    // Thin faces that decimation did not reach (it stops at the target): collapse, flip, relax.
    for _ in 0..4 {
        let collapsed = rule.collapse_thin(&mut em, GOOD_MIN_ANGLE_DEG);
        while em.flip_pass() > 0 {}
        if collapsed == 0 {
            break;
        }
        em.relax(0.5, project);
    }
    let (pos, faces) = em.into_arrays();
    let mesh = Mesh::new(pos, faces)?;
    check_closed_genus0(name, &mesh)?;
    Ok(mesh)
}

fn check_closed_genus0(name: &'static str, mesh: &Mesh) -> Result<(), ShapeError> {
    let topo = Topology::of(mesh);
    let detail = if !topo.is_closed() {
        Some(format!("{} boundary and {} non-manifold edges", topo.n_boundary_edges(), topo.n_non_manifold_edges()))
    } else if topo.n_components != 1 {
        Some(format!("{} components", topo.n_components))
    } else if topo.genus(mesh.n_faces()) != Some(0) {
        Some(format!("genus {:?}", topo.genus(mesh.n_faces())))
    } else if !topo.index_degenerate_faces.is_empty() {
        Some(format!("{} faces with a repeated vertex", topo.index_degenerate_faces.len()))
    } else {
        None
    };
    match detail {
        Some(detail) => Err(ShapeError::BadTopology { kind: name, detail }),
        None => Ok(()),
    }
}

/// Draws one pose: a local rotation per joint, angles uniform in the figure's ranges.
fn sample_pose(fig: &Figure, rng: &mut ChaCha8Rng) -> Vec<Mat3> {
    fig.ranges
        .iter()
        .map(|r| {
            let a: [f64; 3] = std::array::from_fn(|k| {
                let [lo, hi] = r[k];
                if hi > lo {
                    rng.gen_range(lo..=hi).to_radians()
                } else {
                    lo.to_radians()
                }
            });
            skeleton::euler_xyz(a[0], a[1], a[2])
        })
        .collect()
}

/// Skinning temperature: the width of the blend zone at a joint, metres.
const SKIN_SIGMA: f64 = 0.02;

/// Generates `cfg.count` posed shapes of `cfg.kind` (shape 0 in the rest pose) with
/// [`DEFAULT_TARGET_VERTICES`] vertices each.
pub fn generate(cfg: &GenerateConfig) -> Result<Vec<GeneratedShape>, ShapeError> {
    generate_with(cfg, &GenerateOptions::default())
}

/// Generates `cfg.count` posed shapes of `cfg.kind` (shape 0 in the rest pose) at the resolution
/// of `opts`.
pub fn generate_with(cfg: &GenerateConfig, opts: &GenerateOptions) -> Result<Vec<GeneratedShape>, ShapeError> {
    if cfg.count == 0 || cfg.count > MAX_COUNT {
        return Err(ShapeError::InvalidConfig(format!("count must be in 1..={MAX_COUNT}, got {}", cfg.count)));
    }
    check_target(opts.target_vertices)?;
    let name = cfg.kind.name();
    let fig = cfg.kind.figure();
    let rest = build_rest_mesh(name, &fig, opts.target_vertices)?;
    let weights = skeleton::skinning_weights(&fig.skeleton, &fig.body, rest.vertices(), SKIN_SIGMA);
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let mut out = Vec::with_capacity(cfg.count);
    for i in 0..cfg.count {
        let mesh = if i == 0 {
            rest.clone()
        } else {
            let rot = sample_pose(&fig, &mut rng);
            let transforms = fig.skeleton.world_transforms(&rot);
            rest.with_vertices(skeleton::skin(rest.vertices(), &weights, &transforms))?
        };
        out.push(GeneratedShape { name: format!("{name}_{i:03}"), mesh });
    }
    Ok(out)
}

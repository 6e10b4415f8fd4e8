//! `neuromorph refine`: ZoomOut refinement of one map file (docs/refine.md).

use std::path::PathBuf;

use anyhow::Context;

use crate::cli::{ExitStatus, GlobalArgs};
use crate::eval::baselines::nearest_neighbour_map;
use crate::eval::correspondence::PointMap;
use crate::geometry::farthest::farthest_vertices;
use crate::geometry::spectral::{laplace_eigen, zoomout, zoomout_sampled, EigenOptions, ZoomOutSchedule};
use crate::mesh::io::{read_mesh, IndexBase};

/// Arguments of `refine`.
#[derive(Debug, clap::Args)]
pub struct RefineArgs {
    /// Target mesh X (the map's values are its vertices).
    pub x: PathBuf,
    /// Source mesh Y (the map has one line per vertex of it).
    pub y: PathBuf,
    /// Map file to refine: line i holds the 0-based X vertex of Y vertex i (what `neuromorph
    /// match X Y` writes). Without it, the 3-D nearest-neighbour map is refined.
    #[arg(long, value_name = "FILE")]
    pub map: Option<PathBuf>,
    /// Refined map file, same format.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// First functional-map size.
    #[arg(long, default_value_t = 20)]
    pub k_init: usize,
    /// Last functional-map size (eigenpairs computed per shape).
    #[arg(long, default_value_t = 100)]
    pub k_final: usize,
    /// Size increment.
    #[arg(long, default_value_t = 5)]
    pub step: usize,
    /// Fast ZoomOut: run the steps on this many farthest-point samples per shape, only the last
    /// at full resolution (docs/refine.md).
    #[arg(long, value_name = "N")]
    pub subsample: Option<usize>,
}

/// Writes the refined map; prints its path.
pub fn run(args: RefineArgs, _global: &GlobalArgs) -> anyhow::Result<ExitStatus> {
    let schedule =
        ZoomOutSchedule { k_init: args.k_init, k_final: args.k_final, step: args.step, subsample: args.subsample };
    schedule.validate()?;
    // The read errors name the file.
    let x = read_mesh(&args.x)?;
    let y = read_mesh(&args.y)?;
    let init = match &args.map {
        Some(p) => PointMap::read(p, IndexBase::Zero, y.n_vertices(), x.n_vertices())?,
        None => nearest_neighbour_map(&y, &x)?,
    };
    let opts = EigenOptions::with_k(args.k_final);
    let t0 = std::time::Instant::now();
    let (ex, ey) = rayon::join(|| laplace_eigen(&x, &opts), || laplace_eigen(&y, &opts));
    let ex = ex.with_context(|| format!("eigenpairs of {}", args.x.display()))?;
    let ey = ey.with_context(|| format!("eigenpairs of {}", args.y.display()))?;
    let eigen_s = t0.elapsed().as_secs_f64();
    let (refined, stats) = match args.subsample {
        Some(m) => {
            let (sx, sy) = (farthest_vertices(&x, m), farthest_vertices(&y, m));
            zoomout_sampled(&ex, &ey, init.as_slice(), &schedule, &sx, &sy)?
        }
        None => zoomout(&ex, &ey, init.as_slice(), &schedule)?,
    };
    PointMap::new(refined, x.n_vertices())?.write(&args.out)?;
    println!("{}", args.out.display());
    tracing::info!(
        "{} → {}: eigenpairs {eigen_s:.2} s (Krylov {} / {}), ZoomOut {} steps {:.2} s ({:.1} GFLOP), {} of {} vertices changed",
        args.y.display(),
        args.x.display(),
        ex.stats.krylov_dim,
        ey.stats.krylov_dim,
        stats.iterations,
        stats.seconds,
        stats.flops / 1e9,
        stats.changed,
        y.n_vertices()
    );
    Ok(ExitStatus::Success)
}

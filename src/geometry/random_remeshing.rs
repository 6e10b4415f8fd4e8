//! Random remeshings of a (≈2000-vertex) sub-mesh for resolution augmentation (spec §1.3).
//!
//! The official code keeps one `reducepatch` result per resolution r ∈ {200, …, 2000}. Here each
//! remeshing is its own randomised decimation of the sub-mesh — quadric costs perturbed by seeded
//! noise ([`DecimateOptions::randomize`]) — so two remeshings at the same resolution are different
//! triangulations, not prefixes of one greedy collapse sequence. Each remeshing's seed is derived
//! from `(seed, index)`, so results do not depend on the number of threads.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::mesh::Mesh;

use super::decimate::{decimate, DecimateError, DecimateOptions};

/// How the resolutions of the remeshings are chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ResolutionDraw {
    /// Independent uniform draws from `r_min..=r_max` (the official training distribution).
    Uniform,
    /// `count` evenly spaced resolutions from `r_min` to `r_max` inclusive (rounded).
    Grid,
}

/// Options of [`random_remeshings`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RemeshOptions {
    /// Number of remeshings.
    pub count: usize,
    /// Smallest resolution (vertices).
    pub r_min: usize,
    /// Largest resolution; `None` = the sub-mesh's vertex count.
    pub r_max: Option<usize>,
    /// How resolutions are chosen.
    pub draw: ResolutionDraw,
    /// Master seed (resolutions and every remeshing's cost noise).
    pub seed: u64,
    /// Cost-noise strength of each decimation ([`DecimateOptions::randomize`]); must be > 0 for
    /// remeshings at equal resolution to differ.
    pub randomize: f64,
    /// Boundary constraint weight ([`DecimateOptions::boundary_weight`]).
    pub boundary_weight: f64,
}

impl Default for RemeshOptions {
    fn default() -> Self {
        Self {
            count: 64,
            r_min: 200,
            r_max: None,
            draw: ResolutionDraw::Uniform,
            seed: 0,
            randomize: 1.0,
            boundary_weight: DecimateOptions::default().boundary_weight,
        }
    }
}

/// One remeshed shape: `(V_sub[idx], faces)`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Remeshing {
    /// `(n_r)` indices into the sub-mesh's vertices, ascending (0-based).
    pub idx: Vec<u32>,
    /// `(F_r)` triangles indexing positions in `idx` (the remeshed shape's own numbering).
    pub faces: Vec<[u32; 3]>,
}

impl Remeshing {
    /// Number of vertices.
    pub fn resolution(&self) -> usize {
        self.idx.len()
    }
}

/// Why the remeshings could not be made.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum RemeshError {
    /// Options are inconsistent.
    #[error("invalid remeshing options: {reason}")]
    InvalidOptions {
        /// Why.
        reason: String,
    },
    /// One decimation failed.
    #[error("remeshing {index} (resolution {resolution}): {source}")]
    Decimate {
        /// 0-based number of the remeshing.
        index: usize,
        /// Its vertex count.
        resolution: usize,
        /// The cause.
        #[source]
        source: DecimateError,
    },
}

/// The resolution of each remeshing, in remeshing order.
pub fn draw_resolutions(n: usize, opts: &RemeshOptions) -> Result<Vec<usize>, RemeshError> {
    let r_max = opts.r_max.unwrap_or(n);
    if opts.r_min == 0 || opts.r_min > r_max {
        return Err(RemeshError::InvalidOptions {
            reason: format!("need 0 < r_min <= r_max, got r_min = {}, r_max = {r_max}", opts.r_min),
        });
    }
    Ok(match opts.draw {
        ResolutionDraw::Uniform => {
            let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
            (0..opts.count).map(|_| rng.gen_range(opts.r_min..=r_max)).collect()
        }
        ResolutionDraw::Grid => (0..opts.count)
            .map(|k| {
                if opts.count == 1 {
                    r_max
                } else {
                    let t = k as f64 / (opts.count - 1) as f64;
                    (opts.r_min as f64 + t * (r_max - opts.r_min) as f64).round() as usize
                }
            })
            .collect(),
    })
}

/// The seed of remeshing `index`: a mix of the master seed and the index (thread-independent).
pub fn remeshing_seed(seed: u64, index: usize) -> u64 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(index as u64 + 1);
    rng.gen()
}

/// `opts.count` randomised remeshings of `sub` (in parallel). A resolution ≥ the sub-mesh's vertex
/// count gives the sub-mesh itself (identity `idx`).
pub fn random_remeshings(sub: &Mesh, opts: &RemeshOptions) -> Result<Vec<Remeshing>, RemeshError> {
    let n = sub.n_vertices();
    let resolutions = draw_resolutions(n, opts)?;
    resolutions
        .par_iter()
        .enumerate()
        .map(|(index, &resolution)| {
            if resolution >= n {
                return Ok(Remeshing { idx: (0..n as u32).collect(), faces: sub.faces().to_vec() });
            }
            let d = decimate(
                sub,
                &DecimateOptions {
                    target_vertices: resolution,
                    seed: remeshing_seed(opts.seed, index),
                    randomize: opts.randomize,
                    boundary_weight: opts.boundary_weight,
                    ..DecimateOptions::default()
                },
            )
            .map_err(|source| RemeshError::Decimate { index, resolution, source })?;
            Ok(Remeshing { idx: d.samples, faces: d.mesh.faces().to_vec() })
        })
        .collect()
}

//! Spectral geometry: the cotangent Laplace–Beltrami operator, its first eigenpairs and the
//! ZoomOut refinement of point-to-point maps (Melzi et al., *ZoomOut: Spectral Upsampling for
//! Efficient Shape Correspondence*, SIGGRAPH Asia 2019). docs/refine.md.
//!
//! Depends on `mesh`, `math` and `atomic` only (geometry layer).

pub mod cache;
pub mod eigen;
pub mod laplacian;
pub mod zoomout;

pub use cache::{eigen_cache_key, load_eigen, save_eigen};
pub use eigen::{laplace_eigen, EigenOptions, LaplaceEigen};
pub use laplacian::{cotangent_laplacian, LaplaceOperator, SymmetricCsr};
pub use zoomout::{zoomout, zoomout_sampled, ZoomOutSchedule, ZoomOutStats};

use std::path::PathBuf;

/// What can go wrong in the spectral code.
#[derive(Debug, thiserror::Error)]
pub enum SpectralError {
    /// The mesh has no face with positive area.
    #[error("mesh has no face with positive area")]
    NoArea,
    /// Fewer vertices carry area than eigenpairs were asked for.
    #[error("{wanted} eigenpairs asked of a mesh with {available} vertices on faces with area")]
    TooFewVertices {
        /// Eigenpairs asked for.
        wanted: usize,
        /// Vertices that carry mass.
        available: usize,
    },
    /// The sparse Cholesky factorisation of L − σM failed (the shifted matrix is not numerically
    /// positive definite).
    #[error("sparse Cholesky of L - sigma*M (sigma = {sigma:e}) failed: {message}")]
    Factorization {
        /// The shift.
        sigma: f64,
        /// faer's message.
        message: String,
    },
    /// The Lanczos iteration reached its largest Krylov space before the eigenpairs converged.
    #[error("Lanczos did not converge: {converged} of {wanted} eigenpairs after a Krylov space of {dimension}")]
    NotConverged {
        /// Eigenpairs converged.
        converged: usize,
        /// Eigenpairs asked for.
        wanted: usize,
        /// Size of the Krylov space reached.
        dimension: usize,
    },
    /// The small dense eigen solve failed.
    #[error("dense eigen solve of the projected matrix failed: {0}")]
    DenseEigen(String),
    /// An input has the wrong size (a map against its shapes, eigenvectors against a mesh).
    #[error("{what}: expected {expected}, got {got}")]
    Size {
        /// What was checked.
        what: String,
        /// Expected size.
        expected: usize,
        /// Actual size.
        got: usize,
    },
    /// A ZoomOut schedule that cannot run.
    #[error("invalid ZoomOut schedule: {0}")]
    Schedule(String),
    /// Reading or writing an eigenpair cache file.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// A cache file that does not hold what it should.
    #[error("{}: {message}", path.display())]
    BadCache {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

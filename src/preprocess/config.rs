//! Preprocessing configuration (the `[preprocess]` table of a pipeline file).

use crate::geometry::geodesic::GeodesicMethod;

/// Largest sub-mesh for which the dense geodesic matrix is built (20 000² f32 = 1.6 GB).
pub const MAX_MATRIX_VERTICES: usize = 20_000;

/// How one shape is preprocessed (spec §1): official normalisation, decimation to
/// `target_vertices`, `remeshings.count` random remeshings, all-pairs geodesics on the sub-mesh.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PreprocessConfig {
    /// Centre by the vertex mean and scale to total area 0.44 first (spec §1.1).
    pub normalize: bool,
    /// Vertices of the sub-mesh (the official 2000).
    pub target_vertices: usize,
    /// The random remeshings of the sub-mesh (spec §1.3).
    pub remeshings: RemeshConfig,
    /// How the geodesic matrix is computed (spec §1.4).
    pub geodesic: GeodesicMethod,
    /// Seed of every random choice (decimation noise, remeshing resolutions and noise).
    pub seed: u64,
}

impl Default for PreprocessConfig {
    fn default() -> Self {
        Self {
            normalize: true,
            target_vertices: 2000,
            remeshings: RemeshConfig::default(),
            geodesic: GeodesicMethod::FastMarching,
            seed: 0,
        }
    }
}

/// The remeshing collection of one shape. The official code keeps all 1801 resolutions
/// 200..=2000; a random subset of `count` (resolutions drawn uniformly) serves augmentation equally.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RemeshConfig {
    /// Number of remeshings (0 = none).
    pub count: usize,
    /// Smallest resolution (vertices).
    pub r_min: usize,
    /// Largest resolution; `None` = the sub-mesh's vertex count.
    pub r_max: Option<usize>,
}

impl Default for RemeshConfig {
    fn default() -> Self {
        Self { count: 64, r_min: 200, r_max: None }
    }
}

impl PreprocessConfig {
    /// Checks ranges that do not depend on the mesh.
    pub fn validate(&self) -> Result<(), String> {
        if self.target_vertices < 4 {
            return Err(format!("target_vertices = {} (need at least 4)", self.target_vertices));
        }
        if self.target_vertices > MAX_MATRIX_VERTICES {
            return Err(format!(
                "target_vertices = {} exceeds {MAX_MATRIX_VERTICES} (dense geodesic matrix)",
                self.target_vertices
            ));
        }
        let r = &self.remeshings;
        if r.count > 0 {
            if r.r_min < 3 {
                return Err(format!("remeshings.r_min = {} (need at least 3)", r.r_min));
            }
            if let Some(max) = r.r_max {
                if max < r.r_min {
                    return Err(format!("remeshings.r_max = {max} < r_min = {}", r.r_min));
                }
            }
        }
        Ok(())
    }
}

//! On-the-fly preprocessing of a raw mesh for inference: the official normalisation (spec §1.1)
//! and decimation to the model's resolution with the exact vertex map `samples` (spec §1.2).

use candle_core::{DType, Device};

use crate::geometry::{
    decimate, normalize_official, vertex_normals_neuromorph, DecimateOptions, NormalizeParams, OFFICIAL_TOTAL_AREA,
};
use crate::mesh::Mesh;
use crate::model::ShapeInput;

use super::error::{InferError, Result};

/// A mesh ready for the network, with what is needed to map results back.
#[derive(Debug, Clone)]
pub struct PreparedShape {
    /// Shape name (for messages and output names).
    pub name: String,
    /// The mesh as given (original coordinates).
    pub original: Mesh,
    /// The normalisation applied (`v_norm = (v − center)·scale`).
    pub norm: NormalizeParams,
    /// The normalised full-resolution mesh.
    pub full: Mesh,
    /// The normalised sub-mesh the network sees; `sub.vertices()[k] == full.vertices()[samples[k]]`.
    pub sub: Mesh,
    /// `(n_sub)` full-mesh vertex of every sub-mesh vertex.
    pub samples: Vec<u32>,
}

/// Normalises `mesh` and decimates it to `resolution` vertices (a mesh at or below it is kept,
/// minus unreferenced vertices). `seed` only matters for randomised decimation (unused: greedy).
pub fn prepare_mesh(name: &str, mesh: &Mesh, resolution: usize) -> Result<PreparedShape> {
    // The smallest shape preprocessing accepts (`PreprocessError::TooSmall`): a triangle or a
    // point cloud is no surface to match.
    let mut used = vec![false; mesh.n_vertices()];
    mesh.faces().iter().flatten().for_each(|&v| used[v as usize] = true);
    let n_used = used.iter().filter(|&&u| u).count();
    if n_used < 4 || mesh.n_faces() < 2 {
        return Err(InferError::Input(format!(
            "{name}: mesh too small: {n_used} vertices and {} faces used (need at least 4 vertices and 2 faces)",
            mesh.n_faces()
        )));
    }
    let (full, norm) = normalize_official(mesh, OFFICIAL_TOTAL_AREA)
        .map_err(|source| InferError::Mesh { name: name.into(), source })?;
    let opts = DecimateOptions { target_vertices: resolution, ..DecimateOptions::default() };
    let d = decimate(&full, &opts).map_err(|source| InferError::Decimate { name: name.into(), source })?;
    Ok(PreparedShape { name: name.into(), original: mesh.clone(), norm, full, sub: d.mesh, samples: d.samples })
}

impl PreparedShape {
    /// The sub-mesh's vertices in the original coordinates: `original[samples[k]]`.
    pub fn sub_original_vertices(&self) -> Vec<crate::math::Vec3> {
        self.samples.iter().map(|&s| self.original.vertices()[s as usize]).collect()
    }

    /// The sub-mesh as network input (f32 vertices, official normals, no rotation).
    pub fn input(&self, device: &Device) -> Result<ShapeInput> {
        let v = self.sub.vertices_f32();
        let n = vertex_normals_neuromorph(&v, self.sub.faces());
        Ok(ShapeInput::from_arrays(&v, &n, self.sub.faces(), DType::F32, device)?)
    }
}

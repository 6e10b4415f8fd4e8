//! A shape ready for augmentation, prepared once per run and shared by all its pairs: the
//! normalised mesh and sub-mesh, the network input, Φ (when the network matches), and the
//! binding of the full-resolution vertices to the sub-mesh that lifts every pose.

use candle_core::{Device, Tensor};

use crate::geometry::{bind_to_surface, SurfaceBinding};
use crate::infer::{prepare_mesh, PreparedShape};
use crate::math::Vec3;
use crate::mesh::Mesh;
use crate::model::{NeuroMorph, ShapeInput};

use super::error::{AugmentError, Result};

/// One shape of an augment run.
#[derive(Debug, Clone)]
pub struct AugmentShape {
    /// Original, normalised full and sub-mesh, vertex map `samples`.
    pub prepared: PreparedShape,
    /// The sub-mesh as network input.
    pub input: ShapeInput,
    /// Φ of the sub-mesh, [n_sub, H], when the network computes correspondences.
    pub features: Option<Tensor>,
    /// Every original vertex bound to the sub-mesh in original coordinates.
    pub binding: SurfaceBinding,
    /// Signed volume of the normalised full mesh (the reference of the volume ratio).
    pub volume: f64,
}

impl AugmentShape {
    /// Prepares `mesh` at `resolution`: normalisation, decimation, network input, binding, and Φ
    /// when `features_of` is given. A mesh with fewer vertices than `resolution` is refused: the
    /// network was trained on `resolution`-vertex sub-meshes, and its EdgeConv neighbourhoods
    /// would see another sampling density.
    pub fn new(
        name: &str,
        mesh: &Mesh,
        resolution: usize,
        features_of: Option<&NeuroMorph>,
        device: &Device,
    ) -> Result<Self> {
        if mesh.n_vertices() < resolution {
            return Err(AugmentError::Resolution { shape: name.into(), vertices: mesh.n_vertices(), resolution });
        }
        let prepared = prepare_mesh(name, mesh, resolution)?;
        let input = prepared.input(device)?;
        let features = match features_of {
            Some(model) => Some(model.features(&input)?.detach()),
            None => None,
        };
        let sub_original = Mesh::new(prepared.sub_original_vertices(), prepared.sub.faces().to_vec())
            .map_err(|source| AugmentError::Mesh { shape: name.into(), source })?;
        let binding = bind_to_surface(prepared.original.vertices(), &sub_original)
            .map_err(|e| AugmentError::Input(format!("{name}: sub-mesh: {e}")))?;
        let volume = crate::geometry::measures::signed_volume(prepared.full.vertices(), prepared.full.faces());
        Ok(Self { prepared, input, features, binding, volume })
    }

    /// Shape name.
    pub fn name(&self) -> &str {
        &self.prepared.name
    }

    /// Normalised coordinates of original-coordinate positions, `(p − center)·scale`.
    pub fn normalize(&self, points: &[Vec3]) -> Vec<Vec3> {
        let c = Vec3::from(self.prepared.norm.center);
        points.iter().map(|p| (p - c) * self.prepared.norm.scale).collect()
    }

    /// The mesh of full-resolution positions given in normalised coordinates, in original
    /// coordinates on the original faces (the inverse of [`Self::normalize`]).
    pub fn denormalize(&self, normalised: &[Vec3]) -> Result<Mesh> {
        let p = &self.prepared;
        if normalised.len() != p.original.n_vertices() {
            return Err(AugmentError::Input(format!(
                "{}: {} positions for {} vertices",
                p.name,
                normalised.len(),
                p.original.n_vertices()
            )));
        }
        let c = Vec3::from(p.norm.center);
        let moved = normalised.iter().map(|v| v / p.norm.scale + c).collect();
        Mesh::new(moved, p.original.faces().to_vec())
            .map_err(|source| AugmentError::Mesh { shape: p.name.clone(), source })
    }

    /// The full-resolution pose of a sub-mesh displacement given in normalised coordinates
    /// (one per sub-mesh vertex): the sub-mesh moved in original coordinates, every original
    /// vertex carried along by the binding, on the original faces and vertex order.
    pub fn lift(&self, displacement: &[Vec3]) -> Result<Mesh> {
        let p = &self.prepared;
        if displacement.len() != p.sub.n_vertices() {
            return Err(AugmentError::Input(format!(
                "{}: {} displacements for {} sub-mesh vertices",
                p.name,
                displacement.len(),
                p.sub.n_vertices()
            )));
        }
        let s = p.norm.scale;
        let moved: Vec<Vec3> = p.sub_original_vertices().iter().zip(displacement).map(|(v, d)| v + d / s).collect();
        Mesh::new(self.binding.apply(&moved), p.original.faces().to_vec())
            .map_err(|source| AugmentError::Mesh { shape: p.name.clone(), source })
    }
}

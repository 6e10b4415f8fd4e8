//! Lifting sub-mesh correspondences to the full-resolution meshes (spec §7.1): full vertex →
//! nearest sub-mesh vertex (k-d tree on the normalised coordinates) → sub-mesh assignment →
//! full vertex through `samples`.

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;

use crate::mesh::Mesh;

use super::error::{InferError, Result};
use super::prepare::PreparedShape;

/// For every vertex of `points`, the index of the nearest vertex of `of`.
pub fn nearest_vertices(points: &Mesh, of: &Mesh) -> Vec<u32> {
    let rows: Vec<[f64; 3]> = of.vertices().iter().map(|v| [v.x, v.y, v.z]).collect();
    let tree: ImmutableKdTree<f64, 3> = ImmutableKdTree::new_from_slice(&rows);
    points.vertices().par_iter().map(|p| tree.nearest_one::<SquaredEuclidean>(&[p.x, p.y, p.z]).item as u32).collect()
}

fn lift(from: &PreparedShape, to: &PreparedShape, sub_map: &[u32]) -> Result<Vec<u32>> {
    if sub_map.len() != from.sub.n_vertices() {
        return Err(InferError::Input(format!(
            "{}: sub-mesh map has {} entries for {} vertices",
            from.name,
            sub_map.len(),
            from.sub.n_vertices()
        )));
    }
    let near = nearest_vertices(&from.full, &from.sub);
    near.iter()
        .map(|&s| {
            let t = sub_map[s as usize] as usize;
            to.samples
                .get(t)
                .copied()
                .ok_or_else(|| InferError::Input(format!("{}: sub-mesh vertex {t} out of range", to.name)))
        })
        .collect()
}

/// `(n_Y_full)` map Y-full vertex → X-full vertex from a Y-sub → X-sub assignment (the map the
/// geodesic-error protocol evaluates, T_{Y→X}).
pub fn lift_y_to_x(x: &PreparedShape, y: &PreparedShape, y_to_x_sub: &[u32]) -> Result<Vec<u32>> {
    lift(y, x, y_to_x_sub)
}

/// `(n_X_full)` map X-full vertex → Y-full vertex from an X-sub → Y-sub assignment.
pub fn lift_x_to_y(x: &PreparedShape, y: &PreparedShape, x_to_y_sub: &[u32]) -> Result<Vec<u32>> {
    lift(x, y, x_to_y_sub)
}

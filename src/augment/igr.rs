//! Point clouds for IGR (Gropp et al., *Implicit Geometric Regularization*, 2020), laid out as its
//! D-Faust loader reads them: `<root>/<class>/<instance>/<shape>.npy`, each a float32 array of
//! shape (N, 6) = N surface points with their unit normals, the points centred on their mean, and
//! split files `{"<dataset>": {"<class>": {"<instance>": ["<shape>", …]}}}` listing them.

use std::collections::BTreeMap;

use crate::geometry::sample_surface;
use crate::math::Vec3;
use crate::mesh::Mesh;

/// One IGR training cloud.
#[derive(Debug, Clone, PartialEq)]
pub struct IgrCloud {
    /// Row-major (N, 6): x, y, z (centred), nx, ny, nz.
    pub rows: Vec<[f32; 6]>,
    /// The subtracted mean of the points (add it back to get mesh coordinates).
    pub center: [f64; 3],
}

/// `n` points uniform by area on `mesh` from `seed`, with face normals, centred on their mean
/// (computed in f64, stored as f32). `None` for a mesh without area.
pub fn igr_cloud(mesh: &Mesh, n: usize, seed: u64) -> Option<IgrCloud> {
    let s = sample_surface(mesh, n, seed)?;
    let c = s.points.iter().fold(Vec3::zeros(), |a, p| a + p) / n.max(1) as f64;
    let rows = s
        .points
        .iter()
        .zip(&s.normals)
        .map(|(p, nn)| {
            let q = p - c;
            [q.x as f32, q.y as f32, q.z as f32, nn.x as f32, nn.y as f32, nn.z as f32]
        })
        .collect();
    Some(IgrCloud { rows, center: [c.x, c.y, c.z] })
}

/// The `.npy` bytes of a cloud (format version 1, `<f4`, C order, shape (N, 6)).
pub fn encode_npy(cloud: &IgrCloud) -> std::io::Result<Vec<u8>> {
    use npyz::WriterBuilder;
    let mut bytes = Vec::with_capacity(128 + cloud.rows.len() * 24);
    {
        let mut w = npyz::WriteOptions::new()
            .default_dtype()
            .shape(&[cloud.rows.len() as u64, 6])
            .writer(&mut bytes)
            .begin_nd()?;
        w.extend(cloud.rows.iter().flatten().copied())?;
        w.finish()?;
    }
    Ok(bytes)
}

/// A split file: dataset → class → instance → shapes (sorted maps: the JSON is deterministic).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct IgrSplit(BTreeMap<String, BTreeMap<String, BTreeMap<String, Vec<String>>>>);

impl IgrSplit {
    /// Adds `shape` under `dataset`/`class`/`instance` (in call order within an instance).
    pub fn add(&mut self, dataset: &str, class: &str, instance: &str, shape: &str) {
        self.0
            .entry(dataset.into())
            .or_default()
            .entry(class.into())
            .or_default()
            .entry(instance.into())
            .or_default()
            .push(shape.into());
    }

    /// Number of shapes listed.
    pub fn len(&self) -> usize {
        self.0.values().flat_map(|c| c.values()).flat_map(|i| i.values()).map(Vec::len).sum()
    }

    /// True when nothing is listed.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The split as IGR reads it.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::to_value(&self.0).unwrap_or_default()
    }
}

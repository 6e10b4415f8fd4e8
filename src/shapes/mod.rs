//! Generated articulated figures (the embedded default data set): a humanoid and a quadruped built
//! from limbs on a skeleton, posed by linear-blend skinning, all poses of one kind sharing one
//! triangulation (so ground-truth correspondence is the identity). Fully determined by the seed.

use crate::mesh::Mesh;

/// Which figure to generate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum FigureKind {
    /// Two legs, two arms, torso, head.
    Humanoid,
    /// Four legs, body, neck, head, tail.
    Quadruped,
}

/// Parameters of a generated collection.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GenerateConfig {
    /// Figure kind.
    pub kind: FigureKind,
    /// Number of posed shapes.
    pub count: usize,
    /// Seed of every random choice (poses, proportions).
    pub seed: u64,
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
    /// Internal mesh construction failed.
    #[error(transparent)]
    Mesh(#[from] crate::mesh::MeshError),
}

/// Generates `cfg.count` posed shapes of `cfg.kind`.
pub fn generate(cfg: &GenerateConfig) -> Result<Vec<GeneratedShape>, ShapeError> {
    // Placeholder until the skeleton generator lands: an octahedron per shape.
    let v = [[1., 0., 0.], [-1., 0., 0.], [0., 1., 0.], [0., -1., 0.], [0., 0., 1.], [0., 0., -1.]];
    let f = [[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]];
    let kind = match cfg.kind {
        FigureKind::Humanoid => "humanoid",
        FigureKind::Quadruped => "quadruped",
    };
    (0..cfg.count)
        .map(|i| Ok(GeneratedShape { name: format!("{kind}_{i:03}"), mesh: Mesh::from_arrays(&v, &f)? }))
        .collect()
}

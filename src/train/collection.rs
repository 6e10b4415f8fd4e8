//! Shape collections for training: a folder of preprocessing artifacts (`*.safetensors`), or of
//! mesh files (`.off`, `.obj`, `.ply`) preprocessed in memory, in sorted file order, optionally
//! restricted to a range of positions (e.g. FAUST_r train = 0..80, test = 80..100, spec §1.5).

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::mesh::io::MeshFormat;
use crate::preprocess::{PreprocessConfig, ShapeArtifact};

use super::dataset::TrainShape;
use super::error::{Result, TrainError};

/// The shape files of `dir`, sorted by name: its artifacts if it holds any, else its meshes;
/// then positions `range.0..range.1` of that list.
pub fn list_shape_files(dir: &Path, range: Option<(usize, usize)>) -> Result<Vec<PathBuf>> {
    let rd = std::fs::read_dir(dir).map_err(|e| TrainError::io(dir, e))?;
    let mut files: Vec<PathBuf> = rd.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.is_file()).collect();
    files.sort();
    let is_artifact = |p: &PathBuf| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("safetensors"));
    let artifacts: Vec<PathBuf> = files.iter().filter(|p| is_artifact(p)).cloned().collect();
    let mut list = if artifacts.is_empty() {
        files.into_iter().filter(|p| MeshFormat::from_path(p).is_some()).collect()
    } else {
        artifacts
    };
    if let Some((a, b)) = range {
        if a >= b || b > list.len() {
            return Err(TrainError::Dataset(format!(
                "{}: range {a}..{b} does not fit its {} shape files",
                dir.display(),
                list.len()
            )));
        }
        list = list[a..b].to_vec();
    }
    if list.is_empty() {
        return Err(TrainError::Dataset(format!(
            "{}: no artifacts (.safetensors) or meshes (.off/.obj/.ply)",
            dir.display()
        )));
    }
    Ok(list)
}

/// Loads artifacts, or preprocesses meshes with `pre` (in parallel), into training shapes.
pub fn load_shapes(files: &[PathBuf], pre: &PreprocessConfig) -> Result<Vec<TrainShape>> {
    files
        .par_iter()
        .map(|p| {
            let artifact = if p.extension().is_some_and(|e| e.eq_ignore_ascii_case("safetensors")) {
                ShapeArtifact::load(p).map_err(|e| TrainError::dataset("", e))?
            } else {
                crate::preprocess::preprocess_file(p, pre)
                    .map_err(|e| TrainError::dataset(p.display().to_string(), e))?
            };
            TrainShape::from_artifact(&artifact)
        })
        .collect()
}

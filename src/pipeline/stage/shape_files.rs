//! The mesh files a per-shape or per-pair stage works on (`match`, `refine`, `augment`,
//! `keypoints`): named shapes of a folder, or every mesh file of it sorted by name; and the checks
//! of those stages' `shapes`, `pairs` and `out` keys.

use std::path::{Component, Path, PathBuf};

use crate::eval::config::{PairSelection, ShapePairs};
use crate::mesh::io::MeshFormat;
use crate::pipeline::hash::is_inside_relative;
use crate::pipeline::stage::StageContext;
use crate::pipeline::PipelineError;

/// `out` must name a folder below the run folder (not the run folder itself).
pub fn check_out_folder(out: &Path) -> Result<(), String> {
    let below = is_inside_relative(out) && out.components().any(|c| matches!(c, Component::Normal(_)));
    if below {
        Ok(())
    } else {
        Err(format!("out {out:?} must be a folder inside the run folder"))
    }
}

/// Each listed shape once; with an explicit pair list, every shape of it among the listed ones
/// ([`ShapePairs::validate`]; nothing to check when the shapes are a folder's files).
pub fn check_shape_names(names: Option<&[String]>, pairs: Option<&PairSelection>) -> Result<(), String> {
    let Some(names) = names else { return Ok(()) };
    ShapePairs { names, pairs }.validate().map_err(|e| e.to_string())
}

/// The (source, target) pairs of `pairs` among `shapes`, as indices into `shapes`.
pub fn pair_indices(shapes: &[ShapeFile], pairs: &PairSelection) -> Vec<(usize, usize)> {
    let names: Vec<&str> = shapes.iter().map(|s| s.name.as_str()).collect();
    pairs.indices(&names)
}

/// Default checkpoint of the per-pair stages: the train stage's last one.
pub fn default_checkpoint() -> PathBuf {
    Path::new("train").join(crate::train::LAST_CHECKPOINT)
}
/// Default folder of the meshes (the generate stage's).
pub fn default_shapes_dir() -> PathBuf {
    PathBuf::from("shapes")
}
/// Default extension of listed shape names.
pub fn default_extension() -> String {
    "off".into()
}
/// Default name of a pair's map file.
pub fn default_pair_pattern() -> String {
    "{source}_to_{target}".into()
}

/// The shapes a stage reads, as its `shapes_dir`, `shapes` and `shape_extension` keys declare
/// them: `<dir>/<name>.<extension>` for each listed name, else every mesh file of `dir`.
#[derive(Debug, Clone, Copy)]
pub struct ShapeSet<'a> {
    /// The folder (as declared).
    pub dir: &'a Path,
    /// The listed names, in pair order (`None`: the folder's mesh files, sorted).
    pub names: Option<&'a [String]>,
    /// Extension of the listed names' files.
    pub extension: &'a str,
}

impl ShapeSet<'_> {
    /// The declared inputs: each listed file, or the folder.
    pub fn inputs(&self) -> Vec<PathBuf> {
        match self.names {
            Some(names) => names.iter().map(|n| self.dir.join(format!("{n}.{}", self.extension))).collect(),
            None => vec![self.dir.to_path_buf()],
        }
    }

    /// The shapes, their folder resolved in `ctx` ([`list_shapes`]).
    pub fn list(&self, stage: &str, ctx: &StageContext) -> Result<Vec<ShapeFile>, PipelineError> {
        list_shapes(stage, &ctx.path(self.dir), self.names, self.extension)
    }
}

/// One shape: name (file stem) and mesh file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ShapeFile {
    /// File stem.
    pub name: String,
    /// The mesh file.
    pub path: PathBuf,
}

/// `<dir>/<name>.<extension>` for each of `names`, in their order; without names, every mesh
/// file of `dir` (not hidden; links to files included, and broken links too, so that their pairs
/// fail naming them instead of vanishing), sorted by name. Two files with one stem are an error
/// of `stage`.
pub fn list_shapes(
    stage: &str,
    dir: &Path,
    names: Option<&[String]>,
    extension: &str,
) -> Result<Vec<ShapeFile>, PipelineError> {
    if let Some(names) = names {
        return Ok(names
            .iter()
            .map(|n| ShapeFile { name: n.clone(), path: dir.join(format!("{n}.{extension}")) })
            .collect());
    }
    let rd = std::fs::read_dir(dir).map_err(|e| PipelineError::io(dir, e))?;
    let mut out = Vec::new();
    for entry in rd {
        let entry = entry.map_err(|e| PipelineError::io(dir, e))?;
        let path = entry.path();
        let hidden = entry.file_name().to_string_lossy().starts_with('.');
        let broken_link = entry.file_type().is_ok_and(|t| t.is_symlink()) && std::fs::metadata(&path).is_err();
        let file = path.is_file() || broken_link;
        if hidden || !file || MeshFormat::from_path(&path).is_none() {
            continue;
        }
        let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        out.push(ShapeFile { name, path });
    }
    out.sort_by(|a, b| a.name.cmp(&b.name));
    if let Some(w) = out.windows(2).find(|w| w[0].name == w[1].name) {
        return Err(PipelineError::stage(
            stage,
            format!("{} and {} have the same name", w[0].path.display(), w[1].path.display()),
        ));
    }
    Ok(out)
}

/// Removes the files under `dir` that are not in `keep`, and the temporary files an
/// interrupted atomic write left (hidden `*.tmp`); other hidden entries are left alone.
pub fn remove_stale(dir: &Path, keep: &std::collections::BTreeSet<PathBuf>) -> Result<(), PipelineError> {
    if !dir.is_dir() {
        return Ok(());
    }
    let walker = walkdir::WalkDir::new(dir).into_iter().filter_entry(|e| {
        let name = e.file_name().to_string_lossy();
        e.depth() == 0 || !name.starts_with('.') || (e.file_type().is_file() && name.ends_with(".tmp"))
    });
    for entry in walker {
        let entry = entry.map_err(|e| PipelineError::io(dir, e.into()))?;
        if entry.file_type().is_file() && !keep.contains(entry.path()) {
            std::fs::remove_file(entry.path()).map_err(|e| PipelineError::io(entry.path(), e))?;
        }
    }
    Ok(())
}

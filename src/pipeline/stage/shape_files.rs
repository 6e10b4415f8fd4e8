//! The mesh files a per-shape or per-pair stage works on (`match`, `refine`, `augment`,
//! `keypoints`): named shapes of a folder, or every mesh file of it sorted by name; and the checks
//! of those stages' `shapes`, `pairs` and `out` keys.

use std::collections::BTreeSet;
use std::path::{Component, Path, PathBuf};

use crate::eval::config::PairSelection;
use crate::pipeline::hash::is_inside_relative;
use crate::pipeline::scan::MESH_EXTENSIONS;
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

/// Each listed shape once; with an explicit pair list, every shape of it among the listed ones.
pub fn check_shape_names(names: Option<&[String]>, pairs: Option<&PairSelection>) -> Result<(), String> {
    let Some(names) = names else { return Ok(()) };
    let mut seen = BTreeSet::new();
    if let Some(dup) = names.iter().find(|n| !seen.insert(n.as_str())) {
        return Err(format!("shape {dup:?} is listed twice"));
    }
    if let Some(PairSelection::List(l)) = pairs {
        if let Some(bad) = l.iter().flatten().find(|n| !seen.contains(n.as_str())) {
            return Err(format!("pair shape {bad:?} is not in `shapes`"));
        }
    }
    Ok(())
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
        let ext = path.extension().map(|e| e.to_string_lossy().to_ascii_lowercase());
        let broken_link = entry.file_type().is_ok_and(|t| t.is_symlink()) && std::fs::metadata(&path).is_err();
        let file = path.is_file() || broken_link;
        if hidden || !file || !ext.is_some_and(|e| MESH_EXTENSIONS.contains(&e.as_str())) {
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

//! `neuromorph evaluate`: geodesic errors of baselines and predicted maps, from an `[evaluate]`
//! table or from flags, written as `evaluation.json` plus the report.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context};

use crate::cli::{ExitStatus, GlobalArgs};
use crate::eval::config::{GeodesicConfig, GroundTruthConfig, MethodConfig, PairSelection, ShapeList};
use crate::eval::{EvaluationConfig, EvaluationResult};

/// Arguments of `evaluate`.
#[derive(Debug, clap::Args)]
#[command(group = clap::ArgGroup::new("truth").args(["gt_vts", "gt_keypoints", "shared_topology"]))]
pub struct EvaluateArgs {
    /// TOML file with an `[evaluate]` table (shapes_dir, shapes, ground_truth, pairs, methods,
    /// geodesics, curve, ...; see docs/evaluate.md). Other tables are ignored, so a pipeline-like
    /// file can hold it. Relative paths are taken from the current directory.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["shapes", "truth"])]
    pub config: Option<PathBuf>,
    /// Output folder: `evaluation.json`, `pairs.csv`, `summary.json`, `report.html`.
    #[arg(long, value_name = "DIR", default_value = "out/evaluate")]
    pub out: PathBuf,
    /// Write only `evaluation.json` (render later with `neuromorph report DIR`).
    #[arg(long)]
    pub no_report: bool,

    /// Folder of the shapes: every `<name>.<ext>` file in it (sorted by name) is a shape.
    #[arg(long, value_name = "DIR", requires = "truth")]
    pub shapes: Option<PathBuf>,
    /// Extension of the shape files (case-sensitive: the files are read as `<name>.<EXT>`).
    #[arg(long, value_name = "EXT", default_value = "off")]
    pub shape_ext: String,
    /// Template ground truth: `<DIR>/<name>.vts`, one vertex a line (FAUST_r, SMAL_r).
    #[arg(long, value_name = "DIR")]
    pub gt_vts: Option<PathBuf>,
    /// The `.vts` indices start at 1 (SMAL_r).
    #[arg(long, requires = "gt_vts")]
    pub one_based: bool,
    /// Keypoint ground truth: `<DIR>/<name>.txt` with `keypoint_id vertex_index` lines.
    #[arg(long, value_name = "DIR")]
    pub gt_keypoints: Option<PathBuf>,
    /// The shapes share one vertex set (generated shapes, registrations): vertex i ↔ vertex i.
    #[arg(long)]
    pub shared_topology: bool,
    /// Baselines, comma-separated: nn (nearest neighbour), random, identity, ground_truth.
    #[arg(long, value_name = "LIST", value_delimiter = ',', default_value = "nn,random")]
    pub methods: Vec<String>,
    /// Seed of the random baseline.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Folder of predicted map files `<source>_to_<target>` (line i: target vertex of source
    /// vertex i, 0-based), scored as method `maps`.
    #[arg(long, value_name = "DIR")]
    pub maps: Option<PathBuf>,
    /// File name pattern of the map files (`{source}`, `{target}`, `{source_num}`, `{target_num}`).
    #[arg(long, value_name = "PATTERN", default_value = "{source}_to_{target}", requires = "maps")]
    pub maps_pattern: String,
    /// Label of the predicted maps in the report.
    #[arg(long, value_name = "LABEL", default_value = "maps", requires = "maps")]
    pub maps_label: String,
    /// Which pairs: unordered (i < j, the FAUST protocol) or ordered (all i ≠ j).
    #[arg(long, value_name = "WHICH", default_value = "unordered", value_parser = ["unordered", "ordered"])]
    pub pairs: String,
    /// Evaluate only this many evenly strided ground-truth points per pair (quick looks; the
    /// protocol uses all).
    #[arg(long, value_name = "N")]
    pub max_points: Option<usize>,
    /// Folder caching the geodesic rows per shape (re-runs skip the fast marches).
    #[arg(long, value_name = "DIR")]
    pub cache: Option<PathBuf>,
}

/// Runs the evaluation, writes the result and the report, prints the method table. Exit 1 when
/// some (method, pair) failed.
pub fn run(args: EvaluateArgs, global: &GlobalArgs) -> anyhow::Result<ExitStatus> {
    let config = match &args.config {
        Some(path) => read_config(path)?,
        None => config_from_flags(&args)?,
    };
    config.validate()?;
    let result = crate::eval::run_evaluation(&config)?;
    let json = args.out.join(crate::pipeline::stage::evaluate::DEFAULT_OUT);
    result.write_json(&json)?;
    let mut stdout = std::io::stdout().lock();
    print_table(&mut stdout, &result)?;
    writeln!(stdout, "{}", json.display())?;
    if !args.no_report {
        let files = crate::report::write_report(&result, &args.out)?;
        for p in [&files.pairs_csv, &files.summary_json, &files.html] {
            writeln!(stdout, "{}", p.display())?;
        }
    }
    stdout.flush()?;
    report_failures(&result, global)
}

/// Logs the failed (method, pair)s on stderr; the exit status they imply.
pub fn report_failures(result: &EvaluationResult, global: &GlobalArgs) -> anyhow::Result<ExitStatus> {
    let mut stderr = std::io::stderr().lock();
    for f in &result.failures {
        writeln!(stderr, "failed: {}: {} → {}: {}", f.method, f.source, f.target, f.error)?;
    }
    if !result.failures.is_empty() && global.quiet < 3 {
        writeln!(stderr, "{} (method, pair) evaluations failed", result.failures.len())?;
    }
    Ok(if result.failures.is_empty() { ExitStatus::Success } else { ExitStatus::Failure })
}

/// The method table: pairs, failures, mean error ×100 and the fractions under the thresholds.
pub fn print_table(w: &mut impl Write, result: &EvaluationResult) -> std::io::Result<()> {
    let width = result.methods.iter().map(|m| m.label.len()).max().unwrap_or(0).max("method".len());
    let thresholds = &result.config.curve.report_thresholds;
    write!(w, "{:<width$}  {:>5}  {:>6}  {:>9}", "method", "pairs", "failed", "mean×100")?;
    for t in thresholds {
        write!(w, "  {:>7}", format!("≤{t}"))?;
    }
    writeln!(w)?;
    for m in &result.methods {
        let s = &m.summary;
        write!(w, "{:<width$}  {:>5}  {:>6}  {:>9.2}", m.label, s.n_pairs, s.n_failed, 100.0 * s.mean_error)?;
        for t in thresholds {
            let f = s.under.iter().find(|u| u.threshold == *t).map_or(f64::NAN, |u| u.fraction);
            write!(w, "  {:>6.1}%", 100.0 * f)?;
        }
        writeln!(w)?;
    }
    Ok(())
}

/// The `[evaluate]` table of a TOML file; errors name `file:line:column`.
pub fn read_config(path: &Path) -> anyhow::Result<EvaluationConfig> {
    #[derive(serde::Deserialize)]
    struct File {
        evaluate: Option<EvaluationConfig>,
    }
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let file: File = toml::from_str(&text).map_err(|e| {
        let (line, column) = e.span().map_or((0, 0), |s| line_column(&text, s.start));
        anyhow::anyhow!("{}:{line}:{column}: {}", path.display(), e.message().trim().replace('\n', " "))
    })?;
    file.evaluate.with_context(|| format!("{}: no [evaluate] table", path.display()))
}

/// 1-based line and column (in characters) of byte offset `at`.
fn line_column(text: &str, at: usize) -> (usize, usize) {
    let before = text.get(..at.min(text.len())).unwrap_or(text);
    (before.matches('\n').count() + 1, before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1)
}

fn config_from_flags(args: &EvaluateArgs) -> anyhow::Result<EvaluationConfig> {
    let Some(shapes_dir) = &args.shapes else {
        bail!("give --config FILE, or --shapes DIR with --gt-vts DIR, --gt-keypoints DIR or --shared-topology");
    };
    let ext = args.shape_ext.trim_start_matches('.');
    let mut names = Vec::new();
    for entry in std::fs::read_dir(shapes_dir).with_context(|| format!("reading {}", shapes_dir.display()))? {
        let p = entry.with_context(|| format!("reading {}", shapes_dir.display()))?.path();
        // Exactly the extension: the shapes are read as `<name>.<ext>` (an `X.OFF` among `.off`
        // files would be listed and then not found).
        // A broken link is listed too: its pairs then fail naming it, rather than it vanishing.
        let broken_link = p.symlink_metadata().is_ok_and(|m| m.is_symlink()) && !p.exists();
        if (p.is_file() || broken_link) && p.extension().is_some_and(|e| e == ext) {
            if let Some(stem) = p.file_stem().and_then(|s| s.to_str()) {
                names.push(stem.to_string());
            }
        }
    }
    names.sort();
    if names.len() < 2 {
        bail!("{}: need at least two .{ext} shapes, found {}", shapes_dir.display(), names.len());
    }
    let ground_truth = if let Some(dir) = &args.gt_vts {
        GroundTruthConfig::Template { dir: dir.clone(), extension: "vts".into(), one_based: args.one_based }
    } else if let Some(dir) = &args.gt_keypoints {
        GroundTruthConfig::Keypoints { dir: dir.clone(), extension: "txt".into() }
    } else if args.shared_topology {
        GroundTruthConfig::SharedTopology
    } else {
        bail!("give the ground truth: --gt-vts DIR, --gt-keypoints DIR or --shared-topology");
    };
    let mut methods = Vec::new();
    for m in args.methods.iter().map(|m| m.trim()).filter(|m| !m.is_empty()) {
        methods.push(match m {
            "nn" | "nearest_neighbour" | "nearest-neighbour" => MethodConfig::NearestNeighbour { label: None },
            "random" => MethodConfig::Random { label: None, seed: args.seed },
            "identity" => MethodConfig::Identity { label: None },
            "ground_truth" | "ground-truth" | "gt" => MethodConfig::GroundTruth { label: None },
            other => bail!("--methods: unknown method {other:?} (nn, random, identity, ground_truth)"),
        });
    }
    if let Some(dir) = &args.maps {
        methods.push(MethodConfig::MapFiles {
            label: Some(args.maps_label.clone()),
            dir: dir.clone(),
            pattern: args.maps_pattern.clone(),
            one_based: false,
        });
    }
    if methods.is_empty() {
        bail!("no method to evaluate: give --methods or --maps");
    }
    Ok(EvaluationConfig {
        shapes_dir: shapes_dir.clone(),
        shape_extension: ext.to_string(),
        shapes: ShapeList::Names(names),
        ground_truth,
        pairs: if args.pairs == "ordered" { PairSelection::Ordered } else { PairSelection::Unordered },
        methods,
        geodesics: GeodesicConfig { cache_dir: args.cache.clone(), ..Default::default() },
        curve: Default::default(),
        max_points: args.max_points,
        heat_map_shape: None,
        sequences: Vec::new(),
    })
}

//! `neuromorph augment`: intermediate poses of shape pairs with a trained checkpoint, as a
//! one-stage pipeline in `--out` (the `augment` stage's library code, its ledger, resume and
//! shards: a killed command run again redoes only unfinished pairs).

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};

use crate::augment::{Interpolation, PairChoice};
use crate::cli::{ExitStatus, GlobalArgs};
use crate::geometry::arap::ArapOptions;
use crate::mesh::io::MeshFormat;
use crate::pipeline::spec::{PipelineFile, PipelineHeader, StageSpec};
use crate::pipeline::stage::augment::{AugmentSpec, CorrespondenceSpec, IgrSpec, MapFilesSpec};
use crate::pipeline::{Plan, RunOptions, Shard};
use crate::train::{AdaptConfig, Trainable};

/// Arguments of `augment`.
#[derive(Debug, clap::Args)]
pub struct AugmentArgs {
    /// Folder of the meshes (all mesh files, sorted by name, unless --shape is given).
    #[arg(long, value_name = "DIR")]
    pub shapes: PathBuf,
    /// Only these shapes (file stems), in this order; repeat the flag.
    #[arg(long = "shape", value_name = "NAME")]
    pub shape_names: Vec<String>,
    /// Extension of the --shape files.
    #[arg(long, default_value = "off")]
    pub extension: String,
    /// Checkpoint (needed by `model` correspondences or interpolation).
    #[arg(long, value_name = "FILE")]
    pub checkpoint: Option<PathBuf>,
    /// Pairs: unordered, ordered, nearest:K (each shape with its K nearest in the D2 pose
    /// descriptor) or list:FILE (one `source target` pair per line).
    #[arg(long, default_value = "unordered", value_parser = parse_pairs)]
    pub pairs: PairChoice,
    /// Times of the poses, comma-separated, each in [0, 1].
    #[arg(long, value_delimiter = ',', default_value = "0.25,0.5,0.75")]
    pub times: Vec<f64>,
    /// Correspondences: model, shared_topology, or maps:DIR (files `<source>_to_<target>`, line
    /// i = 0-based target vertex of source vertex i).
    #[arg(long, default_value = "model", value_parser = parse_correspondence)]
    pub correspondence: CorrespondenceSpec,
    /// Interpolation of the written poses.
    #[arg(long, value_enum, default_value_t = Interpolation::Model)]
    pub interpolation: Interpolation,
    /// With --interpolation arap: the weight of ΠY against rigidity (scale-free; larger reaches
    /// the target more closely and bends more).
    #[arg(long, value_name = "W")]
    pub arap_weight: Option<f64>,
    /// Do not measure the linear baseline next to the written poses.
    #[arg(long)]
    pub no_baseline: bool,
    /// Tune a copy of the interpolator on each pair first: K Adam steps of the unsupervised loss
    /// (T3, the Ψ-only fine-tuning of docs/train.md) before its frames; 0 = off.
    #[arg(long, value_name = "K", default_value_t = 0)]
    pub adapt_steps: usize,
    /// Learning rate of --adapt-steps.
    #[arg(long, value_name = "LR", default_value_t = 1e-4)]
    pub adapt_lr: f64,
    /// λ_arap of --adapt-steps.
    #[arg(long, value_name = "W", default_value_t = 1.0)]
    pub adapt_lambda_arap: f64,
    /// Mesh formats of the poses, comma-separated.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "ply")]
    pub format: Vec<MeshFormat>,
    /// Sub-mesh resolution (default: the checkpoint's training resolution, else 2000).
    #[arg(long)]
    pub resolution: Option<usize>,
    /// Also write IGR point clouds of this many points per pose and per original shape.
    #[arg(long, value_name = "N")]
    pub igr_points: Option<usize>,
    /// IGR class folder.
    #[arg(long, default_value = "augment", requires = "igr_points")]
    pub igr_class: String,
    /// Seed of every random choice (IGR samples, D2 descriptors).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output folder (poses/, poses.csv, summary.json, igr/, and the run's manifest and ledger).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Do only shard K of N of the pairs; a later run without --shard completes the tables.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<Shard>,
    /// Redo every pair even when finished.
    #[arg(long)]
    pub force: bool,
    /// Say what would be written (files, bytes) and write nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// Tensor device: cpu, cuda or cuda:N (needs a build with the `cuda` feature).
    #[arg(long, value_name = "DEVICE", default_value = "cpu")]
    pub device: crate::infer::DeviceSpec,
}

fn parse_pairs(s: &str) -> Result<PairChoice, String> {
    match s {
        "unordered" => Ok(PairChoice::Unordered),
        "ordered" => Ok(PairChoice::Ordered),
        _ => {
            if let Some(k) = s.strip_prefix("nearest:") {
                return k.parse().map(PairChoice::Nearest).map_err(|_| format!("bad k in {s:?}"));
            }
            let Some(file) = s.strip_prefix("list:") else {
                return Err(format!("{s:?}: expected unordered, ordered, nearest:K or list:FILE"));
            };
            let text = std::fs::read_to_string(file).map_err(|e| format!("{file}: {e}"))?;
            let mut pairs = Vec::new();
            for (i, line) in text.lines().enumerate() {
                let w: Vec<&str> = line.split_whitespace().collect();
                match w.as_slice() {
                    [] => {}
                    [a, b] => pairs.push([a.to_string(), b.to_string()]),
                    _ => return Err(format!("{file}:{}: expected `source target`", i + 1)),
                }
            }
            Ok(PairChoice::List(pairs))
        }
    }
}

fn parse_correspondence(s: &str) -> Result<CorrespondenceSpec, String> {
    match s {
        "model" => Ok(CorrespondenceSpec::Model),
        "shared_topology" => Ok(CorrespondenceSpec::SharedTopology),
        _ => match s.strip_prefix("maps:") {
            Some(dir) => Ok(CorrespondenceSpec::Maps(MapFilesSpec {
                dir: dir.into(),
                pattern: "{source}_to_{target}".into(),
                one_based: false,
            })),
            None => Err(format!("{s:?}: expected model, shared_topology or maps:DIR")),
        },
    }
}

/// Absolute form of a path given on the command line (the run folder is `--out`, not the cwd).
fn absolute(p: &Path) -> anyhow::Result<PathBuf> {
    std::path::absolute(p).with_context(|| format!("{}", p.display()))
}

/// Runs the augment stage in `--out` and prints its line.
pub fn run(args: AugmentArgs, global: &GlobalArgs) -> anyhow::Result<ExitStatus> {
    let mut correspondence = args.correspondence;
    if let CorrespondenceSpec::Maps(m) = &mut correspondence {
        m.dir = absolute(&m.dir)?;
    }
    let needs_model = correspondence == CorrespondenceSpec::Model || args.interpolation == Interpolation::Model;
    let checkpoint = match (&args.checkpoint, needs_model) {
        (Some(c), _) => absolute(c)?,
        (None, false) => PathBuf::from("unused.safetensors"),
        (None, true) => bail!("--checkpoint is needed by model correspondences or interpolation"),
    };
    let spec = AugmentSpec {
        name: None,
        checkpoint,
        shapes_dir: absolute(&args.shapes)?,
        shapes: (!args.shape_names.is_empty()).then(|| args.shape_names.clone()),
        shape_extension: args.extension.clone(),
        pairs: args.pairs.clone(),
        times: args.times.clone(),
        correspondence,
        interpolation: args.interpolation,
        arap: args.arap_weight.map(|weight| ArapOptions { weight, ..ArapOptions::default() }),
        baseline: !args.no_baseline,
        formats: args.format.clone(),
        resolution: args.resolution,
        igr: args.igr_points.map(|points| IgrSpec {
            points,
            dataset: "neuromorph".into(),
            class: args.igr_class.clone(),
            originals: true,
        }),
        adapt: (args.adapt_steps > 0).then(|| AdaptConfig {
            trainable: Trainable::Interpolator,
            num_timesteps: 3,
            lambda_arap: args.adapt_lambda_arap,
            ..AdaptConfig::new(args.adapt_steps, args.adapt_lr)
        }),
        out: PathBuf::from("."),
    };
    let file = PipelineFile {
        pipeline: PipelineHeader { name: "augment".into(), seed: args.seed, out: None },
        stages: vec![StageSpec::Augment(spec)],
    };
    let plan = Plan::from_file(file, Path::new("neuromorph augment"))?;
    let opts = RunOptions {
        run_dir: args.out.clone(),
        force: args.force,
        dry_run: args.dry_run,
        shard: args.shard,
        progress: global.quiet == 0 && std::io::IsTerminal::is_terminal(&std::io::stderr()),
        stop: crate::interrupt::stop_flag(),
        device: args.device,
        ..RunOptions::default()
    };
    let summary = crate::pipeline::run(&plan, &opts)?;
    super::run::print_stages(&summary)?;
    Ok(if summary.has_failed_items() { ExitStatus::Failure } else { ExitStatus::Success })
}

//! `neuromorph train`: train on a folder of shapes (artifacts or meshes), or run the `train`
//! stage of a pipeline file (with the stages before it).

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context};

use crate::cli::{ExitStatus, GlobalArgs};
use crate::infer::DeviceSpec;
use crate::pipeline::stage::train::TrainStage;
use crate::pipeline::{Plan, RunOptions, StageAction};
use crate::train::job::{run_job, JobRun, TrainJobSpec};
use crate::train::{Preset, ValTruthSpec};

/// Arguments of `train`.
#[derive(Debug, clap::Args)]
pub struct TrainArgs {
    /// Run the pipeline file's stages up to and including its (first) `train` stage, with caching;
    /// an interrupted training resumes. Excludes the other options except --out, --stage and --device.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["data", "preset"])]
    pub pipeline: Option<PathBuf>,
    /// With --pipeline: the train stage's name (default: the first stage of kind train).
    #[arg(long, value_name = "NAME", requires = "pipeline")]
    pub stage: Option<String>,
    /// Folder of training shapes: preprocessing artifacts (*.safetensors) or meshes (.off/.obj/.ply,
    /// preprocessed at the preset's resolution), in sorted file order.
    #[arg(long, value_name = "DIR", required_unless_present = "pipeline")]
    pub data: Option<PathBuf>,
    /// Positions A..B of the sorted training files (e.g. 0..80 for the FAUST_r train split).
    #[arg(long, value_name = "A..B", value_parser = parse_range)]
    pub range: Option<[usize; 2]>,
    /// Folder of validation shapes (default: none; may equal --data with another --val-range).
    #[arg(long, value_name = "DIR")]
    pub val_data: Option<PathBuf>,
    /// Positions A..B of the sorted validation files.
    #[arg(long, value_name = "A..B", value_parser = parse_range)]
    pub val_range: Option<[usize; 2]>,
    /// Settings preset (docs/train.md).
    #[arg(long, value_enum, default_value_t = Preset::Cpu)]
    pub preset: Preset,
    /// Override: sub-mesh resolution of mesh inputs.
    #[arg(long)]
    pub resolution: Option<usize>,
    /// Override: number of epochs.
    #[arg(long)]
    pub epochs: Option<u64>,
    /// Override: random pairs per epoch.
    #[arg(long)]
    pub pairs_per_epoch: Option<usize>,
    /// Override: number of validation pairs (a fixed random subset).
    #[arg(long)]
    pub val_pairs: Option<usize>,
    /// Override: validate every this many epochs (0 = never).
    #[arg(long)]
    pub validate_every: Option<u64>,
    /// Override: hidden width H.
    #[arg(long)]
    pub hidden: Option<usize>,
    /// Override: Adam learning rate.
    #[arg(long)]
    pub lr: Option<f64>,
    /// Override: pairs whose gradients are summed per Adam step.
    #[arg(long)]
    pub pairs_per_step: Option<usize>,
    /// Ground truth of the validation meshes, for the test error logged at every validation:
    /// a folder of template files `<stem>.vts` (0-based), or `shared-topology`.
    #[arg(long, value_name = "DIR|shared-topology", requires = "val_data")]
    pub val_truth: Option<PathBuf>,
    /// The template files of --val-truth are 1-based (SMAL_r).
    #[arg(long, requires = "val_truth")]
    pub val_truth_one_based: bool,
    /// Pairs of an Adam step trained side by side (default: twice the thread count, at most 4); the
    /// weights are the same for any value, memory grows with it.
    #[arg(long, value_name = "N")]
    pub concurrent_pairs: Option<usize>,
    /// Fine-tune: start from this checkpoint's weights (fresh optimiser and schedule).
    #[arg(long, value_name = "CKPT")]
    pub init: Option<PathBuf>,
    /// What to train: all, or interpolator (Ψ only, on the fixed matcher of --init).
    #[arg(long, value_enum, requires = "init")]
    pub trainable: Option<crate::train::Trainable>,
    /// Stop after this many minutes (checkpoint written; run the same command again to resume).
    #[arg(long, value_name = "MIN")]
    pub max_minutes: Option<f64>,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output folder (checkpoints, train_log.csv); with --pipeline, the run folder.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Start over even if the output folder holds a checkpoint of the same run.
    #[arg(long)]
    pub fresh: bool,
    /// Tensor device: cpu, cuda or cuda:N (needs a build with the `cuda` feature); with
    /// --pipeline, the device of its stages.
    #[arg(long, default_value = "cpu")]
    pub device: DeviceSpec,
}

fn parse_range(s: &str) -> Result<[usize; 2], String> {
    let (a, b) = s.split_once("..").ok_or_else(|| format!("{s:?}: expected A..B"))?;
    let p = |v: &str| v.trim().parse::<usize>().map_err(|e| format!("{s:?}: {e}"));
    let (a, b) = (p(a)?, p(b)?);
    if a >= b {
        return Err(format!("{s:?}: empty range"));
    }
    Ok([a, b])
}

/// Trains and prints a one-line JSON summary on stdout.
pub fn run(args: TrainArgs, global: &GlobalArgs) -> anyhow::Result<ExitStatus> {
    let progress = global.quiet == 0 && std::io::IsTerminal::is_terminal(&std::io::stderr());
    if let Some(pipeline) = &args.pipeline {
        return run_pipeline(pipeline, args.stage.as_deref(), args.out.clone(), progress, args.device);
    }
    let data = args.data.clone().context("--data is required")?;
    let mut spec = TrainJobSpec::new(data.clone(), args.preset);
    spec.range = args.range;
    spec.val_data = args.val_data.clone();
    spec.val_range = args.val_range;
    spec.resolution = args.resolution;
    spec.epochs = args.epochs;
    spec.pairs_per_epoch = args.pairs_per_epoch;
    spec.hidden = args.hidden;
    spec.val_pairs = args.val_pairs;
    spec.validate_every = args.validate_every;
    spec.max_minutes = args.max_minutes;
    spec.lr = args.lr;
    spec.pairs_per_step = args.pairs_per_step;
    spec.concurrent_pairs = args.concurrent_pairs;
    spec.init = args.init.clone();
    spec.trainable = args.trainable;
    spec.val_truth = args.val_truth.clone().map(|d| {
        if d.as_os_str() == "shared-topology" {
            ValTruthSpec::SharedTopology
        } else {
            ValTruthSpec::Template { dir: d, extension: "vts".into(), one_based: args.val_truth_one_based }
        }
    });
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from("out/train"));
    let device = args.device.open()?;
    let run = JobRun {
        seed: args.seed,
        data: &data,
        val_data: args.val_data.as_deref(),
        out_dir: &out,
        device: &device,
        progress,
        fresh: args.fresh,
        stop: crate::interrupt::stop_flag(),
    };
    let report = run_job(&spec, &run)?;
    writeln!(std::io::stdout().lock(), "{}", serde_json::to_string(&report)?)?;
    Ok(match report.outcome.stopped {
        None => ExitStatus::Success,
        Some(crate::train::StopReason::Interrupted) => ExitStatus::Interrupted,
        Some(_) => ExitStatus::Failure,
    })
}

fn run_pipeline(
    path: &Path,
    stage: Option<&str>,
    out: Option<PathBuf>,
    progress: bool,
    device: DeviceSpec,
) -> anyhow::Result<ExitStatus> {
    let plan = Plan::load(path)?;
    let run_dir = out
        .or_else(|| plan.out.clone())
        .with_context(|| format!("{}: no run folder: give --out DIR or set `out` in [pipeline]", path.display()))?;
    let stages = &plan.stages;
    let last = match stage {
        Some(n) => stages.iter().position(|s| s.name() == n).with_context(|| format!("no stage named {n:?}"))?,
        None => stages.iter().position(|s| s.kind() == TrainStage::KIND).context("the pipeline has no train stage")?,
    };
    if stages[last].kind() != TrainStage::KIND {
        bail!("stage {:?} is a {} stage, not train", stages[last].name(), stages[last].kind());
    }
    let opts = RunOptions {
        run_dir,
        until: Some(stages[last].name().to_string()),
        halt_on_failed_items: true,
        progress,
        device,
        stop: crate::interrupt::stop_flag(),
        ..RunOptions::default()
    };
    let summary = crate::pipeline::run(&plan, &opts)?;
    let mut stdout = std::io::stdout().lock();
    for s in &summary.stages[..=last] {
        let what = match &s.action {
            StageAction::Ran { status, reason, wall_s, .. } => {
                format!("ran ({reason}): {} in {wall_s:.2} s", crate::pipeline::runner::status_name(*status))
            }
            StageAction::Cached => "cached".into(),
            other => format!("{other:?}"),
        };
        writeln!(stdout, "{}  {}  {what}", s.name, s.kind)?;
        // The stages after one with failed items did not run (`halt_on_failed_items`).
        if matches!(s.action, StageAction::Ran { failed_items, .. } if failed_items > 0) {
            return Ok(ExitStatus::Failure);
        }
    }
    Ok(ExitStatus::Success)
}

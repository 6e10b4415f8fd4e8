//! Fine-tuning from a checkpoint (`init`), training the interpolator alone on a fixed matcher
//! (`trainable = interpolator`), and the per-phase ARAP weight λ_arap.

use crate::train_support;

use std::sync::atomic::AtomicBool;

use candle_core::Device;
use neuromorph::model::NeuroMorphConfig;
use neuromorph::train::trainer::pair_loss;
use neuromorph::train::{
    load_model, DatasetConfig, InitWeights, PairDataset, Phase, ResumePolicy, RunControl, Schedule, TrainConfig,
    Trainable, Trainer, LAST_CHECKPOINT,
};

fn base_config() -> TrainConfig {
    TrainConfig {
        model: NeuroMorphConfig { hidden: 16, ..NeuroMorphConfig::default() },
        epochs: 1,
        pairs_per_step: 3,
        lr: 1e-3,
        schedule: Schedule::new(vec![Phase::new(0, 0, 50.0)]).unwrap(),
        validate_every: 0,
        checkpoint_every: 1,
        seed: 7,
        ..TrainConfig::default()
    }
}

fn interpolator_config(init: &std::path::Path, lambda_arap: f64) -> TrainConfig {
    TrainConfig {
        epochs: 2,
        schedule: Schedule::new(vec![Phase { lambda_arap, ..Phase::new(0, 3, 0.0) }]).unwrap(),
        init: Some(InitWeights::of(init).unwrap()),
        trainable: Trainable::Interpolator,
        ..base_config()
    }
}

fn trainer(dir: &std::path::Path, cfg: TrainConfig) -> neuromorph::train::Result<Trainer> {
    let train =
        PairDataset::new(train_support::train_shapes(&["a", "b", "c"], 1), DatasetConfig::default(), 7, "train")
            .unwrap();
    Trainer::new(cfg, train, None, dir, &Device::Cpu, Some(60), ResumePolicy::Auto)
}

fn run(t: &mut Trainer, max_pairs: Option<u64>) {
    let stop = AtomicBool::new(false);
    t.run(&RunControl { stop: &stop, max_pairs, max_duration: None, progress: false }).unwrap();
}

/// The parameters of a checkpoint, by name, as f32 values.
fn params(ckpt: &std::path::Path) -> Vec<(String, Vec<f32>)> {
    let m = load_model(ckpt, &Device::Cpu).unwrap();
    let mut data: Vec<(String, candle_core::Var)> =
        m.varmap.data().lock().unwrap().iter().map(|(k, v)| (k.clone(), v.clone())).collect();
    data.sort_by(|a, b| a.0.cmp(&b.0));
    data.into_iter().map(|(k, v)| (k, v.as_tensor().flatten_all().unwrap().to_vec1::<f32>().unwrap())).collect()
}

/// A fine-tuning run starts from the checkpoint's weights; training the interpolator alone
/// leaves every Φ weight bit for bit and moves Ψ; the starting checkpoint is part of the run.
#[test]
fn interpolator_fine_tune_keeps_the_matcher() {
    let base = tempfile::tempdir().unwrap();
    run(&mut trainer(base.path(), base_config()).unwrap(), None);
    let init = base.path().join(LAST_CHECKPOINT);
    let before = params(&init);

    let ft = tempfile::tempdir().unwrap();
    let mut t = trainer(ft.path(), interpolator_config(&init, 3.0)).unwrap();
    let start: Vec<(String, Vec<f32>)> =
        t.parameters().into_iter().map(|(k, v)| (k, v.flatten_all().unwrap().to_vec1::<f32>().unwrap())).collect();
    assert!(start == before, "init did not load the checkpoint's weights");
    run(&mut t, None);
    let after = params(&ft.path().join(LAST_CHECKPOINT));
    let (mut phi, mut psi_moved) = (0, 0);
    for ((name, a), (_, b)) in before.iter().zip(&after) {
        if name.starts_with("feat_module.") {
            assert!(a == b, "{name} changed while training the interpolator alone");
            phi += 1;
        } else if a != b {
            psi_moved += 1;
        }
    }
    assert!(phi > 0 && psi_moved > 0, "Φ tensors {phi}, Ψ tensors moved {psi_moved}");

    // Another starting checkpoint is another run: its checkpoint is not resumed.
    let names = vec!["a".to_string(), "b".into(), "c".into()];
    let other = InitWeights { digest: "0".repeat(64), ..InitWeights::of(&init).unwrap() };
    let h = |c: &TrainConfig| c.trajectory_hash(&names);
    let cfg = interpolator_config(&init, 3.0);
    assert_ne!(h(&cfg), h(&TrainConfig { init: Some(other), ..cfg.clone() }));
    assert_ne!(h(&cfg), h(&TrainConfig { trainable: Trainable::All, ..cfg.clone() }));
    // λ_arap = 1 leaves the schedule's serialised form (and the hash of older runs) unchanged.
    assert_eq!(
        serde_json::to_string(&Phase::new(0, 0, 50.0)).unwrap(),
        serde_json::to_string(&Phase { lambda_arap: 1.0, ..Phase::new(0, 0, 50.0) }).unwrap()
    );
    assert!(!serde_json::to_string(&Phase::new(0, 0, 50.0)).unwrap().contains("lambda_arap"));

    // The interpolator without a matcher to keep is a configuration error.
    let no_init = TrainConfig { init: None, ..interpolator_config(&init, 1.0) };
    assert!(trainer(tempfile::tempdir().unwrap().path(), no_init).is_err());
    println!("interpolator fine-tune: {phi} Φ tensors unchanged, {psi_moved} Ψ tensors moved");
}

/// A fine-tuning run stopped mid-epoch resumes to the same bytes as an uninterrupted one.
#[test]
fn fine_tune_resumes_exactly() {
    let base = tempfile::tempdir().unwrap();
    run(&mut trainer(base.path(), base_config()).unwrap(), None);
    let init = base.path().join(LAST_CHECKPOINT);
    let whole = tempfile::tempdir().unwrap();
    run(&mut trainer(whole.path(), interpolator_config(&init, 2.0)).unwrap(), None);
    let split = tempfile::tempdir().unwrap();
    run(&mut trainer(split.path(), interpolator_config(&init, 2.0)).unwrap(), Some(4));
    let mut t = trainer(split.path(), interpolator_config(&init, 2.0)).unwrap();
    run(&mut t, None);
    let bytes = |d: &std::path::Path| std::fs::read(d.join(LAST_CHECKPOINT)).unwrap();
    assert!(bytes(whole.path()) == bytes(split.path()), "resumed fine-tune differs from the uninterrupted one");
}

/// λ_arap scales the ARAP term alone; the interpolator-only loss has no geodesic term.
#[test]
fn lambda_arap_scales_the_arap_term() {
    let device = Device::Cpu;
    let train =
        PairDataset::new(train_support::train_shapes(&["a", "b"], 3), DatasetConfig::default(), 7, "train").unwrap();
    let (_, model) = neuromorph::model::NeuroMorph::init(
        NeuroMorphConfig { hidden: 16, ..NeuroMorphConfig::default() },
        5,
        candle_core::DType::F32,
        &device,
    )
    .unwrap();
    let sample = train.draw(0, 0).unwrap();
    let terms = |phase: Phase, tr: Trainable| pair_loss(&model, &sample, phase, 201.0, tr, &device).unwrap().1;
    let one = terms(Phase::new(0, 1, 50.0), Trainable::All);
    let three = terms(Phase { lambda_arap: 3.0, ..Phase::new(0, 1, 50.0) }, Trainable::All);
    assert!(one.arap > 0.0 && one.geo > 0.0);
    // The logged ARAP column is ℓ − ℓ_align − ℓ_geo in f32 (the official cancellation).
    assert!((three.arap - 3.0 * one.arap).abs() <= 1e-3 * three.arap, "{} vs 3 × {}", three.arap, one.arap);
    assert_eq!((three.reg, three.geo), (one.reg, one.geo));
    let psi = terms(Phase::new(0, 1, 50.0), Trainable::Interpolator);
    assert_eq!(psi.geo, 0.0);
    assert!((psi.arap - one.arap).abs() <= 1e-3 * one.arap && psi.reg == one.reg);
}

/// Test-time adaptation of the interpolator alone lowers the pair's own loss (T3, λ_arap 3) and
/// leaves Φ bit for bit.
#[test]
fn interpolator_adaptation_lowers_the_pair_loss_and_keeps_phi() {
    use neuromorph::train::{adapt_to_pair, AdaptConfig};
    let device = Device::Cpu;
    let base = tempfile::tempdir().unwrap();
    run(&mut trainer(base.path(), base_config()).unwrap(), None);
    let loaded = load_model(&base.path().join(LAST_CHECKPOINT), &device).unwrap();
    let train =
        PairDataset::new(train_support::train_shapes(&["a", "b"], 3), DatasetConfig::default(), 7, "train").unwrap();
    let mut sample = train.draw(0, 1).unwrap();
    sample.x.dist = None;
    sample.y.dist = None;
    let cfg = AdaptConfig {
        trainable: Trainable::Interpolator,
        num_timesteps: 3,
        lambda_arap: 3.0,
        ..AdaptConfig::new(10, 1e-3)
    };
    let phase = Phase { lambda_arap: 3.0, ..Phase::new(0, 3, 0.0) };
    let loss =
        |m: &neuromorph::model::NeuroMorph| pair_loss(m, &sample, phase, 201.0, Trainable::All, &device).unwrap().1;
    let adapted = adapt_to_pair(&loaded, &sample.x, &sample.y, &cfg, &device).unwrap();
    let (before, after) = (loss(&loaded.model), loss(&adapted));
    assert!(after.total < 0.9 * before.total, "loss {} → {}", before.total, after.total);
    assert!(after.reg > 0.0);
    let phi = |m: &neuromorph::model::NeuroMorph| {
        let f = m.features(&sample.tensors(0, candle_core::DType::F32, &device).unwrap().input.x).unwrap();
        f.flatten_all().unwrap().to_vec1::<f32>().unwrap()
    };
    assert!(phi(&loaded.model) == phi(&adapted), "Φ changed");
    println!("interpolator adaptation, 10 steps: loss {:.5} → {:.5}", before.total, after.total);
}

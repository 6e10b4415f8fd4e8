//! Interrupted and resumed training (after an epoch checkpoint, then mid-epoch with a partial
//! gradient sum) ends with weights bit-identical to an uninterrupted run.

use crate::train_support;

use std::sync::atomic::AtomicBool;

use candle_core::Device;
use neuromorph::model::NeuroMorphConfig;
use neuromorph::train::{
    log::TrainLog, DatasetConfig, PairDataset, Phase, ResumePolicy, RunControl, Schedule, StopReason, TrainConfig,
    Trainer, LOG_FILE,
};

fn config() -> TrainConfig {
    TrainConfig {
        model: NeuroMorphConfig { hidden: 16, ..NeuroMorphConfig::default() },
        epochs: 2,
        pairs_per_step: 4,
        pairs_per_epoch: None,
        lr: 1e-3,
        schedule: Schedule::new(vec![Phase::new(0, 0, 50.0), Phase::new(1, 1, 0.0)]).unwrap(),
        validate_every: 1,
        val_pairs: Some(2),
        checkpoint_every: 1,
        seed: 7,
        ..TrainConfig::default()
    }
}

fn trainer(dir: &std::path::Path) -> Trainer {
    trainer_with(dir, config())
}

fn trainer_with(dir: &std::path::Path, cfg: TrainConfig) -> Trainer {
    let train =
        PairDataset::new(train_support::train_shapes(&["a", "b", "c"], 1), DatasetConfig::default(), 7, "train")
            .unwrap();
    let val =
        PairDataset::new(train_support::train_shapes(&["d", "e"], 2), DatasetConfig::default(), 7, "val").unwrap();
    Trainer::new(cfg, train, Some(val), dir, &Device::Cpu, Some(60), ResumePolicy::Auto).unwrap()
}

/// Pairs of a step run side by side (`concurrent_pairs`) give the same bytes as one after
/// another: weights, log and checkpoint, also when a session stops inside a concurrent chunk.
#[test]
fn concurrent_pairs_change_no_byte() {
    let no_stop = AtomicBool::new(false);
    let ctl = |max_pairs| RunControl { stop: &no_stop, max_pairs, max_duration: None, progress: false };
    let run = |c: usize, sessions: &[Option<u64>]| {
        let d = tempfile::tempdir().unwrap();
        for &s in sessions {
            trainer_with(d.path(), TrainConfig { concurrent_pairs: Some(c), ..config() }).run(&ctl(s)).unwrap();
        }
        let bytes = |f: &str| std::fs::read(d.path().join(f)).unwrap();
        (bytes(LOG_FILE), bytes(neuromorph::train::LAST_CHECKPOINT))
    };
    let serial = run(1, &[None]);
    // 3 a time: chunks of 3 + 1 per 4-pair step; a session limit of 5 cuts a chunk short.
    assert!(run(3, &[None]) == serial, "3 concurrent pairs changed the run");
    assert!(run(2, &[Some(5), None]) == serial, "2 concurrent pairs with a stop after 5 changed the run");
    println!("concurrent pairs 1 / 2 / 3: log and checkpoint bytes equal");
}

fn weights(t: &Trainer) -> Vec<(String, Vec<u32>)> {
    t.parameters()
        .into_iter()
        .map(|(n, w)| (n, w.flatten_all().unwrap().to_vec1::<f32>().unwrap().iter().map(|x| x.to_bits()).collect()))
        .collect()
}

#[test]
fn resumed_training_is_bit_identical() {
    let no_stop = AtomicBool::new(false);
    let ctl = |max_pairs| RunControl { stop: &no_stop, max_pairs, max_duration: None, progress: false };

    let a_dir = tempfile::tempdir().unwrap();
    let mut a = trainer(a_dir.path());
    let out = a.run(&ctl(None)).unwrap();
    assert_eq!(out.stopped, None);
    assert_eq!((out.epoch, out.step, out.pairs_seen), (2, 6, 18));
    let wa = weights(&a);

    let b_dir = tempfile::tempdir().unwrap();
    // Session 1: one epoch (9 pairs), stops at the start of epoch 1, after the epoch checkpoint.
    let out = trainer(b_dir.path()).run(&ctl(Some(9))).unwrap();
    assert_eq!(out.stopped, Some(StopReason::PairLimit));
    assert_eq!((out.epoch, out.step), (1, 3));
    // Session 2: 6 pairs into epoch 1: one step of 4, and 2 pairs' gradients pending.
    let mut s2 = trainer(b_dir.path());
    let out = s2.run(&ctl(Some(6))).unwrap();
    assert!(out.resumed);
    assert_eq!((out.epoch, out.step, out.pairs_seen), (1, 4, 15));
    assert_ne!(weights(&s2), wa, "not finished yet");
    // Session 3: the Ctrl-C flag set before the first pair: a checkpoint and nothing else.
    let stop = AtomicBool::new(true);
    let out = trainer(b_dir.path())
        .run(&RunControl { stop: &stop, max_pairs: None, max_duration: None, progress: false })
        .unwrap();
    assert_eq!(out.stopped, Some(StopReason::Interrupted));
    assert_eq!(out.pairs_seen, 15);
    // Session 4: to the end.
    let mut b = trainer(b_dir.path());
    let out = b.run(&ctl(None)).unwrap();
    assert_eq!(out.stopped, None);
    assert_eq!((out.epoch, out.step, out.pairs_seen), (2, 6, 18));

    let wb = weights(&b);
    assert_eq!(wa.len(), wb.len());
    for ((na, va), (nb, vb)) in wa.iter().zip(&wb) {
        assert_eq!(na, nb);
        assert!(va == vb, "parameter {na} differs after resume");
    }
    // The logs agree row by row in everything but wall time.
    let la = TrainLog::read(&a_dir.path().join(LOG_FILE)).unwrap();
    let lb = TrainLog::read(&b_dir.path().join(LOG_FILE)).unwrap();
    assert_eq!(la.len(), lb.len());
    for (ra, rb) in la.iter().zip(&lb) {
        assert_eq!(
            (&ra.kind, ra.step, ra.epoch, ra.total, ra.val_loss),
            (&rb.kind, rb.step, rb.epoch, rb.total, rb.val_loss)
        );
    }
    // Times live in hidden sidecars: the log and the checkpoint are the same bytes.
    let bytes = |d: &tempfile::TempDir, f: &str| std::fs::read(d.path().join(f)).unwrap();
    assert!(bytes(&a_dir, LOG_FILE) == bytes(&b_dir, LOG_FILE), "the logs differ");
    let ck = neuromorph::train::LAST_CHECKPOINT;
    assert!(bytes(&a_dir, ck) == bytes(&b_dir, ck), "the checkpoints differ");
    assert!(la.iter().zip(&lb).all(|(a, b)| a.wall_s > 0.0 && b.wall_s > 0.0), "times are read back from the sidecar");
    println!(
        "resume: {} parameters bit-identical, {} log rows equal, log and checkpoint bytes equal",
        wa.len(),
        la.len()
    );

    // A resumed trainer restores everything; a fresh one on the finished run's folder with a
    // different seed starts over instead.
    let other = TrainConfig { seed: 8, ..config() };
    let train =
        PairDataset::new(train_support::train_shapes(&["a", "b", "c"], 1), DatasetConfig::default(), 8, "train")
            .unwrap();
    let t = Trainer::new(other, train, None, b_dir.path(), &Device::Cpu, None, ResumePolicy::Auto).unwrap();
    assert_ne!(weights(&t), wb);
}

#[test]
fn epoch_order_and_draws_are_regenerable() {
    let ds = PairDataset::new(train_support::train_shapes(&["a", "b", "c"], 1), DatasetConfig::default(), 3, "train")
        .unwrap();
    assert_eq!(ds.len(), 9);
    let o = ds.epoch_order(5, None);
    assert_eq!(o, ds.epoch_order(5, None));
    assert_ne!(o, ds.epoch_order(6, None));
    let mut sorted = o.clone();
    sorted.sort();
    assert_eq!(sorted, (0..9).collect::<Vec<_>>());
    let (d1, d2) = (ds.draw(5, 4).unwrap(), ds.draw(5, 4).unwrap());
    assert_eq!(d1.x.vert, d2.x.vert);
    assert_eq!(d1.angle, d2.angle);
    let d3 = ds.draw(6, 4).unwrap();
    assert_ne!(d1.angle, d3.angle);
    // Rotation keeps geodesics: the drawn D is the sub-mesh matrix restricted to the drawn vertices.
    let s = &ds.shapes()[ds.pair(4).0];
    let g = s.geodesics.as_ref().unwrap();
    let n = d1.x.n();
    for (a, &ia) in d1.x.idx.iter().enumerate() {
        for (b, &ib) in d1.x.idx.iter().enumerate() {
            assert_eq!(d1.x.dist.as_ref().unwrap()[a * n + b], g.get(ia as usize, ib as usize));
        }
    }
    // The shared rotation about y preserves the y coordinate of every vertex of both shapes.
    let sub = s.sub.vertices();
    for (k, &i) in d1.x.idx.iter().enumerate() {
        assert!((d1.x.vert[k][1] as f64 - sub[i as usize].y).abs() < 1e-6);
    }
    let no_self = DatasetConfig { self_pairs: false, ..DatasetConfig::default() };
    let ds2 = PairDataset::new(train_support::train_shapes(&["a", "b", "c"], 1), no_self, 3, "train").unwrap();
    assert_eq!(ds2.len(), 6);
}

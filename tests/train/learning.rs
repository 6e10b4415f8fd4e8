//! Training learns correspondences: on posed blobs sharing one triangulation (ground truth = the
//! identity), the mean geodesic error of the hard correspondences on held-out pairs falls from its
//! random-initialisation level to below half of it.

use crate::train_support;

use std::sync::atomic::AtomicBool;
use std::time::Instant;

use candle_core::Device;
use neuromorph::infer::{predict, Assignment, PreparedShape};
use neuromorph::model::{NeuroMorph, NeuroMorphConfig};
use neuromorph::preprocess::{PreprocessConfig, RemeshConfig};
use neuromorph::train::{
    DatasetConfig, PairDataset, Phase, ResumePolicy, RunControl, Schedule, TrainConfig, TrainShape, Trainer,
};

fn prepared(s: &TrainShape) -> PreparedShape {
    PreparedShape {
        name: s.name.clone(),
        original: s.sub.clone(),
        norm: neuromorph::geometry::NormalizeParams { center: [0.0; 3], scale: 1.0 },
        full: s.sub.clone(),
        sub: s.sub.clone(),
        samples: (0..s.sub.n_vertices() as u32).collect(),
    }
}

/// Mean over ordered test pairs X ≠ Y and over Y's vertices of D_X(assignmentinv(v), v) / √area(X),
/// the Princeton protocol with identity ground truth on the shared triangulation.
fn geodesic_error(model: &NeuroMorph, shapes: &[TrainShape]) -> f64 {
    let (mut sum, mut count) = (0.0, 0usize);
    for (i, x) in shapes.iter().enumerate() {
        for (j, y) in shapes.iter().enumerate() {
            if i == j {
                continue;
            }
            let pred = predict(model, &prepared(x), &prepared(y), &Device::Cpu).unwrap();
            let d = x.geodesics.as_ref().unwrap();
            let sqrt_area = neuromorph::geometry::total_area(&x.sub).sqrt();
            for (v, &p) in pred.y_to_x(Assignment::Official).iter().enumerate() {
                sum += d.get(p as usize, v) as f64 / sqrt_area;
                count += 1;
            }
        }
    }
    sum / count as f64
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn training_reduces_geodesic_error_by_half() {
    let t0 = Instant::now();
    let base = train_support::blob(14, 28);
    let pre = PreprocessConfig {
        target_vertices: base.n_vertices(),
        remeshings: RemeshConfig { count: 8, r_min: 250, r_max: None },
        seed: 5,
        ..PreprocessConfig::default()
    };
    let meshes = train_support::poses(&base, 9, 11);
    let shapes: Vec<TrainShape> =
        meshes.iter().enumerate().map(|(k, m)| TrainShape::from_mesh(&format!("blob_{k}"), m, &pre).unwrap()).collect();
    let (train_shapes, test_shapes) = (shapes[..6].to_vec(), shapes[6..].to_vec());
    println!("{} vertices per shape, prepared in {:.1} s", base.n_vertices(), t0.elapsed().as_secs_f64());

    let cfg = TrainConfig {
        model: NeuroMorphConfig { hidden: 32, ..NeuroMorphConfig::default() },
        epochs: 16,
        pairs_per_step: 4,
        lr: 2e-3,
        schedule: Schedule::new(vec![Phase::new(0, 0, 50.0)]).unwrap(),
        validate_every: 4,
        checkpoint_every: 0,
        seed: 3,
        ..TrainConfig::default()
    };
    let train = PairDataset::new(train_shapes, DatasetConfig::default(), 3, "train").unwrap();
    let val = PairDataset::new(test_shapes.clone(), DatasetConfig::default(), 3, "val").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mut trainer = Trainer::new(cfg, train, Some(val), dir.path(), &Device::Cpu, None, ResumePolicy::Never).unwrap();
    let before = geodesic_error(trainer.model(), &test_shapes);
    let stop = AtomicBool::new(false);
    let t1 = Instant::now();
    let out = trainer.run(&RunControl { stop: &stop, max_pairs: None, max_duration: None, progress: false }).unwrap();
    let secs = t1.elapsed().as_secs_f64();
    let after = geodesic_error(trainer.model(), &test_shapes);
    let rows = neuromorph::train::log::TrainLog::read(&dir.path().join(neuromorph::train::LOG_FILE)).unwrap();
    let val: Vec<String> = rows.iter().filter_map(|r| r.val_loss.map(|v| format!("ep{} {v:.4}", r.epoch))).collect();
    println!(
        "trained {} pairs ({} steps) in {secs:.1} s = {:.1} pairs/s; validation loss {}",
        out.pairs_seen,
        out.step,
        out.pairs_seen as f64 / secs,
        val.join(", ")
    );
    println!("mean geodesic error / sqrt(area) on 6 held-out ordered pairs: random init {before:.4}, trained {after:.4} (ratio {:.2})", after / before);
    assert!(after < 0.5 * before, "error {after:.4} not below half of {before:.4}");
    assert!(t0.elapsed().as_secs() < 300, "took {:.0} s", t0.elapsed().as_secs_f64());
}

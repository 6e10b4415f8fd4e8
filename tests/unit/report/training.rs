//! Unit tests of `src/report/training.rs`.

use neuromorph::report::training::*;
use neuromorph::train::log::{LogKind, LogRow};

fn run(timed: bool) -> TrainingRun {
    let row = |kind: LogKind, step: u64, err: Option<f64>| LogRow {
        kind,
        step,
        epoch: step / 2,
        pairs: 4 * step,
        num_timesteps: 0,
        lambda_geo: 1.0,
        arap: None,
        reg: None,
        geo: None,
        total: Some(1.0),
        val_loss: err.map(|e| 2.0 * e),
        val_error: err,
        val_error_005: err.map(|_| 0.5),
        wall_s: if timed { 30.0 * step as f64 } else { 0.0 },
        cpu_s: if timed { 60.0 * step as f64 } else { 0.0 },
    };
    TrainingRun {
        label: "train".into(),
        rows: vec![row(LogKind::Train, 1, None), row(LogKind::Val, 2, Some(0.2)), row(LogKind::Val, 4, Some(0.1))],
    }
}

#[test]
fn times_only_when_read_with_them() {
    let with = training_section(&[run(true)]).unwrap();
    assert!(with.contains("CPU min") && with.contains("Test error against CPU time"));
    assert!(with.contains("<td>4.0</td><td>2.0</td>"), "CPU and wall minutes of the last row");
    let without = training_section(&[run(false)]).unwrap();
    assert!(!without.contains("CPU min") && !without.contains("CPU time"));
    assert!(without.contains("Test error against training pairs") && without.contains("timings = true"));
}

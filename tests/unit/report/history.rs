//! Unit tests of `src/report/history.rs`.

use neuromorph::eval::summary::AtThreshold;
use neuromorph::report::history::*;
use std::collections::BTreeMap;

fn record(id: &str, mean: f64, pairs: &[(&str, f64)]) -> RunRecord {
    RunRecord {
        format: RECORD_FORMAT.into(),
        benchmark: "b".into(),
        run_id: id.into(),
        date: format!("2026-12-0{id}T00:00:00Z"),
        tool_version: "t".into(),
        code: String::new(),
        git_commit: "c".into(),
        git_dirty: "false".into(),
        config_hash: "h".into(),
        inputs: BTreeMap::new(),
        machine: Machine { cpu: "x".into(), logical_cpus: 2, threads: 2, os: "linux".into() },
        stages: Vec::new(),
        evaluations: vec![EvaluationRecord {
            file: "evaluation.json".into(),
            ground_truth: "template".into(),
            methods: vec![MethodRecord {
                label: "model".into(),
                n_pairs: pairs.len(),
                n_failed: 0,
                mean_error: mean,
                under: vec![AtThreshold { threshold: 0.05, fraction: 1.0 - mean }],
                auc: 1.0 - mean,
                keypoint_score: None,
                pairs: pairs.iter().map(|(k, v)| (k.to_string(), *v)).collect(),
            }],
        }],
    }
}

#[test]
fn same_figures_do_not_regress_and_worse_ones_name_metric_and_pairs() {
    let a = record("1", 0.10, &[("a→b", 0.1), ("a→c", 0.1)]);
    let first = compare(&a, &[], &Thresholds::default());
    assert!(first.baseline.is_none() && !first.regressed);
    let same =
        compare(&record("2", 0.10, &[("a→b", 0.1), ("a→c", 0.1)]), std::slice::from_ref(&a), &Thresholds::default());
    assert!(!same.regressed, "{:?}", same.regression_lines());
    // 1.5 % worse in the mean: within the 2 % default, but one pair moved by 0.03 > 0.02.
    let b = record("3", 0.1015, &[("a→b", 0.1), ("a→c", 0.13)]);
    let c = compare(&b, std::slice::from_ref(&a), &Thresholds::default());
    assert!(c.regressed);
    let names: Vec<&str> = c.regressions().map(|m| m.metric.as_str()).collect();
    assert_eq!(names, ["pairs_up_by_more_than_0.02"]);
    assert!(c.regression_lines()[0].contains("a→c +0.0300"), "{:?}", c.regression_lines());
    let worse =
        compare(&record("4", 0.2, &[("a→b", 0.3), ("a→c", 0.1)]), std::slice::from_ref(&a), &Thresholds::default());
    let names: Vec<&str> = worse.regressions().map(|m| m.metric.as_str()).collect();
    assert!(names.contains(&"mean_error") && names.contains(&"under_0.05") && names.contains(&"auc"), "{names:?}");
    assert!(worse.regression_lines()[0].contains("+100.0 %"), "{:?}", worse.regression_lines());
    assert!(!worse.regression_lines()[1].contains("worst pairs"), "{:?}", worse.regression_lines());
    // Better is never a regression.
    assert!(!compare(&record("5", 0.05, &[("a→b", 0.05)]), std::slice::from_ref(&a), &Thresholds::default()).regressed);
}

#[test]
fn against_best_picks_the_lowest_mean_and_missing_methods_regress() {
    let h = vec![record("1", 0.10, &[]), record("2", 0.08, &[]), record("3", 0.12, &[])];
    let t = Thresholds { against: Against::Best, ..Default::default() };
    let c = compare(&record("4", 0.11, &[]), &h, &t);
    assert_eq!(c.baseline.as_ref().map(|b| b.run_id.as_str()), Some("2"));
    assert!(c.regressed);
    assert!(!compare(&record("4", 0.11, &[]), &h, &Thresholds::default()).regressed);
    let mut gone = record("5", 0.1, &[]);
    gone.evaluations[0].methods.clear();
    let c = compare(&gone, &h, &Thresholds::default());
    assert_eq!(c.regressions().map(|m| m.metric.as_str()).collect::<Vec<_>>(), ["method_missing"]);
}

#[test]
fn keypoint_fraction_from_reported_threshold_or_curve() {
    let under = [AtThreshold { threshold: 0.25, fraction: 0.7 }];
    assert_eq!(fraction_within(&[0.0, 0.5], &[0.0, 1.0], &under, 0.25), 0.7);
    assert_eq!(fraction_within(&[0.0, 0.25, 0.5], &[0.1, 0.6, 1.0], &[], 0.25), 0.6);
    assert!(fraction_within(&[0.0, 0.1], &[0.0, 1.0], &[], 0.25).is_nan());
}

#[test]
fn trend_section_plots_every_run() {
    let recs = vec![record("1", 0.1, &[]), record("2", 0.1, &[])];
    let comparison = compare(&recs[1], &recs[..1], &Thresholds::default());
    let s = trend_section(&Trend { records: recs, comparison }).unwrap();
    assert!(s.contains("id=\"trend\"") && s.contains("No regression") && s.contains("<svg"));
    assert_eq!(s.matches("<circle").count() % 2, 0);
}

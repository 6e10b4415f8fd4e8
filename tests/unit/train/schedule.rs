//! Unit tests of `src/train/schedule.rs`.

use neuromorph::train::schedule::*;
use serde::Deserialize;

#[test]
fn official_faust_schedule() {
    let s = Schedule::official_faust();
    let p = |e| {
        let p = s.at(e);
        (p.num_timesteps, p.lambda_geo)
    };
    assert_eq!(p(0), (0, 50.0));
    assert_eq!(p(299), (0, 50.0));
    assert_eq!(p(300), (1, 0.0));
    assert_eq!(p(449), (1, 0.0));
    assert_eq!(p(450), (3, 0.0));
    assert_eq!(p(524), (3, 0.0));
    assert_eq!(p(525), (7, 0.0));
    assert_eq!(p(10_000), (7, 0.0));
}

#[test]
fn validation_and_toml() {
    assert!(Schedule::new(vec![]).is_err());
    assert!(Schedule::new(vec![Phase::new(1, 0, 0.0)]).is_err());
    let text = "schedule = [{ from_epoch = 0, num_timesteps = 0, lambda_geo = 50.0 }, \
                { from_epoch = 5, num_timesteps = 1, lambda_geo = 0.0 }]";
    #[derive(Deserialize)]
    struct T {
        schedule: Schedule,
    }
    let t: T = toml::from_str(text).unwrap();
    assert_eq!(t.schedule.at(7).num_timesteps, 1);
    let bad = text.replace("from_epoch = 5", "from_epoch = 0");
    assert!(toml::from_str::<T>(&bad).is_err());
    assert_eq!(Schedule::scaled_official(8).phases().len(), 4);
    assert_eq!(Schedule::scaled_official(2).phases().len(), 2);
}

#[test]
fn lr_schedule() {
    let c = LrSchedule::default();
    assert!(c.is_constant());
    assert_eq!(c.factor(0, 10), 1.0);
    assert_eq!(c.factor(99, 10), 1.0);
    let s = LrSchedule { warmup_steps: 4, final_fraction: Some(0.1) };
    assert!((s.factor(0, 100) - 0.25).abs() < 1e-12);
    assert!((s.factor(50, 100) - 0.55).abs() < 1e-12);
    assert!((s.factor(100, 100) - 0.1).abs() < 1e-12);
    assert!(s.factor(70, 100) < s.factor(60, 100));
    assert!(LrSchedule { warmup_steps: 0, final_fraction: Some(1.5) }.validate().is_err());
}

//! The evaluation on real data: FAUST_r test pairs (template ground truth), SHREC'20-style sparse
//! keypoints generated from the FAUST_r template points, predicted maps from files, SMAL_r
//! (1-based ground truth) and FAUST registrations (shared topology). Geodesic rows are shared
//! across tests through one in-memory store.

use crate::common;

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::OnceLock;

use neuromorph::eval::baselines::{nearest_neighbour_map, MapProvider, NearestNeighbourMap, PairContext};
use neuromorph::eval::config::{GroundTruthConfig, MethodConfig, ShapeList};
use neuromorph::eval::geodesic_error::{geodesic_errors, GeodesicStore, ShapeGeodesics};
use neuromorph::eval::keypoints::Keypoints;
use neuromorph::eval::{run_evaluation_with, EvaluationConfig, EvaluationInputs, PairSelection};
use neuromorph::geometry::geodesic::GeodesicMethod;
use neuromorph::mesh::io::{read_mesh, read_vts, IndexBase};

fn store() -> &'static GeodesicStore {
    static S: OnceLock<GeodesicStore> = OnceLock::new();
    S.get_or_init(|| GeodesicStore::new(GeodesicMethod::FastMarching, None, true))
}

fn data() -> Option<PathBuf> {
    common::shared_dir().map(|s| s.join("data"))
}

fn baselines() -> Vec<MethodConfig> {
    vec![
        MethodConfig::GroundTruth { label: None },
        MethodConfig::NearestNeighbour { label: None },
        MethodConfig::Random { label: None, seed: 7 },
    ]
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn faust_r_test_pairs_ground_truth_is_zero_and_baselines_give_curves() {
    let Some(d) = data() else { return common::skip("../shared/data not found") };
    let mut cfg = EvaluationConfig::faust_r_test(d.join("faust_r"));
    cfg.methods = baselines();
    // A strided 500 of the 5000 template points keeps the test at ≈9.5k marches; the full
    // protocol is `examples/evaluate_faust.rs` (figures in docs/evaluate.md).
    cfg.max_points = Some(500);
    let r = run_evaluation_with(&cfg, store(), EvaluationInputs::default()).unwrap();
    assert!(r.failures.is_empty(), "{:?}", r.failures);
    for m in &r.methods {
        let s = &m.summary;
        println!(
            "{:<18} pairs {}  mean {:.4}  median of pair means {:.4}  ≤0.05 {:.1}%  ≤0.1 {:.1}%  ≤0.25 {:.1}%",
            m.label,
            s.n_pairs,
            s.mean_error,
            s.median_pair_mean,
            100.0 * s.under[0].fraction,
            100.0 * s.under[1].fraction,
            100.0 * s.under[2].fraction
        );
        assert_eq!(s.n_pairs, 190);
        assert_eq!(s.n_points, 190 * 500);
    }
    let gt = r.method("ground_truth").unwrap();
    assert_eq!(gt.summary.mean_error, 0.0);
    assert!(gt.pairs.iter().all(|p| p.stats.max == 0.0 && p.stats.curve.iter().all(|&c| c == 1.0)));
    let nn = &r.method("nearest_neighbour").unwrap().summary;
    let rnd = &r.method("random").unwrap().summary;
    assert!(nn.mean_error > 0.05 && nn.mean_error < 0.5, "NN mean {}", nn.mean_error);
    assert!(rnd.mean_error > 2.0 * nn.mean_error, "random {} vs NN {}", rnd.mean_error, nn.mean_error);
    assert!(nn.curve.windows(2).all(|w| w[1] >= w[0]), "a cumulative curve never decreases");
    assert!(rnd.under[2].fraction < nn.under[2].fraction);

    // One pair by hand: source 080, target 081, measured on 081 from the true points' rows.
    let faust = d.join("faust_r");
    let (a, b) = (read_mesh(&faust.join("shapes/080.off")).unwrap(), read_mesh(&faust.join("shapes/081.off")).unwrap());
    let (va, vb) = (
        read_vts(&faust.join("correspondences/080.vts"), IndexBase::Zero).unwrap(),
        read_vts(&faust.join("correspondences/081.vts"), IndexBase::Zero).unwrap(),
    );
    let ks: Vec<usize> = (0..500).map(|i| i * va.len() / 500).collect();
    let truth: Vec<u32> = ks.iter().map(|&k| vb[k]).collect();
    let map = nearest_neighbour_map(&a, &b).unwrap();
    let pred: Vec<u32> = ks.iter().map(|&k| map.as_slice()[va[k] as usize]).collect();
    let rows = ShapeGeodesics::compute(&b, GeodesicMethod::FastMarching, &truth, "081").unwrap();
    let e = geodesic_errors(&rows, &truth, &pred).unwrap().errors;
    let by_hand = e.iter().sum::<f64>() / e.len() as f64;
    let p =
        r.method("nearest_neighbour").unwrap().pairs.iter().find(|p| p.source == "080" && p.target == "081").unwrap();
    assert!((p.stats.mean - by_hand).abs() < 1e-12, "{} vs {by_hand}", p.stats.mean);
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn sparse_keypoints_and_map_files_on_faust_r() {
    let Some(d) = data() else { return common::skip("../shared/data not found") };
    let faust = d.join("faust_r");
    let names = ["080", "084", "090", "095"];
    let tmp = tempfile::tempdir().unwrap();
    let kp_dir = tmp.path().join("keypoints");
    let stride = 125; // 40 keypoints of the 5000 template points
    let mut kps = HashMap::new();
    for (i, n) in names.iter().enumerate() {
        let vts = read_vts(&faust.join(format!("correspondences/{n}.vts")), IndexBase::Zero).unwrap();
        // Each shape misses a different seventh of the keypoints.
        let k = Keypoints::new(
            (0..vts.len() / stride).filter(|id| (id + i) % 7 != 0).map(|id| (id as u64, vts[id * stride])),
        )
        .unwrap();
        k.write(&kp_dir.join(format!("{n}.txt"))).unwrap();
        kps.insert(*n, k);
    }
    // Predicted maps as files: the nearest-neighbour maps, except one missing pair.
    let map_dir = tmp.path().join("maps");
    let meshes: HashMap<&str, _> =
        names.iter().map(|n| (*n, read_mesh(&faust.join(format!("shapes/{n}.off"))).unwrap())).collect();
    for (i, s) in names.iter().enumerate() {
        for t in &names[i + 1..] {
            if (*s, *t) != ("084", "095") {
                let ctx = PairContext { source: s, target: t, source_mesh: &meshes[s], target_mesh: &meshes[t] };
                NearestNeighbourMap.map(&ctx).unwrap().write(&map_dir.join(format!("{s}_to_{t}"))).unwrap();
            }
        }
    }
    let mut cfg = EvaluationConfig::faust_r_test(&faust);
    cfg.shapes = ShapeList::Names(names.iter().map(|s| s.to_string()).collect());
    cfg.ground_truth = GroundTruthConfig::Keypoints { dir: kp_dir, extension: "txt".into() };
    cfg.methods = vec![
        MethodConfig::GroundTruth { label: None },
        MethodConfig::NearestNeighbour { label: None },
        MethodConfig::MapFiles {
            label: Some("nn_from_files".into()),
            dir: map_dir,
            pattern: "{source}_to_{target}".into(),
            one_based: false,
        },
    ];
    let r = run_evaluation_with(&cfg, store(), EvaluationInputs::default()).unwrap();
    let gt = r.method("ground_truth").unwrap();
    assert_eq!(gt.pairs.len(), 6);
    for p in &gt.pairs {
        let (ids, _, _) = kps[p.source.as_str()].shared_with(&kps[p.target.as_str()]);
        assert_eq!(p.stats.n_points, ids.len());
        assert!(ids.len() >= 28 && ids.len() < 40);
        assert_eq!((p.stats.mean, p.stats.under[2].fraction), (0.0, 1.0));
    }
    let nn = r.method("nearest_neighbour").unwrap();
    let files = r.method("nn_from_files").unwrap();
    assert_eq!(files.pairs.len(), 5);
    assert_eq!(r.failures.len(), 1);
    assert!(r.failures[0].error.contains("084_to_095"), "{}", r.failures[0].error);
    for p in &files.pairs {
        let q = nn.pairs.iter().find(|q| q.source == p.source && q.target == p.target).unwrap();
        assert_eq!(p.stats, q.stats, "map files and the in-process baseline agree");
    }
    // Keypoint errors equal the template-point errors at the shared ids.
    let p = nn.pairs.iter().find(|p| p.source == "080" && p.target == "090").unwrap();
    let (_, sv, tv) = kps["080"].shared_with(&kps["090"]);
    let map = nearest_neighbour_map(&meshes["080"], &meshes["090"]).unwrap();
    let pred: Vec<u32> = sv.iter().map(|&v| map.as_slice()[v as usize]).collect();
    let rows = ShapeGeodesics::compute(&meshes["090"], GeodesicMethod::FastMarching, &tv, "090").unwrap();
    let e = geodesic_errors(&rows, &tv, &pred).unwrap().errors;
    assert!((p.stats.mean - e.iter().sum::<f64>() / e.len() as f64).abs() < 1e-12);
    let s = &nn.summary;
    println!(
        "keypoints (NN, {} pairs): mean {:.4}, ≤0.25 {:.1}% of keypoints",
        s.n_pairs,
        s.mean_error,
        100.0 * s.under[2].fraction
    );
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn smal_r_one_based_ground_truth_scores_zero() {
    let Some(d) = data() else { return common::skip("../shared/data not found") };
    let smal = d.join("smal_r");
    let mut names: Vec<String> = std::fs::read_dir(smal.join("shapes_test"))
        .unwrap()
        .filter_map(|e| e.ok()?.path().file_stem()?.to_str().map(String::from))
        .collect();
    names.sort();
    names.truncate(3);
    let cfg = EvaluationConfig {
        shapes_dir: smal.join("shapes_test"),
        shapes: ShapeList::Names(names),
        ground_truth: GroundTruthConfig::Template {
            dir: smal.join("corres"),
            extension: "vts".into(),
            one_based: true,
        },
        pairs: PairSelection::Ordered,
        methods: baselines(),
        max_points: Some(300),
        ..EvaluationConfig::faust_r_test(&smal)
    };
    let r = run_evaluation_with(&cfg, store(), EvaluationInputs::default()).unwrap();
    assert!(r.failures.is_empty());
    assert_eq!(r.method("ground_truth").unwrap().pairs.len(), 6);
    assert_eq!(r.method("ground_truth").unwrap().summary.mean_error, 0.0);
    let nn = r.method("nearest_neighbour").unwrap().summary.mean_error;
    let rnd = r.method("random").unwrap().summary.mean_error;
    println!("SMAL_r (6 ordered pairs, 300 points): NN mean {nn:.4}, random mean {rnd:.4}");
    assert!(nn > 0.0 && rnd > nn);
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn faust_registrations_identity_is_exact_under_shared_topology() {
    let Some(d) = data() else { return common::skip("../shared/data not found") };
    let cfg = EvaluationConfig {
        shapes_dir: d.join("faust_reg"),
        shape_extension: "ply".into(),
        shapes: ShapeList::Names(vec!["tr_reg_080".into(), "tr_reg_091".into(), "tr_reg_099".into()]),
        ground_truth: GroundTruthConfig::SharedTopology,
        methods: vec![MethodConfig::Identity { label: None }, MethodConfig::NearestNeighbour { label: None }],
        max_points: Some(300),
        ..EvaluationConfig::faust_r_test(d.join("faust_r"))
    };
    let r = run_evaluation_with(&cfg, store(), EvaluationInputs::default()).unwrap();
    let id = &r.method("identity").unwrap().summary;
    assert_eq!((id.n_pairs, id.mean_error), (3, 0.0));
    let nn = &r.method("nearest_neighbour").unwrap().summary;
    println!("FAUST registrations (3 pairs): NN mean {:.4}", nn.mean_error);
    assert!(nn.mean_error > 0.0);
    // The identity needs equal vertex counts: FAUST_r shapes differ, so it fails per pair, and
    // the batch goes on.
    let mut bad = EvaluationConfig::faust_r_test(d.join("faust_r"));
    bad.shapes = ShapeList::Names(vec!["080".into(), "081".into()]);
    bad.methods = vec![MethodConfig::Identity { label: None }, MethodConfig::GroundTruth { label: None }];
    bad.max_points = Some(50);
    let r = run_evaluation_with(&bad, store(), EvaluationInputs::default()).unwrap();
    assert_eq!(r.failures.len(), 1);
    assert!(r.failures[0].error.contains("no shared topology"));
    assert_eq!(r.method("ground_truth").unwrap().summary.n_pairs, 1);
    // A method without any scored pair (NaN summary) still writes, reloads and reports.
    assert!(r.method("identity").unwrap().summary.mean_error.is_nan());
    let tmp = tempfile::tempdir().unwrap();
    r.write_json(&tmp.path().join("evaluation.json")).unwrap();
    let back = neuromorph::eval::EvaluationResult::read_json(&tmp.path().join("evaluation.json")).unwrap();
    assert!(back.method("identity").unwrap().summary.mean_error.is_nan());
    let files = neuromorph::report::write_report(&back, tmp.path()).unwrap();
    let html = std::fs::read_to_string(files.html).unwrap();
    assert!(html.contains("no shared topology") && !html.contains("NaN"));
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn camel_dense_ground_truth_maps() {
    let Some(d) = data() else { return common::skip("../shared/data not found") };
    let camel = d.join("camel_gallop");
    let name = |i: u32| format!("camel-gallop-{i:02}");
    let pairs: Vec<[String; 2]> = [(1, 3), (3, 1), (2, 10), (8, 9)].iter().map(|&(a, b)| [name(a), name(b)]).collect();
    let cfg = EvaluationConfig {
        shapes_dir: camel.clone(),
        shapes: ShapeList::Names((1..=10).map(name).collect()),
        ground_truth: GroundTruthConfig::DenseMaps {
            dir: camel.join("maps"),
            pattern: "{source_num}_to_{target_num}".into(),
            one_based: false,
        },
        pairs: PairSelection::List(pairs),
        methods: vec![
            MethodConfig::GroundTruth { label: None },
            MethodConfig::MapFiles {
                label: Some("gt_as_prediction".into()),
                dir: camel.join("maps"),
                pattern: "{source_num}_to_{target_num}".into(),
                one_based: false,
            },
            MethodConfig::NearestNeighbour { label: None },
        ],
        max_points: Some(400),
        ..EvaluationConfig::faust_r_test(&camel)
    };
    let r = run_evaluation_with(&cfg, store(), EvaluationInputs::default()).unwrap();
    assert!(r.failures.is_empty(), "{:?}", r.failures);
    for label in ["ground_truth", "gt_as_prediction"] {
        let s = &r.method(label).unwrap().summary;
        assert_eq!((s.n_pairs, s.mean_error), (4, 0.0), "{label}");
    }
    let nn = &r.method("nearest_neighbour").unwrap().summary;
    println!(
        "camel (4 pairs, dense ground truth): NN mean {:.4}, ≤0.05 {:.1}%",
        nn.mean_error,
        100.0 * nn.under[0].fraction
    );
    assert!(nn.mean_error > 0.0 && nn.mean_error < 0.3);
    assert!(r.inputs.iter().any(|i| i.path.ends_with("maps/1_to_3")), "ground-truth maps are hashed");
}

// End-to-end tests of `jalmtp eval` on real Argoverse 2 scenarios, with good and bad
// prediction files.

use crate::common::*;
use std::io::Write;
use std::path::Path;
use std::process::Output;

use jalmtp::data::Dataset;
use jalmtp::eval::io::JsonlWriter;
use jalmtp::eval::{MetricsReport, Prediction, ground_truth};

fn eval(data: &Path, preds: &Path, extra: &[&str]) -> Output {
    let mut a = vec![
        "eval",
        "--data",
        data.to_str().unwrap(),
        "--predictions",
        preds.to_str().unwrap(),
    ];
    a.extend_from_slice(extra);
    jalmtp(&a)
}

/// Perfect predictions (the ground truth itself) plus one 3 m off, K = 2.
fn perfect(data: &Path) -> Vec<Prediction> {
    let ds = Dataset::open(data).unwrap();
    (0..ds.len())
        .map(|i| {
            let g = ground_truth(&ds.load(i).unwrap()).unwrap();
            let off: Vec<[f64; 2]> = g.future.iter().map(|p| [p[0] + 3.0, p[1]]).collect();
            Prediction {
                scenario_id: g.scenario_id,
                track_id: g.track_id,
                trajectories: vec![off, g.future],
                probabilities: vec![0.75, 0.25],
            }
        })
        .collect()
}

fn write(path: &Path, ps: &[Prediction]) {
    let mut w = JsonlWriter::create(path).unwrap();
    for p in ps {
        w.write(p).unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn perfect_guess_scores_by_hand() {
    let data = small_dataset(3);
    let out = tempfile::tempdir().unwrap();
    let f = out.path().join("p.jsonl");
    write(&f, &perfect(data.path()));
    let r: MetricsReport = serde_json::from_str(&ok(&eval(data.path(), &f, &["--json"]))).unwrap();
    assert_eq!(r.num_scenarios, 3);
    // K = 6 finds the exact one (p = 0.25): p-minFDE = -ln 0.25, p-MR = 0.75, brier 0.5625.
    let k6 = r.row(6, 30).unwrap();
    assert!(k6.min_ade.abs() < 1e-9 && k6.min_fde.abs() < 1e-9 && k6.mr == 0.0);
    assert!((k6.p_min_fde - (-(0.25f64).ln())).abs() < 1e-9);
    assert!((k6.p_mr - 0.75).abs() < 1e-12);
    assert!((k6.brier_min_fde - 0.5625).abs() < 1e-12);
    // K = 1 keeps the 3 m one: a miss with minADE 3.
    let k1 = r.row(1, 30).unwrap();
    assert!((k1.min_ade - 3.0).abs() < 1e-9 && k1.mr == 1.0);
    // Per-horizon rows at 1 s and 2 s.
    assert!(r.row(1, 10).is_some() && r.row(6, 20).is_some());
    // The table and the miss threshold option.
    let table = ok(&eval(data.path(), &f, &["--miss-threshold", "3.5"]));
    assert!(
        table.contains("brier-minFDE") && table.contains("3 scenarios"),
        "{table}"
    );
    let r: MetricsReport = serde_json::from_str(&ok(&eval(
        data.path(),
        &f,
        &[
            "--json",
            "--miss-threshold",
            "3.5",
            "--horizon",
            "20",
            "--horizon-step",
            "0",
        ],
    )))
    .unwrap();
    assert_eq!(r.rows.len(), 2);
    assert_eq!(r.row(1, 20).unwrap().mr, 0.0);
}

#[test]
fn cv_predictions_round_trip_through_eval_in_both_formats() {
    let data = small_dataset(2);
    let out = tempfile::tempdir().unwrap();
    let mut tables = Vec::new();
    for name in ["cv.jsonl", "cv.parquet"] {
        let f = out.path().join(name);
        let o = jalmtp(&[
            "predict",
            "--model",
            "cv",
            "--data",
            data.path().to_str().unwrap(),
            "--out",
            f.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        tables.push(ok(&eval(data.path(), &f, &[])));
    }
    assert_eq!(tables[0], tables[1]);
}

#[test]
fn bad_prediction_files_are_named_errors() {
    let data = small_dataset(2);
    let out = tempfile::tempdir().unwrap();
    let good = perfect(data.path());
    let f = out.path().join("bad.jsonl");
    let case = |ps: Vec<Prediction>, want: &str| {
        write(&f, &ps);
        let e = err(&eval(data.path(), &f, &[]));
        assert!(e.contains(want), "expected `{want}` in: {e}");
    };
    case(good[..1].to_vec(), "have no prediction");
    case(
        vec![good[0].clone(), good[0].clone(), good[1].clone()],
        "more than once",
    );
    let mut p = good.clone();
    p[0].scenario_id = "nope".into();
    case(p, "unknown scenario id `nope`");
    let mut p = good.clone();
    p[1].trajectories[0].pop();
    case(p, "trajectories have 29 steps, expected 30");
    let mut p = good.clone();
    p[1].probabilities = vec![0.5, 0.25];
    case(p, "sum to 0.75");
    let mut p = good.clone();
    p[1].probabilities = vec![1.25, -0.25];
    case(p, "within [0, 1]");
    let mut p = good.clone();
    p[0].trajectories = vec![p[0].trajectories[0].clone(); 7];
    p[0].probabilities = vec![1.0 / 7.0; 7];
    case(p, "at most k = 6");
    let mut p = good.clone();
    p[0].track_id = "someone-else".into();
    case(p, "the focal track is");
    // NaN cannot be JSON; its spelling as null is a parse error naming the line.
    let mut s = std::fs::File::create(&f).unwrap();
    writeln!(
        s,
        r#"{{"scenario_id":"x","track_id":"y","trajectories":[[[NaN,1]]],"probabilities":[1]}}"#
    )
    .unwrap();
    drop(s);
    assert!(err(&eval(data.path(), &f, &[])).contains("line 1"));
    assert!(
        err(&eval(data.path(), &out.path().join("missing.jsonl"), &[])).contains("missing.jsonl")
    );
    assert!(err(&eval(data.path(), &f, &["--k", "0"])).contains("--k"));
}

#[test]
fn calibration_fields_of_cv_and_lane_cv() {
    let data = small_dataset(4);
    let out = tempfile::tempdir().unwrap();
    let mut reports = Vec::new();
    for model in ["cv", "lane-cv"] {
        let f = predict_into(model, data.path(), out.path());
        let json = ok(&eval(data.path(), &f, &["--json"]));
        let v: serde_json::Value = serde_json::from_str(&json).unwrap();
        let c = &v["calibration"];
        for key in [
            "k",
            "horizon_steps",
            "count",
            "ece",
            "top1_brier",
            "top1_accuracy",
            "mean_top1_probability",
            "collapse_radius_m",
            "collapse_share",
            "bins",
        ] {
            assert!(
                !c[key].is_null(),
                "{model}: no calibration key {key} in {json}"
            );
        }
        assert_eq!((c["k"].as_u64(), c["count"].as_u64()), (Some(6), Some(4)));
        assert_eq!(
            c["horizon_steps"].as_u64(),
            v["rows"][1]["horizon_steps"].as_u64()
        );
        let bins = c["bins"].as_array().unwrap();
        assert_eq!(bins.len(), 10);
        let counted: u64 = bins.iter().map(|b| b["count"].as_u64().unwrap()).sum();
        assert_eq!(counted, 4, "every scenario is in one bin");
        for key in ["ece", "top1_brier", "collapse_share"] {
            let x = c[key].as_f64().unwrap();
            assert!((0.0..=1.0).contains(&x), "{model}: {key} = {x}");
        }
        // The existing keys are untouched.
        assert!(v["rows"][0]["brier-minFDE"].is_number());
        let table = ok(&eval(data.path(), &f, &[]));
        assert!(
            table.contains("ECE") && table.contains("collapsed"),
            "{table}"
        );
        reports.push(serde_json::from_str::<MetricsReport>(&json).unwrap());
    }
    // cv: one forecast, p1 = 1, always the best, a single endpoint counts as collapsed.
    let cv = reports[0].calibration.as_ref().unwrap();
    assert_eq!((cv.ece, cv.top1_brier, cv.collapse_share), (0.0, 0.0, 1.0));
    assert_eq!(cv.bins[9].count, 4);
    // lane-cv: several lanes, p1 below 1 somewhere, so some mass below the top bin.
    let lane = reports[1].calibration.as_ref().unwrap();
    assert!(lane.mean_top1_probability < 1.0, "{lane:?}");
    let mean_from_bins: f64 = lane
        .bins
        .iter()
        .filter_map(|b| b.mean_p.map(|m| m * b.count as f64))
        .sum::<f64>()
        / 4.0;
    assert!((mean_from_bins - lane.mean_top1_probability).abs() < 1e-12);
}

#[test]
fn groups_split_the_scenarios_and_score_each() {
    let data = small_dataset(6);
    let out = tempfile::tempdir().unwrap();
    let f = out.path().join("p.jsonl");
    write(&f, &perfect(data.path()));
    let v: serde_json::Value = serde_json::from_str(&ok(&eval(
        data.path(),
        &f,
        &[
            "--json",
            "--by",
            "speed",
            "--by",
            "manoeuvre",
            "--by",
            "city",
        ],
    )))
    .unwrap();
    assert_eq!(v["num_scenarios"], 6);
    for by in ["speed", "manoeuvre", "city"] {
        let groups = v["groups"][by].as_array().unwrap();
        let n: u64 = groups
            .iter()
            .map(|g| g["report"]["num_scenarios"].as_u64().unwrap())
            .sum();
        assert_eq!(n, 6, "{by}: every scenario in one group");
        // Perfect second guess: minFDE6 0 in every group, the 3 m first guess minFDE1 3.
        for g in groups {
            let rows = g["report"]["rows"].as_array().unwrap();
            let k1 = rows
                .iter()
                .find(|r| r["k"] == 1 && r["horizon_steps"] == 30)
                .unwrap();
            assert!((k1["minFDE"].as_f64().unwrap() - 3.0).abs() < 1e-9, "{g}");
        }
    }
    assert_eq!(v["groups"]["city"][0]["group"], "pittsburgh");
    let text = ok(&eval(data.path(), &f, &["--by", "speed"]));
    assert!(text.contains("by speed") && text.contains("m/s"), "{text}");
    let e = err(&eval(data.path(), &f, &["--by", "colour"]));
    assert!(e.contains("expected speed, manoeuvre or city"), "{e}");
}

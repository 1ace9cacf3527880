// End-to-end tests of `jalmtp predict` on real Argoverse 2 scenarios.

use crate::common::*;
use std::path::Path;
use std::process::Output;

use jalmtp::eval::io::{read_jsonl, read_submission};
use jalmtp::eval::prediction::Prediction;

fn predict(model: &str, data: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut a = vec![
        "predict",
        "--model",
        model,
        "--data",
        data.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    a.extend_from_slice(extra);
    jalmtp(&a)
}

fn read_all(p: &Path) -> Vec<Prediction> {
    read_jsonl(p).unwrap().collect::<Result<_, _>>().unwrap()
}

#[test]
fn cv_writes_jsonl_and_parquet_with_the_same_numbers() {
    let data = small_dataset(3);
    let out = tempfile::tempdir().unwrap();
    let j = out.path().join("cv.jsonl");
    let q = out.path().join("cv.parquet");
    ok(&predict("cv", data.path(), &j, &[]));
    ok(&predict("cv", data.path(), &q, &[]));
    let a = read_all(&j);
    assert_eq!(a.len(), 3);
    for p in &a {
        assert_eq!((p.k(), p.horizon()), (1, 30));
        assert_eq!(p.probabilities, vec![1.0]);
        assert!(p.scenario_id.starts_with("adcf7d18-"));
    }
    assert_eq!(read_submission(&q).unwrap(), a);
}

#[test]
fn lane_cv_and_nn_give_k_normalised_trajectories() {
    let data = small_dataset(3);
    let out = tempfile::tempdir().unwrap();
    let l = out.path().join("lane.jsonl");
    ok(&predict("lane-cv", data.path(), &l, &[]));
    for p in read_all(&l) {
        assert_eq!((p.k(), p.horizon()), (6, 30));
        assert!((p.probabilities.iter().sum::<f64>() - 1.0).abs() < 1e-9);
    }
    let n = out.path().join("nn.jsonl");
    let train = data.path().to_str().unwrap();
    ok(&predict(
        "nn",
        data.path(),
        &n,
        &["--train", train, "--horizon", "20"],
    ));
    for p in read_all(&n) {
        // Leave-one-out on 3 scenarios leaves 2 neighbours.
        assert_eq!((p.k(), p.horizon()), (2, 20));
    }
}

#[test]
fn bad_models_and_outputs_are_clear_errors() {
    let data = small_dataset(1);
    let out = tempfile::tempdir().unwrap();
    let j = out.path().join("p.jsonl");
    assert!(err(&predict("nn", data.path(), &j, &[])).contains("needs --train"));
    assert!(err(&predict("/no/such/model", data.path(), &j, &[])).contains("not a baseline"));
    // An existing folder that holds no run or checkpoint: the learned-model loader says so.
    let ckpt = out.path().to_str().unwrap();
    let e = err(&predict(ckpt, data.path(), &j, &[]));
    assert!(e.contains("loading the learned model"), "{e}");
    let csv = out.path().join("p.csv");
    assert!(err(&predict("cv", data.path(), &csv, &[])).contains("unknown extension"));
    assert!(err(&predict("cv", data.path(), &j, &["--k", "0"])).contains("--k"));
}
